"""A corner tolerance on machines with axes beyond X Y Z (issue 23): the band bounds the XYZ
path (LinuxCNC's G64 P), the other axes follow the blends within their own limits, a join
where such an axis reverses is passed at rest, and the band stage leaves their moves alone."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.path.band import fit_band
from cncinterp.path.budget import ToleranceBudget
from cncinterp.path.parabola import Parabola
from cncinterp.path.smooth import SMOOTHERS, CornerReport
from cncinterp.program.interpreter import Interpreter
from cncinterp.stream.axes import axis_roles
from cncinterp.stream.segments import Segment

from .conftest import lines_of, run_plan
from .guarantees import check_trajectory, dense_path, distance_to_path, exact_distance_to_path
from .test_axes import axes_program, check_feed_rule, machine, moves


def xyz_columns(m):
    return [k for k, a in enumerate(m.axes) if a in "xyz"]


def check_xyz_band(cols, m, segs, tol):
    """The written XYZ positions stay within ``tol`` (mm) of the programmed XYZ path, and
    every programmed XYZ corner within ``tol`` of the written XYZ polyline: the band both
    ways, on X Y Z only."""
    if not segs:
        return
    xyz = xyz_columns(m)
    pos = np.stack([cols[m.axes[k]] for k in xyz], axis=1)
    path = dense_path(segs, spacing=1e-3)[:, xyz]
    assert distance_to_path(pos, path).max() <= tol
    corners = np.array([s.end[xyz] for s in segs])
    assert exact_distance_to_path(corners, pos).max() <= tol


def plan_checked(text, m, tol, smoother="adaptive"):
    """Plan ``text`` at ``tol`` mm and check every guarantee: the axes' limits (all axes,
    check_trajectory), the feed rule, the XYZ band. Returns the summary and the columns."""
    segs = moves(text, m)
    summary, cols = run_plan(text, m, tolerance=tol, smoother=smoother)
    check_trajectory(cols, m, segs, {s.line: s.feed for s in segs}, path_tol=math.inf,
                     corner_tol=math.inf)
    check_feed_rule(cols, m, segs)
    check_xyz_band(cols, m, segs, tol)
    assert summary["window_overflows"] == 0
    return summary, cols


FOUR_AXIS = """G21 G90 G17
G0 X0 Y0 Z0 A0
G1 X10 Y0 A20 F1200
G1 X10 Y10 A40
G1 X0 Y10 A60
G2 X0 Y0 I0 J-5 A80
G1 X-5 Y-2 A100
M2"""

FIVE_AXIS = """G21 G90 G17
G0 X0 Y0 Z0 A0 B0
G1 X10 Y0 A20 B-10 F1200
G1 X10 Y10 Z-1 A40 B-15
G1 X0 Y10 A60 B-30
G1 X0 Y0 Z0 A90 B-40
M2"""

XYZU = """G21 G90 G17
G0 X0 Y0 Z0 U0
G1 X10 Y0 U2 F1200
G1 X10 Y10 U4
G3 X15 Y15 I0 J5 U5
G1 X0 Y15 U8
G1 X0 Y0 U9
M2"""


@pytest.mark.parametrize("letters, text", [("xyza", FOUR_AXIS), ("xyzab", FIVE_AXIS),
                                           ("xyzu", XYZU)])
@pytest.mark.parametrize("smoother", ["adaptive", "average"])
def test_a_tolerance_rounds_corners_where_other_axes_move(letters, text, smoother):
    m = machine(letters)
    tol = 0.05
    summary, _ = plan_checked(text, m, tol, smoother)
    exact, _ = run_plan(text, m)
    assert summary["corners_rounded"] >= 3
    assert summary["cycle_time_s"] < exact["cycle_time_s"]


def test_the_blend_is_the_xyz_corners_own_and_the_rotary_axis_follows_it():
    """A 90 degree XY corner with A turning 18 deg/mm: the blend's XYZ path is the adaptive
    parabola of the XY corner alone (its apex on the tolerance less the margin), and A
    follows it, from its value h before the corner's XYZ point to its value h after."""
    from cncinterp.path.smooth import adaptive_half

    m = machine("xyza")
    text = "G1 X5 A90 F600\nG1 Y5 A180\nM2"
    report = CornerReport()
    budget = ToleranceBudget.of(m, 0.05)
    items = SMOOTHERS["adaptive"](Interpreter(m).run(lines_of(text)), budget, report)
    blend, = [s for s in items if isinstance(s, Parabola)]
    usable = 0.05 - budget.margin
    h = adaptive_half(usable, 0.5 * math.pi, 3)
    assert report.rounded == 1 and report.max_deviation == pytest.approx(usable)
    assert blend.start == pytest.approx([5.0 - h, 0.0, 0.0, 90.0 - 18.0 * h])
    assert blend.end == pytest.approx([5.0, h, 0.0, 90.0 + 18.0 * h])
    assert blend.ctrl.tolist() == [5.0, 0.0, 0.0, 90.0]
    # XYZ's share of the tangent is 5 / |(5, 90)| at the ends, sqrt(2) 5 / |(5, 5, 180)| at
    # the apex: the legs' feed keeps X Y Z at F10 mm/s at most on the whole blend
    legs = moves(text, m)
    assert blend.feed == legs[0].feed == legs[1].feed
    u = np.linspace(0.0, 1.0, 1001)
    w = (blend.ctrl - blend.start) + u[:, None] * (blend.end - 2 * blend.ctrl + blend.start)
    share = np.linalg.norm(w[:, :3], axis=1) / np.linalg.norm(w, axis=1)
    assert blend.feed * share.max() == pytest.approx(10.0, rel=1e-9)


def test_a_blend_whose_xyz_share_peaks_inside_it_is_slower_than_its_legs():
    """A leg along X with A turning, then one along X and a little Y with B turning: the
    blend's tangent has more X Y Z inside it than at either end (A and B trade places), so
    its feed is the XYZ feed over that largest share (below both legs' feeds)."""
    m = machine("xyzab")
    text = "G1 X5 A90 F600\nG1 X10 Y1 B90\nM2"
    items = SMOOTHERS["adaptive"](Interpreter(m).run(lines_of(text)), ToleranceBudget.of(m, 0.05), None)
    blend, = [s for s in items if isinstance(s, Parabola)]
    legs = moves(text, m)
    u = np.linspace(0.0, 1.0, 100001)
    w = (blend.ctrl - blend.start) + u[:, None] * (blend.end - 2 * blend.ctrl + blend.start)
    share = np.linalg.norm(w[:, :3], axis=1) / np.linalg.norm(w, axis=1)
    assert share.max() > 1.01 * share[0]
    assert blend.feed < min(s.feed for s in legs)
    assert blend.feed * share.max() == pytest.approx(10.0, rel=1e-6)
    assert blend.feed * share.max() <= 10.0


@pytest.mark.parametrize("letters, word", [("xyza", "A"), ("xyzab", "B"), ("xyzw", "W")])
def test_a_join_where_an_other_axis_reverses_is_passed_exact(letters, word):
    m = machine(letters)
    text = f"G1 X10 {word}30 F1200\nG1 Y10 {word}0\nG1 X0 {word}-10\nM2"
    summary, cols = plan_checked(text, m, 0.05)
    assert summary["corners_rounded"] == 1       # the second corner: no reversal
    k = m.axes.index(word.lower())
    other = cols[m.axes[k]]
    assert other.max() == pytest.approx(30.0, abs=1e-3)     # its turning point, reached
    top = int(np.argmax(other))
    speed = np.abs(np.diff(other[top - 1:top + 2])) / m.servo_period
    assert speed.max() <= m.amax[k] * m.servo_period * 2     # at rest there, to a tick


def test_a_band_run_with_a_rotary_move_stays_as_programmed():
    m = machine("xyza")
    zigzag = "\n".join(f"G1 X{0.2 * i:g} Y{0.01 * (i % 2):g}" + (" A5" if i == 6 else "")
                       for i in range(1, 12))
    text = f"G1 X0 Y0 F600\n{zigzag}\nM2"
    budget = ToleranceBudget.of(m, 0.05)
    tagged = Interpreter(m).run(lines_of(text))
    out = [s for s in fit_band(tagged, budget) if isinstance(s, Segment)]
    a_moves = [s for s in out if abs(s.end[3] - s.start[3]) > 1e-7]   # TINY
    assert [s.line for s in a_moves] == [7]
    assert a_moves[0].start.tolist() == [1.0, 0.01, 0.0, 0.0]   # its vertices as programmed
    assert a_moves[0].end.tolist() == [1.2, 0.0, 0.0, 5.0]


def test_an_xyz_machine_keeps_untagged_segments():
    from cncinterp.machine.config import preset

    m = preset("table5.1-xyz")
    segs = list(Interpreter(m).run(lines_of("G1 X1 F600\nG1 Y1")))
    assert all(s.machine_axes is None for s in segs if isinstance(s, Segment))
    assert axis_roles("XYZA")[0].tolist() == [0, 1, 2]
    assert axis_roles("XYAW")[1].tolist() == [2, 3]


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 5, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["xyza", "xyzab", "xyzaw"]).flatmap(
    lambda letters: st.tuples(st.just(letters), axes_program(letters))),
    st.sampled_from([0.01, 0.05, 0.2]))
def test_random_programs_with_other_axes_and_a_tolerance_keep_every_guarantee(case, tol):
    """test_axes' random programs (lines, arcs, rapids, moves of the other axes alone) in
    G64 P ``tol`` instead of G61."""
    letters, text = case
    assert text.startswith("G21 G90 G17 G61\n")
    plan_checked(text.replace("G61", f"G64 P{tol:g}", 1), machine(letters, period=1e-3), tol)


def test_a_jerk_limited_five_axis_machine_keeps_jmax_on_every_axis():
    from cncinterp.machine.config import machine_from_dict

    axes = {a: {"vmax": 360.0, "amax": 3600.0, "jmax": 1e5} if a in "ab" else
            {"vmax": 100.0, "amax": 1000.0, "jmax": 3e4} for a in "xyzab"}
    m = machine_from_dict({"servo_period": 1e-3, "axes": axes}, source="jerk5.toml")
    summary, _ = plan_checked(FIVE_AXIS, m, 0.05)           # check_trajectory: check_jerk
    assert summary["corners_rounded"] == 3
