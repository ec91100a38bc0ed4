"""The cycle-time split against hand-computed trapezoids, a dwell and a corner (table5.1:
vmax 120 mm/s, amax 5000 mm/s^2 per axis, 25 kHz)."""

import numpy as np
import pytest

from cncinterp.timing import timeloss
from cncinterp.program.interpreter import Interpreter
from cncinterp.pipeline.planner import plan_program
from cncinterp.pipeline.stages import plan_positions
from cncinterp.timing.timeloss import PARTS, TimeLoss

from .conftest import lines_of

A = 5000.0          # mm/s^2
T = 4e-5            # s


def split(text, machine, **kw):
    summary = plan_program(lines_of(text), machine, None, **kw)
    tl = summary["time_lost"]
    assert sum(tl[p] for p in PARTS) == pytest.approx(summary["cycle_time_s"], abs=1e-9)
    assert tl["cycle_time_s"] == pytest.approx(summary["cycle_time_s"], abs=1e-9)
    return tl


def test_single_line_from_rest_is_a_trapezoid(xy):
    # 100 mm/s over 10 mm: ramps of v/a = 0.02 s over 1 mm each, 8 mm cruise = 0.08 s
    tl = split("G1 X10 F6000\nM2", xy)
    assert tl["at_feed_s"] == pytest.approx(0.08, rel=2e-3)
    # the planner's ramps are a few servo periods longer (its margins under amax)
    assert tl["accel_curves_s"] == pytest.approx(0.04, abs=5 * T)
    assert tl["joins_corners_s"] == 0.0
    assert tl["stops_dwells_s"] <= 2 * T
    # a ramp from rest takes twice the time of its length at the feed: 0.02 s lost in all
    assert tl["total_lost_s"] == pytest.approx(0.02, abs=5 * T)
    assert tl["lost_s"]["accel_curves_s"] == pytest.approx(0.02, abs=5 * T)
    assert tl["lost_s"]["at_feed_s"] == pytest.approx(0.0, abs=1e-6)
    worst = tl["worst_lines"][0]
    assert worst["line"] == 1 and worst["text"] == "G1 X10 F6000"
    assert worst["length_mm"] == pytest.approx(10.0, abs=1e-6)
    assert worst["feed_mm_s"] == pytest.approx(100.0)


def test_feed_above_the_axis_limit_is_measured_against_the_limit(xy):
    # F9000 = 150 mm/s on X, whose limit is 120 mm/s: ramps of 0.024 s over 1.44 mm
    tl = split("G1 X10 F9000\nM2", xy)
    assert tl["at_feed_s"] == pytest.approx((10 - 2 * 1.44) / 120, rel=2e-3)
    assert tl["accel_curves_s"] == pytest.approx(0.048, abs=5 * T)
    assert tl["worst_lines"][0]["feed_mm_s"] == pytest.approx(120.0, rel=1e-3)


def test_rapid_is_measured_against_its_rapid_speed(xy):
    tl = split("G0 X10\nM2", xy)
    assert tl["at_feed_s"] == pytest.approx((10 - 2 * 1.44) / 120, rel=2e-3)


def test_dwell_counts_as_a_stop_on_its_own_line(xy):
    tl = split("G1 X10 F6000\nG4 P0.5\nG1 X20\nM2", xy)
    assert tl["stops_dwells_s"] == pytest.approx(0.5, abs=3 * T)
    assert tl["accel_curves_s"] == pytest.approx(0.08, abs=10 * T)
    assert tl["at_feed_s"] == pytest.approx(0.16, rel=2e-3)
    worst = tl["worst_lines"][0]
    assert worst["line"] == 2 and worst["text"] == "G4 P0.5"
    assert worst["lost_s"] == pytest.approx(0.5, abs=3 * T)


def test_corner_slowdown_is_at_the_join(xy):
    # exact-mode 90 degree corner (within 0.5 um): each leg brakes from 100 mm/s to the
    # corner's few mm/s over one braking distance (1 mm), at most 2 v / a = 0.04 s at the
    # join; the corner's ramp spans most of its two flanks, so the speed there is about
    # sqrt((2 - s) A l / sqrt(2)) = 3.2 mm/s (flank l = 4 x 0.5 um / ((2 - s) sin 45)); the
    # ramps from and to rest at the ends take 0.04 s
    tl = split("G1 X10 F6000\nG1 Y10\nM2", xy)
    assert 2 * (100 - 3.2) / A - 5 * T <= tl["joins_corners_s"] <= 2 * 100 / A
    assert tl["accel_curves_s"] == pytest.approx(0.04, abs=5 * T)
    assert tl["at_feed_s"] == pytest.approx(0.16, rel=2e-3)
    assert tl["lost_s"]["joins_corners_s"] == pytest.approx(0.5 * tl["joins_corners_s"],
                                                            rel=0.05)


def test_tolerance_moves_time_from_the_join_to_the_feed(xy):
    exact = split("G1 X10 F6000\nG1 Y10\nM2", xy)
    rounded = split("G1 X10 F6000\nG1 Y10\nM2", xy, tolerance=0.1)
    assert rounded["joins_corners_s"] < 0.8 * exact["joins_corners_s"]
    assert rounded["accel_curves_s"] == pytest.approx(exact["accel_curves_s"], abs=2 * T)
    assert rounded["total_lost_s"] < exact["total_lost_s"]


def test_collinear_join_at_feed_loses_nothing(xy):
    tl = split("G1 X5 F6000\nG1 X10\nM2", xy)
    assert tl["joins_corners_s"] <= 2 * T
    assert tl["at_feed_s"] == pytest.approx(0.08, rel=2e-3)


def _ticks(text, machine):
    """(items, positions (m, d), lines (m,)) of a planned program."""
    items = list(Interpreter(machine).run(lines_of(text)))
    chunks = list(plan_positions(iter(items), machine))
    return items, np.vstack([c[0] for c in chunks]), np.concatenate([c[1] for c in chunks])


PROGRAM = "G1 X10 F6000\nG1 Y10\nG4 P0.01\nG2 X0 Y10 I-5 J0 F3000\nG0 X3 Y3\nG1 X0 Y0\nM2"


def test_chunked_equals_whole(xy):
    items, pos, line = _ticks(PROGRAM, xy)
    results = []
    for cuts in ([], [1, 2, 1000, 1001, 5000], list(range(0, len(pos), 997))):
        tl = TimeLoss(xy)
        list(tl.watch(iter(items)))
        ratios = [tl.add(p, n) for p, n in zip(np.split(pos, cuts), np.split(line, cuts),
                                               strict=True)]
        assert sum(len(r) for r in ratios) == len(pos)
        results.append(tl.summary())
    for r in results[1:]:
        for p in PARTS:
            assert r[p] == pytest.approx(results[0][p], abs=1e-12)
        assert [w["line"] for w in r["worst_lines"]] == \
            [w["line"] for w in results[0]["worst_lines"]]


def test_ratio_is_speed_over_feed(xy):
    items, pos, line = _ticks("G1 X10 F6000\nM2", xy)
    tl = TimeLoss(xy)
    list(tl.watch(iter(items)))
    ratio = tl.add(pos, line)
    assert ratio[0] == 1.0
    v = np.linalg.norm(np.diff(pos, axis=0), axis=1) / T
    assert np.allclose(ratio[1:], v / 100.0)
    assert ratio.max() == pytest.approx(1.0, abs=1e-4)


def test_memory_is_bounded_and_pruning_keeps_the_worst(xy, monkeypatch):
    # 600 short zig-zag lines, each corner slower than the one before
    rows = ["G1 X0 Y0 F6000"] + [f"G1 X{0.5 * i:.3f} Y{(i % 2) * 0.05 * (1 + i / 100):.4f}"
                                 for i in range(1, 600)] + ["M2"]
    text = "\n".join(rows)
    whole = split(text, xy)
    monkeypatch.setattr(timeloss, "KEEP_LINES", 50)
    tl = TimeLoss(xy)
    summary = plan_program(lines_of(text), xy, None, timeloss=tl)
    pruned = summary["time_lost"]
    assert [w["line"] for w in pruned["worst_lines"]] == \
        [w["line"] for w in whole["worst_lines"]]
    assert all(w["text"] for w in pruned["worst_lines"])
    assert len(tl.per_line) <= 50 and len(tl.segs) <= 5 and len(tl.spans) <= 5
    assert len(tl.texts) <= 60


def test_a_line_met_again_is_located_like_a_new_one(xy):
    # an O-word loop runs the same source lines again: 40 short moves on lines 1 and 2, the
    # planner's look-ahead holding many of them at once
    moves = [f"G1 X{0.2 * (i + 1):.1f} Y{0.1 * (i % 2):.1f} F3000" for i in range(40)]
    unique = plan_program(list(enumerate(moves, 1)), xy, None)["time_lost"]
    looped = plan_program([(1 + i % 2, t) for i, t in enumerate(moves)], xy, None)["time_lost"]
    for p in PARTS:
        assert looped[p] == pytest.approx(unique[p], abs=1e-12)
    assert unique["joins_corners_s"] > 0.5 * unique["cycle_time_s"]
    assert {w["line"] for w in looped["worst_lines"]} == {1, 2}
    assert sum(w["lost_s"] for w in looped["worst_lines"]) == \
        pytest.approx(looped["total_lost_s"], abs=1e-9)


def test_curvature_held_arc_is_along_curves(xy):
    # a circle of 1 mm radius holds 100 mm/s down to sqrt(a r) = 70.7 mm/s: one line from
    # rest to rest has no join, so all of it is below the feed along the curve
    alone = split("G2 X0 Y0 I0 J1 F6000\nM2", xy)
    assert alone["accel_curves_s"] == pytest.approx(alone["cycle_time_s"])
    assert alone["joins_corners_s"] == 0.0
    # between two lines, the arc's middle (beyond 1.5 braking distances, 1.5 mm, of its
    # ends) still counts along the curve: (2 pi - 3) mm at 70.7 mm/s, besides the 0.04 s
    # of ramps from and to rest
    tl = split("G1 X10 F6000\nG2 X10 Y0 I0 J1\nG1 X20\nM2", xy)
    middle = (2 * np.pi - 3.0) / np.sqrt(A * 1.0)
    assert tl["accel_curves_s"] - 0.04 == pytest.approx(middle, rel=0.05)
    assert tl["at_feed_s"] == pytest.approx(0.16, rel=2e-3)
