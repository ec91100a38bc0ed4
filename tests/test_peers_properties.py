"""Properties of the controller models and of [times] over random programs: the split adds
up, more look-ahead or a looser corner never takes longer (grbl, Klipper), no plan is faster
than its path at the speed limit, and [times] adds exactly its rests."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from cncinterp.machine.config import machine_from_dict, preset
from cncinterp.analysis.peers.grbl import grbl_estimate
from cncinterp.analysis.peers.klipper import KlipperSettings, klipper_estimate
from cncinterp.analysis.peers.linuxcnc import linuxcnc_estimate
from cncinterp.pipeline.planner import plan_program

from .conftest import lines_of

coord = st.integers(-3000, 3000).map(lambda v: v / 1000)
EVENTS = ["T1 M6", "M3 S1000", "M4", "M5", "M0", "M1"]


@st.composite
def program(draw, arcs=True, events=False):
    """Random moves (G1, and G2/G3 half circles), optionally with event lines between."""
    rows, x, y = [], 0.0, 0.0
    for _ in range(draw(st.integers(1, 8))):
        if events and draw(st.booleans()):
            rows.append(draw(st.sampled_from(EVENTS)))
        f = draw(st.sampled_from([600, 3000, 6000, 12000]))
        if arcs and draw(st.integers(0, 3)) == 0:
            dx = draw(st.sampled_from([-2.0, -0.5, 0.5, 2.0]))
            rows.append(f"{draw(st.sampled_from(['G2', 'G3']))} X{x + dx:.3f} Y{y:.3f} "
                        f"I{dx / 2:.3f} J0 F{f}")
            x += dx
            continue
        nx, ny = x + draw(coord), y + draw(coord)
        if math.hypot(nx - x, ny - y) < 1e-3:
            continue
        rows.append(f"G1 X{nx:.3f} Y{ny:.3f} F{f}")
        x, y = nx, ny
    return lines_of("G21 G90 G17\n" + "\n".join(rows) + "\nM2")


def path_bound(lines, machine):
    """No plan is faster than its path length at the largest speed the axes allow."""
    from cncinterp.stream.items import Stop
    from cncinterp.analysis.peers.blocks import program_items
    length = sum(i.length for i in program_items(lines, machine) if not isinstance(i, Stop))
    return length / float(math.hypot(*machine.vmax[:2]))


def check_split(split):
    assert all(v >= -1e-12 for v in split.parts.values())
    assert split.cycle_time == pytest.approx(sum(split.parts.values()))
    assert 0 <= split.jumps_over <= split.junctions


FAST = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(program())
def test_grbl_more_look_ahead_and_a_larger_deviation_are_never_slower(lines):
    m = preset("router1k")
    times = []
    for blocks, dev in ((3, 0.01), (16, 0.01), (None, 0.01), (None, 0.1)):
        split = grbl_estimate(lines, m, dev, planner_blocks=blocks)
        check_split(split)
        times.append(split.cycle_time)
    assert all(a >= b - 1e-12 for a, b in zip(times, times[1:]))
    assert times[-1] >= path_bound(lines, m) - 1e-12


@FAST
@given(program())
def test_klipper_a_larger_corner_speed_or_smaller_cruise_ratio_is_never_slower(lines):
    m = preset("router1k")
    times = []
    for scv, mcr in ((1.0, 0.5), (5.0, 0.5), (5.0, 0.2), (20.0, 0.0)):
        split = klipper_estimate(lines, m, KlipperSettings(100.0, 1000.0, 50.0, 500.0, mcr, scv))
        check_split(split)
        times.append(split.cycle_time)
    assert all(a >= b - 1e-12 for a, b in zip(times, times[1:]))
    assert times[-1] >= path_bound(lines, m) - 1e-12


def turns_at_every_join(lines, machine, min_deg=1.0):
    """Whether every join of the program's moves turns by more than ``min_deg`` degrees."""
    from cncinterp.stream.items import Stop
    from cncinterp.analysis.peers.blocks import program_items
    segs = [i for i in program_items(lines, machine) if not isinstance(i, Stop)]
    for a, b in itertools.pairwise(segs):
        u, w = a.tangent(a.length), b.tangent(0.0)
        if float(u @ w) / float(np.linalg.norm(u) * np.linalg.norm(w)) > math.cos(
                math.radians(min_deg)):
            return False
    return True


@FAST
@given(program())
def test_linuxcnc_split_adds_up(lines):
    m = preset("router1k")
    for tolerance in (0.05, 0.0):
        split = linuxcnc_estimate(lines, m, tolerance)
        check_split(split)
        assert split.cycle_time >= path_bound(lines, m) - 1e-12


@FAST
@given(program(arcs=False))
@example(lines_of("G21 G90 G17\nG1 X0 Y1.266 F3000\nG1 X0.4 Y0.866\nM2"))
def test_linuxcnc_exact_stops_at_corners_are_not_faster(lines):
    # Stopping at a G61 corner keeps 0.9 a_max on both moves (the kink mark no blend takes
    # back), so it does not beat a blend; on short moves a blend arc (a_max / 2 along it) can
    # be a hair slower (hypothesis found 0.6 %), never by 1 %. Where a join is tangent, or a
    # G2/G3 arc ends the run, LinuxCNC itself is faster in G61 (the measured circle: 0.538 s
    # against 0.548 s in G64): the last move's terminal condition is parabolic in G64.
    # The example: an exact stop was 1.0 % faster before the kink mark, now 4.4 % slower.
    m = preset("router1k")
    assume(turns_at_every_join(lines, m))
    blended = linuxcnc_estimate(lines, m, 0.05)
    exact = linuxcnc_estimate(lines, m, 0.0)
    assert exact.cycle_time >= 0.99 * blended.cycle_time


TIMES = {"tool_change": 5.0, "spindle_start": 2.0, "spindle_stop": 1.0, "pause": 3.0}


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(program(events=True))
def test_times_add_exactly_their_rests(lines):
    # the baseline rests 1 us at each event: the same stops, so the same ramps into them
    limits = {"vmax": 100.0, "amax": 1000.0}
    plain = machine_from_dict({"servo_period": 1e-3, "axes": {"x": limits, "y": limits},
                               "times": dict.fromkeys(TIMES, 1e-6)})
    timed = machine_from_dict({"servo_period": 1e-3, "axes": {"x": limits, "y": limits},
                               "times": TIMES})
    a = plan_program(lines, plain, None, time_only=True)
    b = plan_program(lines, timed, None, time_only=True)
    added = b["outside_motion"]["time_s"]
    counts = {k: v["count"] for k, v in b["outside_motion"]["kinds"].items()}
    assert added == pytest.approx(sum(TIMES[k] * n for k, n in counts.items()))
    n_rests = sum(counts.values())              # each within a servo period
    assert b["cycle_time_s"] - a["cycle_time_s"] == pytest.approx(added, abs=1e-3 * (n_rests + 1))
    assert b["time_lost"]["stops_dwells_s"] == pytest.approx(
        a["time_lost"]["stops_dwells_s"] + added, abs=2e-3 * (n_rests + 1))
    for model in (lambda m: grbl_estimate(lines, m, 0.01).cycle_time,
                  lambda m: klipper_estimate(lines, m).cycle_time):
        assert model(timed) - model(plain) == pytest.approx(added - 1e-6 * n_rests, abs=1e-9)
