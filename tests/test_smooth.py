"""The tolerance smoother: hand-computed corners, where it must not round, and the band kept
by the planned trajectory on random polylines."""

import io
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.machine.config import preset
from cncinterp.stream.segments import Arc, Line, Segment, turn_angle
from cncinterp.pipeline.planner import plan_program
from cncinterp.path.budget import TOLERANCE_MARGIN
from cncinterp.path.smooth import (SMOOTHERS, CornerReport, corner_deviation,
                                   corner_radius, parabola_deviation)

from .conftest import DATA, lines_of, run_plan, segments
from .guarantees import check_trajectory


def smoothed(text, machine, tol, smoother="arc"):
    from cncinterp.program.interpreter import Interpreter
    report = CornerReport()
    items = list(SMOOTHERS[smoother](Interpreter(machine).run(lines_of(text)), tol, report))
    return [i for i in items if isinstance(i, Segment)], report


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_a_blend_is_jerk_limited_only_if_both_its_legs_are(xy, smoother):
    """G64 R0 clears a segment's ``jerk``; the trimmed legs keep their own, a blend between
    a leg with it and one without has none (its line: the outgoing move's)."""
    text = ("G1 X2.5 F600\nG64 R0\nY2.5\nG3 X0 Y5 I-2.5 J0\nG64 R0.5\nG1 X-2.5 Y2.5\n"
            "X-5 Y2.5\nM2")
    segs, report = smoothed(text, xy, 0.1, smoother)
    assert report.rounded == 3
    assert [(s.line, s.jerk) for s in segs] == [
        (1, True), (3, False), (3, False), (4, False), (6, False), (6, True), (7, True),
        (7, True)]
    assert type(segs[3]).__name__ == "Trimmed"


def test_right_angle_corner_radius_by_hand(xy):
    segs, report = smoothed("G1 X2.5 F7200\nY2.5\nM2", xy, 0.1)
    assert [type(s) for s in segs] == [Line, Arc, Line]
    r = (0.1 - TOLERANCE_MARGIN) / (math.sqrt(2) - 1)     # the circle tangent to both legs
    assert segs[1].radius == pytest.approx(r)
    assert segs[0].end == pytest.approx([2.5 - r, 0.0])
    assert segs[2].start == pytest.approx([2.5, r])
    assert report.max_deviation == pytest.approx(0.1 - TOLERANCE_MARGIN)
    assert corner_deviation(corner_radius(0.1, math.pi / 2), math.pi / 2) == pytest.approx(0.1)


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_straight_line_and_reversal_left_alone(xy, smoother):
    segs, report = smoothed("G1 X1 F600\nX2\nX0\nM2", xy, 0.1, smoother)
    assert all(isinstance(s, Line) for s in segs) and report.rounded == 0
    assert [s.end.tolist() for s in segs] == [[1, 0], [2, 0], [0, 0]]


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_circle_as_cam_writes_it_is_pulled_inward_within_the_band(xy, smoother):
    # a circle of radius 5 as a 72-gon: every vertex is a 5 degree corner
    pts = [(5 * math.cos(2 * math.pi * k / 72), 5 * math.sin(2 * math.pi * k / 72))
           for k in range(73)]
    text = "\n".join([f"G0 X{pts[0][0]:.6f} Y{pts[0][1]:.6f}", f"G1 F3000 X{pts[1][0]:.6f} "
                                                                  f"Y{pts[1][1]:.6f}"] +
                     [f"X{x:.6f} Y{y:.6f}" for x, y in pts[2:]] + ["M2"])
    tol = 0.01
    segs, report = smoothed(text, xy, tol, smoother)
    assert report.rounded == 71                 # every vertex but the start and end (stops)
    r = np.concatenate([np.linalg.norm(s.points(np.linspace(0, s.length, 50)), axis=1)
                        for s in segs if not isinstance(s, Line)])
    r_vertex = 5.0
    assert r.max() <= r_vertex + 1e-9           # inside: the filter shrinks the circle
    assert r.min() >= r_vertex - tol            # but by no more than the band


@pytest.mark.parametrize("text", [
    "G1 X1 F600\nG4 P0.1\nY1\nM2",          # dwell
    "G1 X1 F600\nM0\nY1\nM2",               # pause
    "G61 G1 X1 F600\nY1\nM2",               # exact path mode
    "G61.1 G1 X1 F600\nY1\nM2",             # exact stop mode
    "G0 X1\nG1 Y1 F600\nM2",                # rapid to feed
    "G1 X1 F600\nG0 Y1\nM2",                # feed to rapid
])
@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_no_rounding_where_it_must_not(xy, text, smoother):
    assert smoothed(text, xy, 0.1, smoother)[1].rounded == 0


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_no_rounding_of_a_plunge(xyz, smoother):
    assert smoothed("G1 X1 F600\nZ-1\nX2\nM2", xyz, 0.1, smoother)[1].rounded == 0


def test_average_filter_length_from_5_11_and_adaptive_uses_the_band(xy):
    from cncinterp.path.parabola import Parabola
    tol = 0.1
    segs, report = smoothed("G1 X2.5 F7200\nY2.5\nM2", xy, tol, "average")
    blend = [s for s in segs if isinstance(s, Parabola)][0]
    half = 2 * (tol - TOLERANCE_MARGIN) / math.sqrt(2)       # N v dT / 2, N from (5.11)
    assert np.vstack([blend.start, blend.ctrl, blend.end]) == pytest.approx(
        np.array([[2.5 - half, 0], [2.5, 0], [2.5, half]]))
    assert report.max_deviation == pytest.approx(parabola_deviation(half, math.pi / 2))
    assert report.max_deviation == pytest.approx((tol - TOLERANCE_MARGIN) / 2)
    _, report = smoothed("G1 X2.5 F7200\nY2.5\nM2", xy, tol, "adaptive")
    assert report.max_deviation == pytest.approx(tol - TOLERANCE_MARGIN)


def test_adaptive_is_the_default_and_no_slower_than_average_or_arc(xy):
    text = "G1 X2.5 F7200\nY2.5\nX0 Y5\nX-1\nM2"
    times = {sm: run_plan_tol(text, xy, 0.2, sm)[0]["cycle_time_s"] for sm in SMOOTHERS}
    assert list(SMOOTHERS)[0] == "adaptive"
    assert times["adaptive"] <= times["average"] and times["adaptive"] <= times["arc"]


def test_g64_p_overrides_the_command_line(xy):
    segs, report = smoothed("G64 P0.01 G1 X2 F600\nY2\nG64\nX0\nY0\nM2", xy, 0.2)
    # a corner takes the smaller tolerance of its two moves; G64 without P: the default 0.2
    devs = [corner_deviation(a.radius, abs(a.sweep)) for a in segs if isinstance(a, Arc)]
    expected = [0.01, 0.01, 0.2]
    assert devs == pytest.approx([e - TOLERANCE_MARGIN for e in expected], abs=1e-9)


def test_short_legs_shrink_the_arc(xy):
    segs, _ = smoothed("G1 X0.1 F600\nY0.1\nX0.2\nM2", xy, 0.5)
    arcs = [s for s in segs if isinstance(s, Arc)]
    assert len(arcs) == 2
    for a in arcs:    # tangent points within the legs, neighbouring corners do not overlap
        assert a.radius * math.tan(abs(a.sweep) / 2) <= 0.1 + 1e-12


@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_faster_with_tolerance_and_inside_the_band(xy, smoother):
    text = "G1 X2.5 F7200\nY2.5\nM2"
    exact, _ = run_plan(text, xy)
    for tol in (0.1, 0.4):
        summary, cols = run_plan_tol(text, xy, tol, smoother)
        assert summary["cycle_time_s"] < exact["cycle_time_s"]
        check_trajectory(cols, xy, [s for s in segments(text, xy) if isinstance(s, Segment)],
                         path_tol=tol, corner_tol=tol)
        assert summary["tolerance_used_mm"] <= summary["tolerance_allowed_mm"] == tol


def run_plan_tol(text, machine, tol, smoother="adaptive"):
    import io
    from cncinterp.pipeline.planner import plan_program
    buf = io.BytesIO()
    s = plan_program(lines_of(text), machine, buf, tolerance=tol, smoother=smoother)
    buf.seek(0)
    header = buf.readline().decode().strip().split(",")
    data = np.loadtxt(buf, delimiter=",", ndmin=2)
    return s, {name: data[:, i] for i, name in enumerate(header)}


@st.composite
def polyline(draw):
    n = draw(st.integers(2, 6))
    pts = [(0.0, 0.0)]
    for _ in range(n):
        x, y = pts[-1]
        pts.append((round(x + draw(st.floats(-3, 3)), 3), round(y + draw(st.floats(-3, 3)), 3)))
    f = draw(st.sampled_from([600, 3000, 7200, 12000]))
    tol = draw(st.sampled_from([0.005, 0.02, 0.1, 0.5]))
    smoother = draw(st.sampled_from(list(SMOOTHERS)))
    lines = [f"G1 X{pts[1][0]} Y{pts[1][1]} F{f}"] + [f"X{x} Y{y}" for x, y in pts[2:]] + ["M2"]
    return "\n".join(lines), tol, smoother


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "40")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(polyline())
def test_random_polylines_stay_in_the_band(case):
    text, tol, smoother = case
    m = preset("table5.1")
    programmed = [s for s in segments(text, m) if isinstance(s, Segment)]
    summary, cols = run_plan_tol(text, m, tol, smoother)
    check_trajectory(cols, m, programmed, {s.line: s.feed for s in programmed},
                     path_tol=tol, corner_tol=tol)


# -- every corner kind (issue 10) --------------------------------------------------------------

CORNER_KINDS = {
    "line-arc": "G1 X2 F3000\nG2 X4 Y0 I1 J0\nM2",
    "arc-arc": "G1 X1 F3000\nG2 X3 Y0 I1 J0\nG2 X5 Y0 I1 J1\nM2",
    "arc-line XZ": "G18 G1 X1 F3000\nG2 X2 Z-1 I0 K-1\nG1 X3\nM2",
    "line-spline": "G1 X1 F3000\nG5 X2 Y1 I0.3 J0.6 P-0.2 Q0.4\nG1 X3\nM2",
    "helix-line": "G1 X1 F3000\nG3 X1 Y0 Z-0.5 I-0.5 J0\nG1 X2 Y0.5\nM2",
    "3-D lines": "G1 X1 Z-0.3 F3000\nX2 Y0.5 Z-0.1\nX2.5 Y1.5 Z0\nM2",
    "G19 arc-arc": "G19 G1 Y1 F3000\nG2 Y3 Z0 J1 K0\nG2 Y5 Z0 J1 K1\nM2",
}


@pytest.mark.parametrize("name", list(CORNER_KINDS))
@pytest.mark.parametrize("smoother", list(SMOOTHERS))
def test_every_corner_kind_is_rounded_within_the_band(xyz, name, smoother):
    text = CORNER_KINDS[name]
    tol = 0.05
    exact, _ = run_plan_tol(text, xyz, 0.0, smoother)
    segs, report = smoothed(text, xyz, tol, smoother)
    programmed = [s for s in segments(text, xyz) if isinstance(s, Segment)]
    corners = sum(0.01 < turn_angle(a.tangent(a.length), b.tangent(0.0)) < 3.0
                  for a, b in zip(programmed, programmed[1:]))
    assert corners >= 1
    assert report.rounded == corners and report.max_deviation <= tol
    summary, cols = run_plan_tol(text, xyz, tol, smoother)
    check_trajectory(cols, xyz, programmed, {s.line: s.feed for s in programmed},
                     path_tol=tol, corner_tol=tol)
    assert summary["cycle_time_s"] < exact["cycle_time_s"]


def test_a_ramp_corner_with_z_is_rounded_but_a_plunge_is_not(xyz):
    assert smoothed("G1 X1 Z-0.2 F600\nX2 Y0.5 Z-0.3\nM2", xyz, 0.1)[1].rounded == 1
    assert smoothed("G1 X1 F600\nZ-1\nX2\nM2", xyz, 0.1)[1].rounded == 0


FAST_COARSE = {"servo_period": 5e-4, "axes": {
    "x": {"vmax": 3000.0, "amax": 30000.0}, "y": {"vmax": 3000.0, "amax": 30000.0},
    "z": {"vmax": 1500.0, "amax": 15000.0}}}


def test_margin_covers_the_chords_of_the_written_positions():
    """A motion with |a| <= A leaves the chord of one servo period by up to A T^2 / 8: on a
    30 000 mm/s^2 machine at 0.5 ms that is 1.3 um, so a 2 um band leaves no room for a blend
    there (the corner stays exact), and a 10 um band keeps the written polyline within it
    (this corner's samples were 2.5 um from the corner at 2 um before)."""
    from cncinterp.machine.config import machine_from_dict
    from cncinterp.path.budget import ToleranceBudget
    m = machine_from_dict(FAST_COARSE)
    chord = math.sqrt(2 * 30000.0**2 + 15000.0**2) * 5e-4**2 / 8
    assert ToleranceBudget.of(m).margin == pytest.approx(TOLERANCE_MARGIN + chord)
    assert ToleranceBudget.of(None).margin == TOLERANCE_MARGIN
    text = "G21 G90 G17\nG0 X0 Y0 Z0\nG1 X0.016 Y0.000 F1000\nG1 X0.024 Y0.013 F1000\nM2"
    programmed = [s for s in segments(text, m) if isinstance(s, Segment)]
    for tol, rounded in ((0.002, 0), (0.01, 1)):
        summary, cols = run_plan_tol(text, m, tol, "arc")
        assert summary["corners_rounded"] == rounded
        check_trajectory(cols, m, programmed, {s.line: s.feed for s in programmed},
                         path_tol=tol, corner_tol=tol)


def test_band_samples_are_numpys_linspace_bit_for_bit():
    # the band check's samples decide which blends are kept: the fast path must not move them
    from cncinterp.path.smooth import BAND_SAMPLES, _samples
    rng = np.random.default_rng(7)
    for _ in range(300):
        a = rng.normal(0.0, 10.0, 3) * 10.0 ** rng.integers(-6, 3)
        b = a + rng.normal(0.0, 1.0, 3) * 10.0 ** rng.integers(-8, 2)
        b[rng.integers(0, 3)] = a[0] if rng.random() < 0.3 else b[0]    # zero steps too
        for start, stop in ((a, b), (0.0, float(abs(b[1]))), (float(a[2]), float(b[2]))):
            want = np.linspace(start, stop, BAND_SAMPLES)
            assert np.array_equal(_samples(start, stop), want)
            assert np.array_equal(np.signbit(_samples(start, stop)), np.signbit(want))


def test_band_check_matches_the_distance_to_the_sampled_polyline():
    from cncinterp.path.smooth import _two_way_deviation
    rng = np.random.default_rng(8)
    for _ in range(50):
        drawn = np.cumsum(rng.normal(0.0, 1.0, (9, 3)), axis=0)
        replaced = np.cumsum(rng.normal(0.0, 1.0, (7, 3)), axis=0)

        def far(points, poly):
            a, b = poly[:-1], poly[1:]
            ab = b - a
            u = np.clip(np.einsum("mkd,kd->mk", points[:, None] - a, ab) /
                        np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
            gap = points[:, None] - a - u[:, :, None] * ab
            return np.sqrt(np.min(np.sum(gap * gap, axis=2), axis=1)).max()
        want = max(far(drawn, replaced), far(replaced, drawn))
        assert _two_way_deviation(drawn, replaced) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("machine,leg,feed", [("table5.1", 2.5, 7200), ("router1k", 10.0, 6000)])
@pytest.mark.parametrize("tol", [0.0005, 0.001, 0.0012])
def test_a_tolerance_below_the_exact_corners_own_is_not_slower(machine, leg, feed, tol):
    """Issue 22: a tolerance whose blend could use no more than the exact corner's CORNER_TOL
    passes the corner exact (1 um took 89.12 ms against 88.92 exact on the thesis corner, 414
    against 404 ms on the router)."""
    m = preset(machine)
    text = f"G21 G90 G17\nG1 X{leg} F{feed}\nG1 Y{leg}\nM2"
    exact = plan_program(lines_of(text), m, io.BytesIO())["cycle_time_s"]
    rounded = plan_program(lines_of(text), m, io.BytesIO(), tolerance=tol)["cycle_time_s"]
    assert rounded <= exact


@pytest.mark.parametrize("tol", [0.05, 0.2])
def test_a_full_circle_before_a_corner_gets_no_cusp_blend(tol):
    """A 0.16 mm full circle (G2 back to its start), a line, a spline that turns back: the
    blend may not take the whole circle, whose start is the corner (a parabola with its
    control point on an end had a curvature of 2.4e31 /mm and the knots 1e16 elements).
    Found by a fuzz campaign; it crashed at e045157 too."""
    m = preset("router1k")
    text = (DATA / "full_circle_into_a_corner.nc").read_text()
    summary, cols = run_plan(text, m, tolerance=tol)
    check_trajectory(cols, m, segments(text, m), path_tol=tol, corner_tol=tol)
    assert 80.0 < summary["cycle_time_s"] < 100.0
