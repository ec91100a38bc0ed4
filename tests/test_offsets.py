"""Coordinate systems (cncinterp.program.offsets): rotation G10 L2 R about Z as LinuxCNC 2.9 does it
(machine = Rz(R) (program + G92) + G5x + tool), against hand-computed machine positions (mm)."""

import math

import numpy as np
import pytest

from cncinterp.stream.segments import Arc, Bezier
from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter
from cncinterp.program.offsets import rotate_xy

from .conftest import lines_of
from .interpreting import refusal_table

R2 = math.sqrt(2.0)
R3 = math.sqrt(3.0)


def run(text, machine):
    """(segments without stops, interpreter) of a program."""
    it = Interpreter(machine)
    return [s for s in it.run(lines_of(text)) if not isinstance(s, Stop)], it


def ends(text, machine):
    segs, it = run(text, machine)
    return np.array([s.end for s in segs]), it


def test_rotate_xy_turns_counter_clockwise_and_keeps_z():
    assert rotate_xy(np.array([1.0, 0.0, 7.0]), 90.0) == pytest.approx([0.0, 1.0, 7.0])
    v = np.array([3.0, 4.0, 1.0])
    assert rotate_xy(v, 0.0) is v                      # no rounding without rotation
    assert rotate_xy(np.array([[1.0, 1.0, 0.0]]), 45.0) == pytest.approx(
        np.array([[0.0, R2, 0.0]]))


def test_a_square_in_a_rotated_g55(xyz):
    # G55 at (10, 5), turned 30 degrees: (x, y) -> (10 + x cos30 - y sin30, 5 + x sin30 + y cos30)
    got, it = ends("G10 L2 P2 X10 Y5 R30\nG55 G1 X0 Y0 F600\nX20\nY20\nX0\nY0", xyz)
    assert got == pytest.approx(np.array([
        [10.0, 5.0, 0.0],
        [10.0 + 10 * R3, 15.0, 0.0],                   # (20, 0)
        [10.0 + 10 * R3 - 10.0, 15.0 + 10 * R3, 0.0],  # (20, 20)
        [0.0, 5.0 + 10 * R3, 0.0],                     # (0, 20)
        [10.0, 5.0, 0.0]]))
    sides = np.linalg.norm(np.diff(got, axis=0), axis=1)
    assert sides == pytest.approx([20.0] * 4)
    assert it.params[5420] == pytest.approx(0.0) and it.params[5421] == pytest.approx(0.0)


def test_incremental_moves_follow_the_rotated_axes(xyz):
    got, _ = ends("G10 L2 P1 R90\nG91 G1 X1 F600\nY2\nZ-1", xyz)
    assert got == pytest.approx(np.array([[0, 1, 0], [-2, 1, 0], [-2, 1, -1]]))


def test_an_arc_under_rotation_stays_an_exact_arc(xyz):
    # G54 turned 90 degrees: program (10, 0) is machine (0, 10), (0, 10) is (-10, 0)
    for words in ("I-10 J0", "R10"):
        segs, _ = run(f"G10 L2 P1 R90\nG0 X10 Y0\nG3 X0 Y10 {words} F600", xyz)
        arc = segs[1]
        assert isinstance(arc, Arc) and arc.plane == (0, 1)
        assert arc.start == pytest.approx([0, 10, 0]) and arc.end == pytest.approx([-10, 0, 0])
        assert arc.center == pytest.approx([0, 0]) and arc.radius == pytest.approx(10.0)
        assert arc.sweep == pytest.approx(math.pi / 2)
    # G90.1: the absolute centre (5, 5) of G54 at (100, 0) turned 90 degrees is (95, 5)
    segs, _ = run("G10 L2 P1 X100 R90\nG90.1 G0 X5 Y0\nG2 X5 Y10 I5 J5 F600", xyz)
    assert segs[1].center == pytest.approx([95, 5])
    assert segs[1].end == pytest.approx([90, 5, 0]) and segs[1].sweep == pytest.approx(-math.pi)


def test_g10_l20_in_a_rotated_system(xyz):
    # machine (-4, 3) is program (3, 4) in G54 turned 90 degrees; L20 X0 Y0 moves the origin
    # there, so X1 is machine (-4, 3) + (0, 1)
    got, it = ends("G10 L2 P1 R90\nG0 X3 Y4\nG10 L20 P1 X0 Y0\nG0 X1", xyz)
    assert got == pytest.approx(np.array([[-4, 3, 0], [-4, 4, 0]]))
    assert [it.params[k] for k in (5221, 5222, 5230)] == pytest.approx([-4, 3, 90])
    # only X given: the point then reads (1, 4), the origin is (-4, 3) - Rz(90)(1, 4) = (0, 2),
    # and Y0 goes to program (1, 0): machine (0, 2) + (0, 1)
    got, it = ends("G10 L2 P1 R90\nG0 X3 Y4\nG10 L20 P1 X1\nG0 Y0", xyz)
    assert [it.params[k] for k in (5221, 5222)] == pytest.approx([0, 2])
    assert it.params[5420] == pytest.approx(1.0) and it.params[5421] == pytest.approx(0.0)
    assert got[-1] == pytest.approx([0, 3, 0])


def test_rotation_parameters_are_written_and_read_back(xyz):
    _, it = run("G10 L2 P2 R15\nG10 L2 P9 X1 R-7.5", xyz)
    assert it.params[5250] == 15.0 and it.params[5390] == -7.5 and it.params[5230] == 0.0
    got, it = ends("#5270 = 45\nG56 G0 X1", xyz)     # G56's R slot, written by the program
    assert got == pytest.approx(np.array([[1 / R2, 1 / R2, 0]]))
    assert it.rotations["G56"] == 45.0
    assert it.params[5021] == pytest.approx(1 / R2)  # machine position, as #<_abs_x>


def test_linuxcnc_rotation_cases(xyz):
    """rotation/g53 and rotation/g28 of LinuxCNC's tests up to their G0 A1 (axis A is refused
    here); the machine points follow from the canonical calls LinuxCNC printed."""
    got, it = ends("G10 L2 P2 X0 Y0 Z0 R45\nG55\nG0 X1 Y1\nG53 X1 Y1\nG92 X0 Y0\n"
                   "G0 X1 Y1\nG53 G0 X1 Y1\nG56", xyz)
    # G92 X0 Y0 at machine (1, 1) = program (sqrt 2, 0): offset (sqrt 2, 0) in the rotated frame
    assert got == pytest.approx(np.array([[0, R2, 0], [1, 1, 0], [1, 1 + R2, 0],
                                          [1, 1, 0]]))
    assert it.params[5211] == pytest.approx(R2) and it.params[5212] == pytest.approx(0.0)
    # in G56 (no rotation) the point reads (1 - sqrt 2, 1), as LinuxCNC's -0.4142, 1.0
    assert it.params[5420] == pytest.approx(1 - R2) and it.params[5421] == pytest.approx(1.0)
    got, it = ends("G10 L2 P2 X0 Y0 R45\nG10 L2 P3 X0 Y0\nG55\nG0 X10 Y10\nG28.1\nG28\n"
                   "G56", xyz)
    assert got == pytest.approx(np.array([[0, 10 * R2, 0]]))
    assert it.params[5420] == pytest.approx(0.0) and it.params[5421] == pytest.approx(10 * R2)


def test_g10_l10_tool_offset_in_a_rotated_system(xyz):
    # at the machine origin in G54 turned 90 degrees, X1 needs the tool offset -Rz(90)(1, 0)
    _, it = run("G10 L2 P1 R90\nT1 M6\nG10 L10 P1 X1\nG43", xyz)
    assert it.tools[1].offset == pytest.approx([0, -1, 0])
    assert it.params[5420] == pytest.approx(1.0) and it.params[5421] == pytest.approx(0.0)


def test_splines_and_cycles_under_rotation(xyz):
    segs, _ = run("G10 L2 P1 R90\nG0 X0 Y0\nG5.1 X2 Y0 I1 J1 F600", xyz)
    assert isinstance(segs[0], Bezier)
    assert segs[0].ctrl == pytest.approx(np.array([[0, 0], [-1, 1], [0, 2]]))
    # the exact NURBS quarter circle of program (1, 0) -> (0, 1) around G54's origin (10, 0),
    # turned 90 degrees: machine (10, 1) -> (9, 0), still on the unit circle around (10, 0)
    w = math.sqrt(2) / 2
    segs, _ = run(f"G10 L2 P1 X10 R90\nG0 X1 Y0\nG5.2 L3 X1 Y1 P{w!r} F60\nX0 Y1 P1\nG5.3",
                  xyz)
    p = segs[1].points(np.linspace(0.0, segs[1].length, 101))
    assert segs[1].end == pytest.approx([9, 0, 0]) and p[0][:2] == pytest.approx([10, 1])
    assert np.abs(np.hypot(p[:, 0] - 10, p[:, 1]) - 1.0).max() < 1e-12
    got, _ = ends("G10 L2 P1 R90\nG0 Z5\nG98 G81 X1 Y0 Z-1 R1 F60", xyz)
    assert got == pytest.approx(np.array([[0, 0, 5], [0, 1, 5], [0, 1, 1], [0, 1, -1],
                                          [0, 1, 5]]))


test_rotation_refusals = refusal_table("xyz", [
    ("G10 L20 P1 X1 R30", "R not allowed in G10 L20"),
    ("G10 L2 P1 R30\nG18 G2 X1 Z0 I0.5 K0 F60", "rotated coordinate system"),
    ("G10 L2 P1 R30\nG19 G3 Y1 Z0 R0.5 F60", "rotated coordinate system"),
    ("G10 L2 P1 R30\nG18 G41.1 D2\nG1 X5 F60", "cutter radius compensation in G18", 2),
    ("G41.1 D2\nG1 X5 F60\nG10 L2 P0 R30", "Cannot change the active coordinate system"),
    ("G41.1 D2\nG1 X5 F60\nG55", "Cannot change coordinate systems"),
])


def test_rotation_with_g17_cutter_compensation_is_the_rotated_offset_path(xyz):
    # G41.1 D2 (radius 1) left of X+ in G54 turned 90 degrees: the path's left side is -X
    plain, _ = ends("G41.1 D2\nG1 X10 F600\nY10\nG40 G1 X0 Y0", xyz)
    turned, _ = ends("G10 L2 P1 R90\nG41.1 D2\nG1 X10 F600\nY10\nG40 G1 X0 Y0", xyz)
    assert turned == pytest.approx(rotate_xy(plain, 90.0))
