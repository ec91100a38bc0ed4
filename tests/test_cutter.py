"""Cutter radius compensation (cutter.py) against hand-computed offset paths (mm): entry and
exit moves, outside corners (an arc around the corner), inside corners (the intersection),
lines and arcs offset by the radius, and LinuxCNC's errors with their line."""

import math

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.program.cutter import CutterComp, sweep_of
from cncinterp.stream.segments import Arc, Line

from .conftest import refusal as error
from .conftest import segments
from .interpreting import moves


@pytest.fixture
def mill():
    """An XY machine with tool 1 of diameter 2 mm (radius 1) and tool 2 of 0.5 mm."""
    return machine_from_dict({"servo_period": 1e-3, "tools": {
        "1": {"length": 0.0, "diameter": 2.0}, "2": {"length": 0.0, "diameter": 0.5}},
        "axes": {a: {"vmax": 100.0, "amax": 1000.0} for a in "xy"}})


def path(segs):
    """(kind, start, end, centre or None) rounded to 1e-9 mm, one tuple a segment."""
    out = []
    for s in segs:
        centre = tuple(np.round(s.center, 9)) if isinstance(s, Arc) else None
        out.append((type(s).__name__, tuple(np.round(s.start, 9) + 0.0),
                    tuple(np.round(s.end, 9) + 0.0), centre))
    return out


SQUARE = """G0 X0 Y-5
G41 D1
G1 X0 Y0 F600
Y10
X10
Y0
X0
G40 G0 X-5 Y-5
"""


def test_square_outside_corners_get_arcs_of_the_tool_radius(mill):
    # Clockwise round the square 0..10 with the tool on the left (outside), r = 1 mm.
    segs = moves(SQUARE, mill)
    assert path(segs) == [
        ("Line", (0, 0), (0, -5), None),                   # G0 to the start
        ("Line", (0, -5), (-1, 0), None),                  # entry: end offset by r
        ("Line", (-1, 0), (-1, 10), None),
        ("Arc", (-1, 10), (0, 11), (0, 10)),               # around the corner point
        ("Line", (0, 11), (10, 11), None),
        ("Arc", (10, 11), (11, 10), (10, 10)),
        ("Line", (11, 10), (11, 0), None),
        ("Arc", (11, 0), (10, -1), (10, 0)),
        ("Line", (10, -1), (0, -1), None),
        ("Line", (0, -1), (-5, -5), None),                 # exit: to the programmed point
    ]
    for arc in segs[3:8:2]:
        assert arc.radius == pytest.approx(1.0) and arc.sweep == pytest.approx(-math.pi / 2)
    assert segs[-1].rapid and not segs[2].rapid


def test_offset_moves_keep_the_jerk_mode_of_their_programmed_move(mill):
    """G64 R0 (no jerk limit) set inside the square reaches the offset lines and the corner
    arcs, which take the mode of the move they lead into, as they take its line."""
    text = SQUARE.replace("X10\nY0\nX0", "G64 R0\nX10\nY0\nG64 R1\nX0")
    segs = moves(text, mill)
    assert path(segs) == path(moves(SQUARE, mill))
    assert [s.jerk for s in segs] == [True] * 3 + [False] * 4 + [True] * 3


def test_inside_corner_is_cut_at_the_intersection(mill):
    # +X then +Y with the tool on the left: the inside of the turn; offsets y = 1 and x = 9.
    segs = moves("G0 X-5 Y0\nG41 D1\nG1 X0 F600\nX10\nY10\nG40 X12", mill)
    assert path(segs)[1:] == [
        ("Line", (-5, 0), (0, 1), None),
        ("Line", (0, 1), (9, 1), None),
        ("Line", (9, 1), (9, 10), None),
        ("Line", (9, 10), (12, 10), None),
    ]


@pytest.mark.parametrize("code,radius,line_y", [("G41", 9.0, 1.0), ("G42", 11.0, -1.0)])
def test_line_then_tangent_arc_offsets_the_radius(mill, code, radius, line_y):
    # A line along +X, then a CCW quarter arc round (10, 10): the tool inside (G41, R - r)
    # or outside (G42, R + r); the join stays tangent, so no corner move.
    text = f"G0 X-5 Y0\n{code} D1\nG1 X0 F600\nX10\nG3 X20 Y10 I0 J10\nG40 G1 X30"
    segs = moves(text, mill)
    line, arc = segs[2], segs[3]
    assert line.end == pytest.approx([10.0, line_y])
    assert isinstance(arc, Arc) and arc.center == pytest.approx([10.0, 10.0])
    assert arc.radius == pytest.approx(radius) and arc.radius_end == pytest.approx(radius)
    assert arc.end == pytest.approx([10.0 + radius, 10.0])
    assert arc.sweep == pytest.approx(math.pi / 2)
    assert segs[4].start == pytest.approx(arc.end) and segs[4].end == pytest.approx([30, 10])


def test_g41_1_takes_the_diameter_itself(mill):
    with_table = moves(SQUARE, mill)
    direct = moves(SQUARE.replace("G41 D1", "G41.1 D2"), mill)
    assert path(direct) == path(with_table)
    # A negative diameter swaps the side: G42.1 D-2 is G41.1 D2.
    assert path(moves(SQUARE.replace("G41 D1", "G42.1 D-2"), mill)) == path(with_table)
    # D in inches under G20: D0.1 is 2.54 mm, r = 1.27 mm.
    segs = moves("G20\n" + SQUARE.replace("G41 D1", "G41.1 D0.1"), mill)
    assert segs[1].end == pytest.approx([-1.27, 0.0])


def test_entry_move_ends_perpendicular_to_itself(mill):
    # From (0,0) to (10,10) with the tool on the right: the end (10,10) + r (1,-1)/sqrt 2.
    segs = moves("G42 D1\nG1 X10 Y10 F600\nG40 X20", mill)
    h = 1 / math.sqrt(2)
    assert segs[0].start == pytest.approx([0, 0]) and segs[0].end == pytest.approx([10 + h, 10 - h])
    assert segs[1].start == pytest.approx(segs[0].end) and segs[1].end == pytest.approx([20, 10])


def test_arc_entry_ends_on_the_offset_radius(mill):
    # From (10, 0) a CCW quarter round (0, 0), tool inside (G41): the end (0, 10) moves to
    # (0, 9); the entry arc runs from (10, 0) to (0, 9) round (0, 9 - 181/18), equidistant.
    segs = moves("G0 X10\nG41 D1\nG3 X0 Y10 I-10 J0 F600\nG1 X-10\nG40 X-20", mill)
    entry = segs[1]
    assert isinstance(entry, Arc) and entry.end == pytest.approx([0, 9])
    assert entry.center == pytest.approx([0, 9 - 181 / 18])
    assert entry.radius == pytest.approx(181 / 18) and entry.sweep > 0
    assert path(segs[2:3]) == [("Line", (0, 9), (-10, 9), None)]   # tangent: no corner


def test_g40_cancels_and_later_moves_are_programmed(mill):
    segs = moves(SQUARE + "G1 X3 Y4\nX6\n", mill)
    assert segs[-2].start == pytest.approx([-5, -5]) and segs[-2].end == pytest.approx([3, 4])
    assert segs[-1].end == pytest.approx([6, 4])


def test_dwell_waits_behind_the_held_move(mill):
    items = segments("G41 D1\nG1 X0 Y5 F600\nG4 P1\nX5\nG40 X10", mill)
    kinds = [type(i).__name__ for i in items]
    assert kinds == ["Line", "Stop", "Arc", "Line", "Line", "Stop"]
    assert items[1].hold == 1.0 and items[0].end == pytest.approx([-1, 5])


def test_stage_holds_one_move_back():
    comp = CutterComp()
    comp.start(1, "left", 1.0, (0, 1))
    a = Line([0, -5], [0, 0], 10.0, 2)
    b = Line([0, 0], [0, 10], 10.0, 3)
    c = Line([0, 10], [10, 10], 10.0, 4)
    for seg in (a, b, c):
        seg.blend = None
    assert comp.process([a]) == []                        # the entry waits for its corner
    out_b = comp.process([b])
    assert len(out_b) == 1 and out_b[0].end == pytest.approx([-1, 0])
    out_c = comp.process([c])
    assert [type(s) for s in out_c] == [Line, Arc]        # the second side, then the corner
    out_end = comp.finish(5)
    assert len(out_end) == 1 and out_end[0].end == pytest.approx([10, 11])


def test_find_turn_full_circle_and_direction():
    c = np.zeros(2)
    assert sweep_of(np.array([1.0, 0]), c, 1, np.array([0, 1.0])) == pytest.approx(math.pi / 2)
    assert sweep_of(np.array([1.0, 0]), c, -1, np.array([0, 1.0])) == pytest.approx(
        -1.5 * math.pi)
    assert sweep_of(np.array([1.0, 0]), c, 1, np.array([1.0, 0])) == pytest.approx(2 * math.pi)


@pytest.mark.parametrize("text,needle,line", [
    ("G41 D1\nG1 X0 Y0.5 F600", "entry move is not greater than the tool radius", 2),
    ("G0 X-5\nG41 D1\nG1 X0 F600\nG3 X1 Y0 I0.5 J0", "Tool radius not less than arc radius", 4),
    ("G0 X-5\nG41 D1\nG1 X0 F600\nX10\nY0.5\nX8", "Straight feed in concave corner", 6),
    ("G41 D1\nG1 X5 F600\nG40\nG2 X10 I2.5", "must be straight, not an arc", 4),
    ("G41 D1\nG42 D1", "Cannot turn cutter radius comp on when on", 2),
    ("G41 D9", "tool 9 is not in the machine file's [tools] table", 1),
    ("G41.1\nG1 X1 F600", "G41.1 with no D word", 1),
    ("G41 D1.5", "D word to be a whole number", 1),
    ("G19 G41 D1", "XY (G17) and XZ (G18) planes", 1),
    ("G41 D1\nG18", "Cannot change planes", 2),
    ("G41 D1\nT2 M6", "Cannot change tools", 2),
    ("G41 D1\nG1 X5 F600\nG5 X9 Y0 I1 J1 P1 Q1", "spline", 3),
    ("G41 D1\nG3 X0.5 Y0.5 R0.5 F600", "entry arc is not greater than the tool radius", 2),
    ("G41 D1\nG81 X1 Y1 Z-1 R1 F60", "canned cycle G81", 2),
    ("G41 D1\nG28", "G28 or G30", 2),
])
def test_errors_with_their_line(mill, text, needle, line):
    if "Z" in text:
        mill = machine_from_dict({"servo_period": 1e-3, "tools": {"1": {"diameter": 2.0}},
                                  "axes": {a: {"vmax": 100.0, "amax": 1000.0} for a in "xyz"}})
    exc = error(text, mill)
    assert needle in exc.message and exc.line == line
