"""Regression tests of the planner on real-machine settings (issue 8): near-stops between arcs
at coarse servo periods, samples on the curve on a fast machine, the feed at crawl speeds;
issue 19: feed drops next to joins keep every line's feed, a dwell lasts its P."""

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict, preset
from cncinterp.stream.segments import Segment
from cncinterp.path.budget import CORNER_SAG, CORNER_TOL
from cncinterp.pipeline.planner import plan_program

from .conftest import lines_of, run_plan, segments
from .guarantees import check_trajectory


def router(period=0.001):
    """The 1 kHz router of the issues (x/y 100 mm/s, 1000 mm/s^2), at ``period`` s."""
    return machine_from_dict({"servo_period": period, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0}}})


def fast(period=0.001):
    """A fast machine: every axis 3000 mm/s, 30000 mm/s^2."""
    axis = {"vmax": 3000.0, "amax": 30000.0}
    return machine_from_dict({"servo_period": period,
                              "axes": {"x": dict(axis), "y": dict(axis), "z": dict(axis)}})


NEAR_STOP_ARCS = """G21 G90 G17
G0 X-72.588 Y-13.262
G1 F351 X-72.588 Y-13.262
G2 X-65.559 Y-4.411 R9.087
G3 X-65.408 Y-4.18 R0.2
G1 X-65.667 Y-2.778
G3 X-65.908 Y-2.619 R0.2
M30"""

FULL_CIRCLES = """G21 G90 G17
G0 X12.525 Y35
G1 F1000
G3 X13.544 Y33.597 I1.475 J0
X14.456 Y36.403 I0.456 J1.403
X13.544 Y33.597 I-0.456 J-1.403
X13.878 Y33.767 I0.082 J0.252
G1 X13.919 Y33.893
M2"""


def planned(text, machine):
    segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    summary, cols = run_plan(text, machine)
    return segs, summary, cols


@pytest.mark.parametrize("period", [0.0005, 0.001, 0.002])
@pytest.mark.parametrize("text", [NEAR_STOP_ARCS, FULL_CIRCLES], ids=["near-stop", "circles"])
def test_near_stops_between_arcs_keep_the_acceleration_limit(text, period):
    machine = router(period)
    segs, summary, cols = planned(text, machine)
    feeds = {s.line: (np.inf if s.rapid else s.feed) for s in segs}
    check_trajectory(cols, machine, segs, feeds)
    assert max(summary["acceleration_fraction_of_limit"].values()) <= 1.0


def test_samples_lie_on_the_arc_on_a_fast_machine():
    machine = fast()
    text = "G1 X10 F60000\nG3 X10 Y0 I-10 J0\nM2"
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    on_arc = cols["line"] == 2
    radius = np.hypot(cols["x"][on_arc], cols["y"][on_arc])
    assert np.max(np.abs(radius - 10.0)) <= 1e-3


def test_short_spline_on_a_fast_machine_stays_on_the_curve():
    machine = fast()
    text = "G1 X1 F1493\nG5 X2 Y0.3 I0.05 J0.4 P-0.6 Q0.05\nM2"
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})


def test_feed_holds_at_crawl_speed():
    machine = fast()
    text = "G1 X0.05 F2.5\nM2"
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    pos = np.stack([cols[a] for a in machine.axes], axis=1)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / machine.servo_period
    assert speed.max() <= 2.5 / 60.0 * (1 + 1e-6)


NEAR_TANGENT = {
    # CAM rounds a fillet's centre: the joins turn by a few milliradians
    "line-arc-line": "G1 X5 F800\nG3 X10 Y5 I0 J5.004\nG1 Y10\nM2",
    "arc-arc": "G1 X5 F800\nG3 X10 Y5 I0 J5.003\nG2 X15 Y10 I5.002 J0\nM2",
    "line-spline": "G1 X5 F800\nG5 X10 Y3 I2 J0.004 P-2 Q0\nG1 X15 Y3.004\nM2",
    "helix-line": "G1 X5 Z-0.637 F800\nG3 X10 Y5 Z-1.637 I0 J5.004\nG1 Y10 Z-2.274\nM2",
    "G18 line-arc": "G18 G1 X5 F800\nG2 X10 Z5 I0 K5.004\nG1 Z10\nM2",
}


@pytest.mark.parametrize("name", list(NEAR_TANGENT))
def test_near_tangent_joins_pass_at_the_feed(name):
    """Issue 10.1: a join a few milliradians off tangent (exact mode, 1 kHz router) keeps the
    programmed feed, as an exactly tangent one does."""
    machine = machine_from_dict({"servo_period": 0.001, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0},
        "z": {"vmax": 50.0, "amax": 500.0}}})
    text = "G21 G90\nG0 X0 Y0 Z0\n" + NEAR_TANGENT[name]
    segs, summary, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    pos = np.stack([cols[a] for a in machine.axes], axis=1)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / machine.servo_period
    line = cols["line"][1:]
    feed = 800.0 / 60.0
    # from the first tick at the feed to the last: no dip at any join
    at_feed = np.flatnonzero(speed >= 0.999 * feed)
    middle = speed[at_feed[0]:at_feed[-1] + 1]
    assert len(set(line[at_feed[0]:at_feed[-1] + 1])) >= 2
    assert middle.min() >= 0.99 * feed, middle.min()


# -- time-only plans (issue 12 item 2) --------------------------------------------------------

#: Summary figures the time-only plan takes from the knots (stages.KnotClock): peaks, which
#: bound the samples' (up to their resolution) and equal them within PEAK_TOL at 25 kHz, and
#: the path length, within LENGTH_TOL. The time split's parts are within SPLIT_TOL of the
#: cycle time plus SPLIT_PERIODS servo periods.
PEAKS = {"max_path_speed_mm_s": None, "max_velocity_mm_s": "vmax",
         "max_acceleration_mm_s2": "amax"}
PEAK_TOL, LENGTH_TOL, SPLIT_TOL, SPLIT_PERIODS = 1e-3, 2e-3, 1e-3, 10

TIME_ONLY_PROGRAMS = {
    "exact": "G21 G90 G17\nG0 X1 Y1\nG1 X6 F3000\nG2 X8 Y3 I0 J2\nG1 Y6 Z-1\nX1\nM2",
    "tolerance": "G21 G90 G64 P0.05\nG1 F4000\n" + "".join(
        f"X{0.4 * i:.1f} Y{(i % 2) * 0.3:.1f}\n" for i in range(1, 40)) + "M2",
    "stops-dwells": "G21 G90\nG4 P0.05\nG1 X3 F2400\nG4 P0.1\nY2\nM0\nG0 X0 Y0\nG4 P0.02\n"
                    "G1 X-1 F600\nM2",
    "g93": "G21 G90 G93\nG1 X4 Y3 F20\nG1 X8 F30\nG3 X8 Y7 I0 J2 F12\nG94\nG1 X0 F3000\nM2",
}


def _compare_peaks(full, fast, machine):
    """Knot peaks bound the samples' peaks (which carry the rounding to the resolution q)
    and keep the limits; at 25 kHz they are equal within PEAK_TOL."""
    q, period = full["position_resolution_mm"], full["servo_period_s"]
    for key, limit in PEAKS.items():
        full_v = full[key] if isinstance(full[key], dict) else {"": full[key]}
        fast_v = fast[key] if isinstance(fast[key], dict) else {"": fast[key]}
        slack = 4 * q / period ** (2 if key.startswith("max_acc") else 1)
        for i, axis in enumerate(full_v):
            assert full_v[axis] <= fast_v[axis] + slack, (key, axis)
            if limit is not None:
                assert fast_v[axis] <= getattr(machine, limit)[i], (key, axis)
            if period <= 1e-4:
                assert fast_v[axis] == pytest.approx(full_v[axis], rel=PEAK_TOL, abs=slack)


def _compare_time_only(full, fast, machine):
    """The time-only summary equals the full one: exactly, or within the stated tolerances."""
    assert set(full) <= set(fast)
    _compare_peaks(full, fast, machine)
    assert fast["path_length_mm"] == pytest.approx(full["path_length_mm"], rel=LENGTH_TOL)
    cycle, period = full["cycle_time_s"], full["servo_period_s"]
    split_tol = SPLIT_TOL * cycle + SPLIT_PERIODS * period
    for key, value in full.items():
        if key == "time_lost":
            for part, v in value.items():
                if isinstance(v, float):
                    assert fast[key][part] == pytest.approx(v, abs=split_tol), part
            for part, v in value["lost_s"].items():
                assert fast[key]["lost_s"][part] == pytest.approx(v, abs=split_tol), part
            assert sum(fast[key][p] for p in ("at_feed_s", "accel_curves_s", "joins_corners_s",
                                              "stops_dwells_s")) == pytest.approx(cycle, abs=1e-9)
        elif key not in PEAKS and key != "path_length_mm" and not key.endswith("of_limit"):
            assert fast[key] == value, key


@pytest.mark.parametrize("machine_name", ["table5.1-xyz", "router1k"])
@pytest.mark.parametrize("name", list(TIME_ONLY_PROGRAMS))
def test_time_only_summary_equals_the_full_plan(name, machine_name):
    from cncinterp.machine.config import preset
    from cncinterp.pipeline.planner import plan_program

    from .conftest import lines_of

    machine = preset(machine_name)
    text = TIME_ONLY_PROGRAMS[name]
    full, _ = run_plan(text, machine)
    fast_ = plan_program(lines_of(text), machine, None, time_only=True)
    assert full["cycle_time_s"] > 0.1 and fast_["samples"] == full["samples"]
    _compare_time_only(full, fast_, machine)


def test_time_only_summary_on_hsm_pocket_with_a_tolerance():
    from cncinterp.machine.config import load_machine
    from cncinterp.program.interpreter import read_lines
    from cncinterp.pipeline.planner import plan_program

    from .conftest import SAMPLES

    machine = load_machine(SAMPLES / "mill3.toml")
    out = {}
    for time_only in (False, True):
        with open(SAMPLES / "hsm_pocket.nc", "rb") as f:
            out[time_only] = plan_program(read_lines(f, "hsm_pocket.nc"), machine, None,
                                          tolerance=0.02, time_only=time_only)
    assert out[True]["guard_raised"] > 0          # the guard changed times: still equal
    _compare_time_only(out[False], out[True], machine)


def test_time_only_refuses_outputs():
    import io

    from cncinterp.machine.config import preset
    from cncinterp.pipeline.planner import plan_program

    from .conftest import lines_of

    with pytest.raises(ValueError, match="time-only"):
        plan_program(lines_of("G1 X1 F600"), preset("table5.1"), io.BytesIO(), time_only=True)


EXACT_CORNERS = {
    "right angle": "G21 G90 G1 X2.5 F7200\nY2.5\nM2",
    "right angle at 45 deg": f"G21 G90 G1 X{2.5 / 2**0.5:.6f} Y{2.5 / 2**0.5:.6f} F7200\n"
                             f"X0 Y{5 / 2**0.5:.6f}\nM2",
    "acute": "G21 G90 G1 X2.5 F7200\nX0.2 Y1\nM2",
    "polygon": "G21 G90 G1 X2.5 Y0.3 F6000\nX2.6 Y2\nX0 Y2.2\nX0.1 Y0.1\nX3 Y3\nM2",
}


@pytest.mark.parametrize("machine_name", ["table5.1", "router1k"])
@pytest.mark.parametrize("name", list(EXACT_CORNERS))
def test_exact_corners_stay_within_their_tolerance(name, machine_name):
    """The corner's ramp spans most of both flanks (kinds EDGE_IN ... WIDE): the blend stays
    within CORNER_TOL of the corner, the servo chords within CORNER_SAG more (at 25 kHz they
    add almost nothing), and every limit holds."""
    machine = preset(machine_name)
    segs, summary, cols = planned(EXACT_CORNERS[name], machine)
    bound = CORNER_TOL * 1.02 if machine.servo_period < 1e-4 else CORNER_TOL + CORNER_SAG
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs}, path_tol=bound,
                     corner_tol=bound)


def test_right_angle_at_45_degrees_is_within_half_a_percent_of_the_optimum():
    """Issue 10 item 6: both axes move on both legs, so they brake together at sqrt(2) amax
    along the path; the exact path's optimum stops at the corner. The flanks next to the
    corner are not crossed at a constant speed, which cost 1.3 % before."""
    machine = preset("table5.1")
    _, summary, _ = planned(EXACT_CORNERS["right angle at 45 deg"], machine)
    accel, feed, leg = 2**0.5 * 5000.0, 120.0, 2.5
    optimum = 2 * (2 * feed / accel + (leg - feed**2 / accel) / feed)      # 0.07561 s
    assert optimum * 0.995 <= summary["cycle_time_s"] <= optimum * 1.005


# -- issue 19: the programmed feed is never exceeded, a dwell lasts its P ---------------------

@pytest.mark.parametrize("name,tolerance", [("feed_drop_rounded_corner.nc", 0.03091),
                                            ("feed_changes_splines.nc", 0.0)])
def test_feed_drops_next_to_joins_keep_every_lines_feed(name, tolerance):
    """Issue 19's reproducers on the fast machine: a rounded corner that carried line 6's
    feed 1.25x into line 7's first step, and spline joins 2.2 % over the slower line's feed.
    Every step keeps the feed of its line (guarantees.check_feed)."""
    from .conftest import DATA

    machine = fast()
    text = (DATA / name).read_text()
    segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    summary, cols = run_plan(text, machine, tolerance=tolerance, smoother="adaptive")
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs},
                     path_tol=max(tolerance, 1e-3), corner_tol=max(tolerance, 1e-3))
    assert summary["window_overflows"] == 0


def test_a_fast_line_that_stops_before_a_slow_one_is_not_labelled_slow():
    """The ticks of the ramp to rest at a stop and of the dwell carry the line that stopped:
    they were labelled with the next (slow) line, 9.5x its feed, when both were planned in
    one chunk."""
    machine = fast()
    text = ("G21 G90\nG1 X-1.6607 Y1.4188 Z0.3534 F3354.915\nG4 P0.0123\n"
            "G1 X-1.649 Y1.4192 F24.91\nM2")
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})


def _rest_at(cols, machine, point):
    """First and last row at ``point`` (mm) after the motion has left the start."""
    pos = np.stack([cols[a] for a in machine.axes], axis=1)
    at = np.flatnonzero(np.all(pos == point, axis=1))
    return int(at[0]), int(at[-1])


@pytest.mark.parametrize("period", [1e-3, 4e-5])
@pytest.mark.parametrize("hold", [0.5, 0.6, 0.0123, 0.00053])
def test_a_dwell_holds_at_least_its_p(period, hold):
    """G4 P holds the machine still at the dwell's position for at least P, counted in
    servo ticks from the arrival to the departure (LinuxCNC dwells at least P), and for
    less than P plus two periods; before any motion too."""
    machine = router(period)
    text = f"G21 G90\nG1 X2 F600\nG4 P{hold}\nG1 X4\nM2"
    _, summary, cols = planned(text, machine)
    first, last = _rest_at(cols, machine, [2.0, 0.0])
    assert hold <= (last - first) * period + 1e-12 < hold + 2 * period
    lead = f"G21 G90\nG4 P{hold}\nG1 X2 F600\nM2"
    _, _, cols = planned(lead, machine)
    first, last = _rest_at(cols, machine, [0.0, 0.0])
    assert first == 0 and hold <= last * period + 1e-12 < hold + period
    timed = plan_program(lines_of(text), machine, None, time_only=True)
    assert timed["cycle_time_s"] == summary["cycle_time_s"]
