"""Jerk limits (jerk.py): the moving average is exact and streams; planned programs keep
|third difference| / T^3 <= jmax on the unrounded and on the written positions, with every
other guarantee; without jmax (or with --no-jerk) the plan is the jerk-free one."""

import io
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.machine.config import machine_from_dict, preset
from cncinterp.pipeline.options import PlanOptions
from cncinterp.pipeline.front import Front, jerk_shape
from cncinterp.stream.segments import Segment
from cncinterp.timing.jerk import PAD, UNIT, JerkFilter, JerkShape, MovingAverage
from cncinterp.pipeline.planner import plan_program
from cncinterp.pipeline.stages import PlanStats, servo_ticks
from cncinterp.timing.timeloss import TimeLoss

from .conftest import SAMPLES, lines_of, run_plan, segments
from .guarantees import check_jerk, check_trajectory
from .test_planner_properties import program

EXAMPLES = int(os.environ.get("CNCINTERP_EXAMPLES", "60"))


def _naive(x, n):
    """Moving average over n ticks of x, at rest before and after."""
    padded = np.vstack([np.repeat(x[:1], n - 1, axis=0), x, np.repeat(x[-1:], n - 1, axis=0)])
    return np.array([padded[k - n + 1:k + 1].mean(axis=0) for k in range(n - 1, len(padded))])


@pytest.mark.parametrize("cuts", [(), (1,), (7, 8, 30), (2, 3, 4, 5, 6)])
def test_the_average_is_exact_and_does_not_depend_on_the_blocks(cuts):
    rng = np.random.default_rng(3)
    x = 400.0 + np.cumsum(rng.normal(size=(60, 3)), axis=0)
    origin = x[0].copy()
    counts = np.rint((x - origin) / UNIT).astype(np.int64)
    tail = np.repeat(counts[-1:], 8, axis=0)
    avg = MovingAverage(9, origin, counts[0])
    got = np.vstack([avg.push(b) for b in np.split(np.vstack([counts, tail]), list(cuts))])
    assert got.shape == (60 + 8, 3)
    assert np.abs(got[1:] - _naive(x, 9)[1:]).max() < 1e-12      # counts of 2^-40 mm
    whole = MovingAverage(9, origin, counts[0]).push(np.vstack([counts, tail]))
    assert np.array_equal(got, whole)


@pytest.mark.parametrize("cuts", [(), (1,), (500, 501, 2000), (1200, 1300)])
def test_the_shaped_ticks_do_not_depend_on_the_blocks(cuts):
    m = preset("router1k-jerk")
    pos, line = _base_ticks("G1 X5 Y1 F3000\nG1 X7\nG2 X9 Y3 I0 J2\nG4 P0.05\nG1 X0 Y0\nM2", m)
    shape = JerkShape.of(m)
    f = JerkFilter(shape)
    parts = [f.push(b, ln) for b, ln in zip(np.split(pos, list(cuts)), np.split(line, list(cuts)))]
    parts.append(f.finish())
    got = np.vstack([p for p, _ in parts])
    one = JerkFilter(shape)
    a, b = one.push(pos, line), one.finish()
    assert np.array_equal(got, np.vstack([a[0], b[0]]))
    check_jerk(np.vstack([np.repeat(got[:1], PAD, axis=0), got,
                          np.repeat(got[-1:], PAD, axis=0)]), m, allowance=1e-6)


def test_a_straight_move_between_rests_is_the_least_time_s_curve():
    m = preset("table5.1-xyz-jerk")
    summary, _, pos = _written("G1 X2.5 F7200\nM2", m)
    assert summary["cycle_time_s"] == pytest.approx(0.05, abs=m.servo_period)   # Ruckig 50.00
    check_jerk(pos, m)


def test_the_window_covers_twice_amax_over_jmax_on_the_tightest_axis():
    m = machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": {"vmax": 100, "amax": 1000, "jmax": 1e5}, "y": {"vmax": 100, "amax": 1000},
        "z": {"vmax": 50, "amax": 500, "jmax": 2e4}}})
    shape = JerkShape.of(m)
    assert shape.window == 51                 # 2 * 500 / 2e4 = 50 ms, and the rounding room
    assert JerkShape.of(preset("router1k")) is None
    assert jerk_shape(m, PlanOptions(jerk=False)) is None


def _base_ticks(text, machine):
    """The jerk-free plan's ticks (pos mm, line) of ``text``, with the rests jerk.py adds."""
    front = Front(lines_of(text), machine, TimeLoss(machine), PlanOptions())
    blocks = list(servo_ticks(front.outputs(), machine, PlanStats(), None, None))
    return np.vstack([p for p, _ in blocks]), np.concatenate([ln for _, ln in blocks])


def _unrounded(text, machine, tolerance=0.0):
    """The planner's positions before the writer rounds them (mm), and its summary stats."""
    options = PlanOptions(tolerance=tolerance)
    front = Front(lines_of(text), machine, TimeLoss(machine), options)
    shape = jerk_shape(machine, options)
    blocks = [pos for pos, _ in servo_ticks(front.outputs(), machine, PlanStats(), None, shape)]
    pos = np.vstack(blocks)
    return np.vstack([np.repeat(pos[:1], PAD, axis=0), pos, np.repeat(pos[-1:], PAD, axis=0)])


@pytest.mark.parametrize("name", ["table5.1-xyz-jerk", "router1k-jerk"])
def test_the_planners_own_positions_meet_jmax_exactly(name):
    m = preset(name)
    text = ("G21 G90 G17\nG0 X1 Y1 Z1\nG1 X5 F3000\nG2 X7 Y3 I0 J2\nG1 Y2 F1200\nG4 P0.01\n"
            "G1 X0 Y0 Z0 F6000\nM2")
    pos = _unrounded(text, m)
    # float64 positions: the third difference of doubles carries a few ulps of them
    ulp = 8 * np.spacing(np.abs(pos).max()) / m.servo_period ** 3
    jerk = check_jerk(pos, m, allowance=ulp)
    assert np.all(jerk[:2] > 0.45 * m.jmax[:2])           # and it is used


def _written(text, machine, **options):
    summary, cols = run_plan(text, machine, **options)
    return summary, cols, np.stack([cols[a] for a in machine.axes], axis=1)


def test_no_jerk_plans_the_jerk_free_trajectory():
    text = "G21 G90\nG1 X2.5 F7200\nG1 Y2.5\nG2 X5 Y0 I0 J-2.5\nM2"
    free, _, pos_free = _written(text, preset("table5.1-xyz"))
    off, _, pos_off = _written(text, preset("table5.1-xyz-jerk"), jerk=False)
    assert np.array_equal(pos_free, pos_off)
    assert off["cycle_time_s"] == free["cycle_time_s"] and off["jerk_limited"] is False
    assert off["max_jerk_mm_s3"]["x"] > 10 * 1e6              # steps of acceleration
    on, _, _ = _written(text, preset("table5.1-xyz-jerk"))
    assert on["jerk_limited"] is True and on["max_jerk_mm_s3"]["x"] <= 1e6 + 6250


def test_the_summary_and_the_csv_name_jmax():
    buf = io.BytesIO()
    summary = plan_program(lines_of("G1 X1 F600\nM2"), preset("router1k-jerk"), buf)
    assert b"jmax=100000.0,100000.0,50000.0" in buf.getvalue().split(b"\n")[1]
    assert summary["jmax_mm_s3"] == {"x": 1e5, "y": 1e5, "z": 5e4}
    assert 0.45 < summary["jerk_fraction_of_limit"]["x"] <= 1.0 + 1e-6
    plain = io.BytesIO()
    plan_program(lines_of("G1 X1 F600\nM2"), preset("router1k"), plain)
    assert b"jmax" not in plain.getvalue()


def test_time_only_gives_the_full_plans_cycle_time():
    m = preset("table5.1-xyz-jerk")
    text = "G1 X2 F6000\nG1 Y2\nG4 P0.02\nG3 X0 Y2 I-1 J0\nM2"
    full = plan_program(lines_of(text), m, None)
    quick = plan_program(lines_of(text), m, None, time_only=True)
    assert quick["samples"] == full["samples"]
    assert quick["cycle_time_s"] == pytest.approx(full["cycle_time_s"], abs=1e-12)
    total = sum(full["time_lost"]["time_s"].values()) if "time_s" in full["time_lost"] else None
    if total is not None:
        assert total == pytest.approx(full["cycle_time_s"], abs=1e-9)


def test_a_dwell_still_rests_its_time():
    m = preset("router1k-jerk")
    _, cols, pos = _written("G1 X5 F3000\nG4 P0.25\nG1 X0\nM2", m)
    still = np.all(np.diff(pos, axis=0) == 0.0, axis=1)
    runs, run = [], 0
    for s in still:
        run = run + 1 if s else 0
        runs.append(run)
    assert max(runs) * m.servo_period >= 0.25


def _check(text, machine, tol=0.0):
    segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    summary, cols = run_plan(text, machine, tolerance=tol)
    feeds = {s.line: s.feed for s in segs}
    check_trajectory(cols, machine, segs, feeds, path_tol=max(tol, 1e-3),
                     corner_tol=max(tol, 1e-3))
    assert summary["window_overflows"] == 0


@settings(max_examples=max(EXAMPLES // 10, 3), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(program(), st.sampled_from([0.0, 0.01, 0.2]))
def test_random_programs_at_1ms_keep_jmax_and_every_guarantee(text, tol):
    _check(text, preset("router1k-jerk"), tol)


@settings(max_examples=max(EXAMPLES // 30, 2), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(program(), st.sampled_from([0.0, 0.05]))
def test_random_programs_at_40us_keep_jmax_and_every_guarantee(text, tol):
    _check(text, preset("table5.1-xyz-jerk"), tol)


def test_the_report_and_the_summary_give_the_peak_jerk(tmp_path):
    from click.testing import CliRunner

    from cncinterp.cli import main

    prog = tmp_path / "p.nc"
    prog.write_text("G1 X3 Y1 F3000\nG1 X0\nM2\n")
    out = tmp_path / "r.html"
    res = CliRunner().invoke(main, ["report", str(prog), "--preset", "router1k-jerk", "-o",
                                    str(out)])
    assert res.exit_code == 0, res.output
    assert "jmax 100000 mm/s^3 (peak jerk" in out.read_text()
    res = CliRunner().invoke(main, ["plan", str(prog), "--preset", "router1k-jerk", "--time-only"])
    assert res.exit_code == 0 and "max |j|" in res.output


def test_g64_r0_plans_its_moves_without_the_jerk_limit():
    m = preset("router1k-jerk")
    text = ("G21 G90 G17\nG64 P0.01 R0\nG1 X5 F3000\nG1 X5 Y5\nG64 P0.01 R1\nG1 X0 Y5\n"
            "G1 X0 Y0\nM2")
    summary, cols, pos = _written(text, m)
    T = m.servo_period
    jerk = np.abs(np.diff(pos, 3, axis=0)).max(axis=1) / T ** 3
    last = cols["line"][3:]                   # each third difference's newest row
    free = np.isin(last, [3, 4])
    assert jerk[free].max() > 2 * m.jmax[0]               # steps of acceleration
    # from the second tick of the first R1 move on (the R0 stop's own step comes first)
    start = np.flatnonzero(last == 6)[3]
    assert jerk[start:].max() <= m.jmax[0] + 4e-8 / T ** 3
    free_plan = _written(text.replace("R1", "R0"), preset("router1k"))[0]
    assert summary["cycle_time_s"] > free_plan["cycle_time_s"]


def test_two_processes_give_the_same_bytes_with_jmax():
    m = preset("router1k-jerk")
    text = ("G21 G90 G17\nG64 P0.01 R0\nG1 X5 F3000\nG1 X5 Y5\nG64 P0.01 R1\nG1 X0 Y5\n"
            "G2 X-2 Y3 I0 J-2\nG1 X-2 Y0 F1200\nG4 P0.02\nG0 X0 Y0\nM2")
    one, two = io.BytesIO(), io.BytesIO()
    plan_program(lines_of(text), m, one, tolerance=0.02, processes=1)
    plan_program(lines_of(text), m, two, tolerance=0.02, processes=2)
    assert one.getvalue() == two.getvalue()


@pytest.mark.parametrize("tol", [0.02, 0.1, 0.3])
def test_a_tolerance_does_not_make_a_corner_slower_than_exact(tol):
    m = preset("table5.1-xyz-jerk")
    text = "G21 G90 G17\nG1 X2.5 F7200\nG1 Y2.5\nM2"
    exact = _written(text, m)[0]["cycle_time_s"]
    summary, cols, pos = _written(text, m, tolerance=tol)
    assert summary["cycle_time_s"] <= exact
    _check(text, m, tol)


def test_a_program_without_motion_takes_no_time_with_jmax():
    summary = plan_program(lines_of("G21\nM2"), preset("router1k-jerk"), io.BytesIO())
    assert summary["cycle_time_s"] == 0.0 and summary["samples"] == 1


ZIGZAG = "G21 G90 G17\nG1 X2 Y0 F3000\nX2 Y2\nX4 Y2\nX4 Y0\nX6 Y0\nX6 Y2\nM2"


def _exact_and_tolerance(text, machine, tol):
    """Cycle times (s) of ``text`` planned exact and with the tolerance ``tol`` (mm)."""
    exact = plan_program(lines_of(text), machine, None, time_only=True)["cycle_time_s"]
    return exact, plan_program(lines_of(text), machine, None, tolerance=tol,
                               time_only=True)["cycle_time_s"]


@pytest.mark.parametrize("name", ["zigzag", "thesis_corners"])
@pytest.mark.parametrize("preset_name", ["router1k-jerk", "table5.1-xyz-jerk"])
def test_a_tolerance_does_not_make_several_corners_slower_than_exact(name, preset_name):
    # main before issue 21's fallback: thesis_corners (G64) at 0.02 mm took 1.094 s against
    # 0.945 s exact on the router, 0.589 s against 0.526 s on the table; the zigzag's single
    # "corner" joined its first and last legs, 0.98 mm off the path
    m = preset(preset_name)
    text = ZIGZAG if name == "zigzag" else \
        (SAMPLES / "thesis_corners.nc").read_text().replace("G61", "G64")
    exact, tolerant = _exact_and_tolerance(text, m, 0.02)
    assert tolerant <= exact
    _check(text, m, 0.02)


coord_01 = st.integers(-30, 30).map(lambda v: v / 10.0)


ZIGZAG_ARC = ("G21 G90 G17\nG1 X1 Y0.3 F3000\nX2 Y0\nX3 Y0.3\nG2 X4 Y0.3 I0.5 J0\n"
              "G1 X5 Y0\nX6 Y0.3\nM2")


@pytest.mark.parametrize("preset_name", ["router1k-jerk", "table5.1-xyz-jerk"])
def test_corners_around_an_arc_rest_where_that_is_faster(preset_name):
    # the arc keeps the stretch from being a polyline; on main at 0.02 mm it took 0.846 s
    # against 0.837 s exact on the router, 0.3978 s against 0.3930 s on the table
    m = preset(preset_name)
    exact, tolerant = _exact_and_tolerance(ZIGZAG_ARC, m, 0.02)
    assert tolerant <= exact
    _check(ZIGZAG_ARC, m, 0.02)


@st.composite
def polyline(draw):
    """A program of 3-6 straight moves at one feed, from the origin."""
    points = draw(st.lists(st.tuples(coord_01, coord_01), min_size=3, max_size=6))
    feed = draw(st.sampled_from([600, 3000, 12000]))
    moves = [f"G1 X{x:.1f} Y{y:.1f}" for x, y in points]
    return "\n".join(["G21 G90 G17", moves[0] + f" F{feed}", *moves[1:], "M2"]), len(points)



@settings(max_examples=max(EXAMPLES // 4, 4), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(polyline(), st.sampled_from([0.01, 0.05, 0.2]))
def test_random_polylines_with_a_tolerance_are_not_slower_than_exact(program_moves, tol):
    text, moves = program_moves
    m = preset("router1k-jerk")
    exact, tolerant = _exact_and_tolerance(text, m, tol)
    assert tolerant <= exact + moves * m.servo_period       # a servo period per corner
    _check(text, m, tol)
