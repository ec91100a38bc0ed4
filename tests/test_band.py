"""The band along the path: runs of short lines smoothed inside the tolerance (issue 10.3)."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.path.band import BandReport, _kept, _slope_limited, fit_band, smooth_vertices
from cncinterp.machine.config import machine_from_dict
from cncinterp.stream.segments import Segment
from cncinterp.program.interpreter import Interpreter

from .conftest import DATA, SHARED, lines_of, segments
from .guarantees import check_trajectory
from .test_smooth import run_plan_tol

ROUTER = machine_from_dict({"servo_period": 0.001, "axes": {
    "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0},
    "z": {"vmax": 50.0, "amax": 500.0}}})


def zigzag(n=200, seg=0.2, amplitude=0.1, feed=6000):
    """``n`` segments of ``seg`` mm, vertices alternately 0 and ``amplitude`` off the x axis."""
    dx = math.sqrt(seg**2 - amplitude**2)
    moves = [f"G1 X{k * dx:.4f} Y{(k % 2) * amplitude:.4f}" for k in range(1, n + 1)]
    return "G21 G90 G17\nG0 X0 Y0\n" + f"{moves[0]} F{feed}\n" + "\n".join(moves[1:]) + "\nM2"


def test_a_zigzag_inside_the_band_becomes_its_centre_line():
    """Farther than the largest window (2 mm, 10 vertices) from the ends; nearer, the
    windows reach past the ends and the path heads from them to the centre line."""
    dx = math.sqrt(0.2**2 - 0.1**2)
    v = np.column_stack([np.arange(41) * dx, (np.arange(41) % 2) * 0.1])
    new, moved = smooth_vertices(v, 0.06, 2.0)
    assert np.allclose(new[[0, -1]], v[[0, -1]])
    inner = new[10:-10]
    assert np.allclose(inner[:, 1], 0.05, atol=2e-3)
    assert moved.max() <= 0.06



def test_the_last_inner_vertex_is_smoothed_like_the_first():
    """The window of the run's last inner vertex is cut to the room before the end, a
    difference of cumulated lengths that falls short of the last leg by a rounding: the
    vertex is averaged all the same (an even zig-zag ends on a peak, which was left at
    0.1 mm, a sharp turn just before the end that cost 2 % of the zig-zag's time)."""
    dx = math.sqrt(0.2**2 - 0.1**2)
    for n in (40, 200):
        v = np.column_stack([np.arange(n + 1) * dx, (np.arange(n + 1) % 2) * 0.1])
        new, moved = smooth_vertices(v, 0.06, 2.0)
        assert new[1, 1] == pytest.approx(0.05, abs=1e-3)
        assert new[-2, 1] == pytest.approx(0.05, abs=1e-3)
        assert moved.max() <= 0.06


@settings(deadline=None)             # the first call compiles the kernel
@given(st.lists(st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 20.0)), min_size=2,
                max_size=40), st.sampled_from([0.25, 1.0]))
def test_slope_limited_windows_are_the_largest_below_the_ladder_that_change_slowly(pairs, c):
    legs, h = map(np.array, zip(*pairs))
    s = np.concatenate([[0.0], np.cumsum(legs[1:])])
    out = _slope_limited(h, s, c)
    assert np.all(out <= h)
    assert np.all(np.abs(np.diff(out)) <= c * np.diff(s) * (1 + 1e-12) + 1e-12)
    brute = np.min(h[None, :] + c * np.abs(s[:, None] - s[None, :]), axis=1)
    assert np.allclose(out, brute, rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(not (SHARED / "gcode").is_dir(), reason="../shared is not beside the checkout")
def test_a_slow_cam_pocket_gets_shorter_in_the_band():
    """cncjs_tball-pocket (1.67 mm/s: its time is its length) at 0.8 mm: windows that stood
    on different steps of the ladder left a ripple that made the band's path 0.4 mm longer
    than the program's 698 mm; the slope-limited windows make it shorter."""
    from itertools import islice

    from cncinterp.program.interpreter import read_lines
    with open(SHARED / "gcode" / "cncjs_tball-pocket.gcode", "rb") as f:
        lines = list(islice(read_lines(f, "tball"), 3000))
    items = list(Interpreter(ROUTER).run(lines))

    def length(segs):
        return sum(s.length for s in segs if isinstance(s, Segment) and not s.rapid)
    banded = list(fit_band(iter(items), 0.8, BandReport(), amax=1000.0))
    assert length(banded) < 0.99 * length(items)


def test_moves_of_a_micron_are_dropped_within_the_band():
    """CAM writes moves of a micron or less between ordinary ones (tball-pocket has 100 of
    them in 3000 lines), each a corner the planner passes slowly: at 0.01 mm their inner
    vertices are dropped (within 0.1 q of the vertex kept before them), the rest smoothed."""
    moves, x = [], 0.0
    for k in range(30):
        x += 0.2
        y = 0.05 * math.sin(0.3 * k)
        moves.append(f"G1 X{x:.4f} Y{y:.4f}")
        if k % 5 == 2:
            moves.append(f"G1 X{x:.4f} Y{y + 0.0003:.4f}")         # a 0.3 um move
    text = "G21 G90 G17\nG0 X0 Y0\n" + f"{moves[0]} F100\n" + "\n".join(moves[1:]) + "\nM2"
    report = BandReport()
    items = list(fit_band(Interpreter(ROUTER).run(lines_of(text)), 0.01, report, amax=1000.0))
    lines = [i for i in items if isinstance(i, Segment)]
    assert min(seg.length for seg in lines) > 0.001
    assert report.max_deviation <= 0.0085 + 1e-12
    assert all(seg.blend >= 0.01 - report.max_deviation - 1e-12 for seg in lines)
    summary, cols = run_plan_tol(text, ROUTER, 0.01)
    segs = [s for s in segments(text, ROUTER) if isinstance(s, Segment)]
    check_trajectory(cols, ROUTER, segs, {s.line: s.feed for s in segs}, path_tol=0.01,
                     corner_tol=0.01)

def _wiggly(corners, step=0.1, wiggle=0.006):
    """G1 moves of about ``step`` mm along the polyline ``corners`` (x, y mm), alternately
    ``wiggle`` mm to either side (CAM's rounding noise), through each corner exactly."""
    moves, sign = [], 1.0
    for (x0, y0), (x1, y1) in zip(corners, corners[1:]):
        n = max(int(round(math.hypot(x1 - x0, y1 - y0) / step)), 1)
        nx, ny = -(y1 - y0), x1 - x0
        norm = math.hypot(nx, ny)
        for k in range(1, n + 1):
            u, off = k / n, (wiggle * sign if k < n else 0.0)
            sign = -sign
            moves.append((x0 + u * (x1 - x0) + off * nx / norm,
                          y0 + u * (y1 - y0) + off * ny / norm))
    return moves


def test_a_sliver_does_not_drop_a_corner_the_path_comes_back_to():
    """A vertex within a sliver's length of the run's end is dropped only in the chain of
    such vertices before the end: a loop that ends 1 um from one of its corners keeps that
    corner (it was cut by 2.3 times the tolerance)."""
    loop = _wiggly([(0, 0), (5, 0), (5, 2), (7, 2), (7, -2), (5, -2), (5, -0.001)])
    at = next(i for i, (x, _) in enumerate(loop) if x >= 2.0)
    loop.insert(at + 1, (loop[at][0] + 0.0005, loop[at][1]))           # a 0.5 um move
    vertices = np.array([(0.0, 0.0)] + loop)
    keep = _kept(vertices, 0.002)
    assert keep[vertices.tolist().index([5.0, 0.0])] and not keep[at + 2]
    back = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0], [2.0, 1e-3], [2.0, 1e-4]])
    assert _kept(back, 0.002).tolist() == [True, True, True, False, True]
    text = ("G21 G90 G17\nG0 X0 Y0\n" + "\n".join(f"G1 X{x:.4f} Y{y:.4f} F3000"
                                                 for x, y in loop) + "\nM2")
    summary, cols = run_plan_tol(text, ROUTER, 0.02)
    segs = [s for s in segments(text, ROUTER) if isinstance(s, Segment)]
    check_trajectory(cols, ROUTER, segs, {s.line: s.feed for s in segs}, path_tol=0.02,
                     corner_tol=0.02)


def test_a_back_and_forth_longer_than_the_band_is_kept():
    """X0 -> X-1 -> X0 -> X-1: the average would put both middle vertices at X-0.5, on the
    programmed line but 0.5 mm from where they were: a retrace is not averaged away."""
    v = np.array([[0.0, 0.0], [-1.0, 0.0], [0.0, 0.0], [-1.0, 0.0]])
    new, moved = smooth_vertices(v, 0.06, 2.0)
    assert moved.max() <= 0.06
    assert np.array_equal(new, v)


def test_zigzag_plans_as_fast_as_a_straight_line():
    """Issue 10's target: at 0.1 mm, at most 1.1 x a straight line of the same length."""
    text = zigzag()
    straight = "G21 G90 G17\nG0 X0 Y0\nG1 X40 F6000\nM2"
    zz, cols = run_plan_tol(text, ROUTER, 0.1)
    line, _ = run_plan_tol(straight, ROUTER, 0.1)
    assert zz["cycle_time_s"] <= 1.1 * line["cycle_time_s"]
    segs = [s for s in segments(text, ROUTER) if isinstance(s, Segment)]
    check_trajectory(cols, ROUTER, segs, {s.line: s.feed for s in segs}, path_tol=0.1,
                     corner_tol=0.1)


def test_a_polygon_of_long_sides_is_left_to_the_corner_smoother():
    text = "G1 X20 F6000\nY20\nX0\nY0\nM2"
    report = BandReport()
    items = list(fit_band(Interpreter(ROUTER).run(lines_of(text)), 0.1, report))
    assert report.moved == 0 and len([i for i in items if isinstance(i, Segment)]) == 4


def test_no_band_without_a_tolerance_or_with_g64_q0():
    for text, tol in ((zigzag(20), 0.0), ("G64 P0.1 Q0\n" + zigzag(20), 0.0)):
        report = BandReport()
        list(fit_band(Interpreter(ROUTER).run(lines_of(text)), tol, report))
        assert report.moved == 0


def test_a_run_does_not_span_a_change_of_the_jerk_mode():
    """G64 R0 halfway along a zigzag: each half is a run of its own, whose smoothed lines
    keep the mode of the moves they replace (the lines before R0 jerk-limited)."""
    lines = zigzag(60).splitlines()
    lines.insert(33, "G64 R0")                  # line 34, after the zigzag's 31st move
    text = "\n".join(lines)
    report = BandReport()
    items = list(fit_band(Interpreter(ROUTER).run(lines_of(text)), 0.1, report))
    segs = [i for i in items if isinstance(i, Segment)]
    assert report.moved > 0 and {s.jerk for s in segs} == {True, False}
    assert all(s.jerk == (s.line < 34) for s in segs)
    last = [s for s in segments(text, ROUTER) if isinstance(s, Segment) and s.line == 33]
    assert segs[[s.line for s in segs].index(35) - 1].end.tolist() == last[0].end.tolist()


@st.composite
def noisy_polyline(draw):
    """Short segments along a wavy line with CAM-like noise, rounded to 3 decimals."""
    n = draw(st.integers(5, 60))
    step = draw(st.floats(0.05, 0.5))
    noise = draw(st.floats(0.0, 0.2))
    bend = draw(st.floats(-0.3, 0.3))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    x = y = 0.0
    heading = 0.0
    moves = []
    for _ in range(n):
        heading += bend * step + rng.normal(0.0, noise)
        x, y = x + step * math.cos(heading), y + step * math.sin(heading)
        moves.append(f"G1 X{x:.3f} Y{y:.3f}")
    feed = draw(st.sampled_from([600, 3000, 6000]))
    return "G21 G90 G17\nG0 X0 Y0\n" + f"{moves[0]} F{feed}\n" + "\n".join(moves[1:]) + "\nM2"


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 3, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(noisy_polyline(), st.sampled_from([0.01, 0.05, 0.2]), st.sampled_from([None, 1.0, 3.0]))
def test_random_polylines_keep_the_band_the_limits_and_the_end(text, tol, q_share):
    """Also with G64 Q at or above P (``q_share`` of it), which leaves the band stage the
    whole tolerance but its BAND_RESERVE."""
    if q_share is not None:
        text = text.replace("G0 X0 Y0\n", f"G0 X0 Y0\nG64 P{tol:g} Q{q_share * tol:g}\n")
    segs = [s for s in segments(text, ROUTER) if isinstance(s, Segment)]
    summary, cols = run_plan_tol(text, ROUTER, tol)
    check_trajectory(cols, ROUTER, segs, {s.line: s.feed for s in segs}, path_tol=tol,
                     corner_tol=tol)
    # the summary's planned deviation: within the tolerance, and what the samples show
    from cncinterp.path.budget import ToleranceBudget
    from .guarantees import distance_to_path
    dev = summary["path_deviation_mm"]
    assert dev["used"] <= dev["allowed"] + 1e-12 <= tol + 1e-12
    path = np.vstack([segs[0].start[:2]] + [s.end[:2] for s in segs])
    samples = np.column_stack([cols["x"], cols["y"]])
    assert distance_to_path(samples, path).max() <= dev["used"] + ToleranceBudget.of(ROUTER).margin + 1e-6


def test_g64_q_at_p_leaves_the_corners_their_reserve():
    """G64 P0.02 Q0.02 on a noisy polyline (tests/data/band_q_equals_p.nc, found by a
    review's fuzzing): the band stage may move the path by the tolerance less BAND_RESERVE,
    so the corners whose legs it used are still reached within P (they were 0.47 um out)."""
    text = (DATA / "band_q_equals_p.nc").read_text()
    summary, cols = run_plan_tol(text, ROUTER, 0.0)
    segs = [s for s in segments(text, ROUTER) if isinstance(s, Segment)]
    check_trajectory(cols, ROUTER, segs, {s.line: s.feed for s in segs}, path_tol=0.02,
                     corner_tol=0.02)
    assert summary["path_deviation_mm"]["used"] <= 0.02
