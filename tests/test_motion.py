"""The motion codes (motion.py) against hand-computed geometry (mm, rad): G0/G1, arcs in every
plane and helices, G5/G5.1 splines, G5.2/G5.3 NURBS, G28/G30, and their refusals."""

import math

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.stream.segments import Arc, Bezier

from .interpreting import moves, refusal_table


def test_arc_ijk_incremental_cw_and_ccw(xy):
    cw = moves("G1 X1 Y0 F60\nG2 X0 Y-1 I-1 J0", xy)[1]
    assert isinstance(cw, Arc) and cw.sweep == pytest.approx(-math.pi / 2)
    ccw = moves("G1 X1 Y0 F60\nG3 X0 Y-1 I-1 J0", xy)[1]
    assert ccw.sweep == pytest.approx(3 * math.pi / 2)
    assert ccw.length == pytest.approx(1.5 * math.pi)


def test_arc_absolute_centre_g90_1(xy):
    a = moves("G90.1 G1 X1 Y0 F60\nG3 X-1 Y0 I0 J0", xy)[1]
    assert a.center == pytest.approx([0, 0]) and a.sweep == pytest.approx(math.pi)


def test_full_circle_and_turns(xy):
    a = moves("G1 X1 Y0 F60\nG3 X1 Y0 I-1 J0", xy)[1]
    assert a.sweep == pytest.approx(2 * math.pi)
    b = moves("G1 X1 Y0 F60\nG2 X1 Y0 I-1 J0 P3", xy)[1]
    assert b.sweep == pytest.approx(-6 * math.pi)


@pytest.mark.parametrize("r,sweep", [(1.0, math.pi / 2), (-1.0, 3 * math.pi / 2)])
def test_arc_r_form_short_and_long(xy, r, sweep):
    a = moves(f"G1 X1 Y0 F60\nG3 X0 Y1 R{r}", xy)[1]
    assert a.sweep == pytest.approx(sweep)
    assert a.radius == pytest.approx(1.0)


def test_r_arcs_on_address_only_lines(xy):
    segs = moves("G1 X1 Y0 F60\nG3 X0 Y1 R1\nX-1 Y0 R1", xy)
    assert isinstance(segs[2], Arc) and segs[2].end.tolist() == [-1, 0]


@pytest.mark.parametrize("plane,code,words,normal", [
    ("G18", "G3", "X0 Z1 I-1 K0", 1),      # ZX plane
    ("G19", "G3", "Y0 Z1 J-1 K0", 0),      # YZ plane
])
def test_arcs_in_other_planes(xyz, plane, code, words, normal):
    start = "X1" if plane == "G18" else "Y1"
    a = moves(f"{plane} G1 {start} F60\n{code} {words}", xyz)[1]
    p = a.points(np.array([0.0, a.length / 2, a.length]))
    assert np.allclose(p[:, normal], 0.0)
    assert np.linalg.norm(p[1]) == pytest.approx(1.0)


def test_arc_direction_in_g18_follows_the_right_hand_rule(xyz):
    # In G18 the plane is (Z, X): counter-clockwise seen from +Y goes from +Z to +X.
    a = moves("G18 G1 Z1 F60\nG3 X1 Z0 K-1 I0", xyz)[1]
    assert a.sweep == pytest.approx(math.pi / 2)


def test_helical_arc(xyz):
    a = moves("G1 X1 F60\nG3 X1 Y0 Z-2 I-1 J0", xyz)[1]
    assert a.length == pytest.approx(math.hypot(2 * math.pi, 2))
    assert a.points(np.array([a.length / 2]))[0][2] == pytest.approx(-1.0)


def test_g5_cubic_with_continuation(xy):
    segs = moves("G5 X1 Y1 I0 J1 P0 Q1 F60\nG5 X2 Y0 P0 Q1", xy)
    b1, b2 = segs
    assert isinstance(b1, Bezier)
    assert b1.ctrl.tolist() == [[0, 0], [0, 1], [1, 2], [1, 1]]
    # I J omitted: first control point mirrors the previous P Q (tangent continuity)
    assert b2.ctrl[1].tolist() == [1, 0]
    assert b1.tangent(b1.length) == pytest.approx(b2.tangent(0.0))


def test_g5_1_quadratic(xy):
    b = moves("G5.1 X2 Y0 I1 J1 F60", xy)[0]
    assert b.ctrl.tolist() == [[0, 0], [1, 1], [2, 0]]


def test_g0_moves_are_rapid_and_feed_not_needed(xy):
    segs = moves("G0 X5", xy)
    assert segs[0].rapid


def test_g28_through_intermediate_point_to_home():
    m = machine_from_dict({"servo_period": 1e-3, "home": [10.0, 20.0],
                           "axes": {"x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}}})
    segs = moves("G0 X1 Y1\nG28 X5", m)
    assert [s.end.tolist() for s in segs] == [[1, 1], [5, 1], [10, 1]]
    segs = moves("G0 X1 Y1\nG28", m)
    assert segs[-1].end.tolist() == [10, 20]


def test_g28_g91_z0_as_fusion_writes_it(xyz):
    m = machine_from_dict({"servo_period": 1e-3, "home": [0.0, 0.0, 50.0], "axes": {
        "x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}, "z": {"vmax": 1, "amax": 1}}})
    segs = moves("G0 Z5\nG28 G91 Z0\nG90", m)
    assert segs[-1].end.tolist() == [0, 0, 50]


def test_g30_uses_its_own_home():
    m = machine_from_dict({"servo_period": 1e-3, "home": [10.0, 20.0], "home_g30": [-5.0, 7.0],
                           "axes": {"x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}}})
    segs = moves("G0 X1 Y1\nG30", m)
    assert segs[-1].end.tolist() == [-5, 7]


def test_r_arc_in_g19(xyz):
    a = moves("G19 G1 Y1 F60\nG2 Y0 Z-1 R1", xyz)[1]
    assert isinstance(a, Arc) and a.radius == pytest.approx(1.0)
    assert a.points(np.array([a.length / 2]))[0][0] == 0.0


def test_nurbs_quarter_circle_is_exact(xy):
    """A quadratic rational B-spline with weights 1, sqrt(2)/2, 1 is an exact circular arc."""
    w = math.sqrt(2) / 2
    segs = moves(f"G0 X1 Y0\nG5.2 L3 X1 Y1 P{w!r} F60\nX0 Y1 P1\nG5.3", xy)
    n = segs[1]
    assert type(n).__name__ == "Nurbs" and n.end.tolist() == [0, 1]
    s = np.linspace(0.0, n.length, 401)
    p = n.points(s)
    assert np.abs(np.hypot(p[:, 0], p[:, 1]) - 1.0).max() < 1e-12      # on the curve
    assert n.length == pytest.approx(math.pi / 2, abs=1e-9)
    assert np.diff(np.hypot(*np.diff(p, axis=0).T)).std() < 1e-6     # arc-length spacing
    assert n.tangent(0.0) == pytest.approx([0, 1]) and n.curvature == pytest.approx(1.0)


def test_nurbs_of_order_2_is_the_control_polygon_and_first_weight(xy):
    segs = moves("G0 X0 Y0\nG5.2 P2 L2 F60\nX1 Y0\nX1 Y1\nG5.3", xy)
    n = segs[-1]
    assert n.length == pytest.approx(2.0)
    assert n.points(np.array([0.5, 1.5])) == pytest.approx(np.array([[0.5, 0], [1, 0.5]]))
    assert n.weights.tolist() == [2, 1, 1]


test_nurbs_errors = refusal_table("xy", [
    ("G5.2 X1 Y1 F60\nX2 Y0", "not closed with G5.3", 1),
    ("G5.2 X1 Y1 F60\nG5.3", "needs at least 3 control points"),
    ("G91 G5.2 X1 Y1 F60", "incremental"),
    ("G5.2 X1 Y1 P0 F60", "weight P must be positive"),
    ("G5.2 X1 Y1 F60\nG1 X2", "G1 inside a NURBS block"),
    ("G5.2 X1 F60", "needs both X and Y"),
    ("G5.3 F60", "without an open NURBS block"),
    ("G18 G5.2 X1 Z1 F60", "G5.2 in the ZX plane needs an axis this machine lacks"),
])


@pytest.mark.parametrize("plane,words,axes", [
    ("G18", ("Z", "X"), (2, 0)), ("G19", ("Y", "Z"), (1, 2))])
def test_nurbs_in_g18_and_g19_planes(xyz, plane, words, axes):
    """The quarter circle of test_nurbs_quarter_circle_is_exact in the XZ and YZ planes: the
    plane's two axis words, the third axis held."""
    a, b = words
    w = math.sqrt(2) / 2
    text = (f"G0 X0 Y0 Z0\nG0 {a}1 {b}0\n{plane} G5.2 L3 {a}1 {b}1 P{w!r} F60\n"
            f"{a}0 {b}1 P1\nG5.3")
    n = moves(text, xyz)[-1]
    assert type(n).__name__ == "Nurbs" and n.plane == axes
    p = n.points(np.linspace(0.0, n.length, 201))
    assert np.abs(np.hypot(p[:, axes[0]], p[:, axes[1]]) - 1.0).max() < 1e-12
    third = 3 - sum(axes)
    assert np.all(p[:, third] == 0.0) and n.length == pytest.approx(math.pi / 2, abs=1e-9)


test_nurbs_plane_errors = refusal_table("xyz", [
    ("G18 G5.2 X1 Y1 F60", "word Y is not valid for G5.2 in this plane"),
    ("G18 G5.2 X1 F60", "a NURBS control point needs both Z and X"),
    ("G5.2 X1 Y1 F60\nG18 X2 Y1", "plane changed inside a NURBS block (G5.2)"),
    ("G10 L2 P1 R30\nG19 G5.2 Y1 Z1 F60", "in a rotated coordinate system"),
])
