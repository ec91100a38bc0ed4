"""The interpreter (interpreter.py, codes.py): modal state, the order of a block's codes,
events, offsets and tools, feed modes, canned cycles, and every refusal with its line."""

import math

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.stream.segments import Line
from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter, read_lines
from cncinterp.stream.errors import GCodeError

from .conftest import SHARED, lines_of, segments
from .conftest import refusal as error
from .interpreting import ends, moves, refusal_table


def test_absolute_incremental_and_modal_motion(xy):
    segs = moves("G90 G1 X1 Y1 F600\nX2\nG91 X1 Y-1\nY1", xy)
    assert [type(s) for s in segs] == [Line] * 4
    assert [s.end.tolist() for s in segs] == [[1, 1], [2, 1], [3, 0], [3, 1]]
    assert segs[0].feed == pytest.approx(10.0)           # 600 mm/min = 10 mm/s


def test_inch_converted_at_the_parser(xy):
    segs = moves("G20 G1 X1 Y0.5 F60", xy)
    assert segs[0].end == pytest.approx([25.4, 12.7])
    assert segs[0].feed == pytest.approx(25.4)           # 60 in/min


def test_no_units_word_means_mm_and_start_in_g0(xy):
    segs = moves("X1 Y2", xy)
    assert segs[0].rapid and segs[0].end.tolist() == [1, 2]


def test_words_without_spaces_lower_case_plus_sign_crlf_percent(xy):
    text = "%\r\nN10 g0x1.5Y+2.0 (move)\r\nG1X+0.5 F120 ; comment\r\n%\r\n"
    segs = moves(text, xy)
    assert segs[0].end.tolist() == [1.5, 2.0] and segs[0].rapid
    assert segs[1].end.tolist() == [0.5, 2.0] and not segs[1].rapid


def test_work_offsets_g92_and_g53():
    m = machine_from_dict({"servo_period": 1e-3, "work_offsets": {"G55": [100.0, 0.0]},
                           "axes": {"x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}}})
    segs = moves("G55 G0 X1 Y1\nG92 X0 Y0\nG0 X2\nG92.1\nG0 X4\nG53 G0 X0 Y0", m)
    # G55 offset; G92 makes the current point read X0 Y0, so X2 is 2 further; G92.1
    # clears it, X4 is again relative to G55; G53 moves in machine coordinates.
    assert [s.end.tolist() for s in segs] == [[101, 1], [103, 1], [104, 1], [0, 0]]


def test_g43_tool_length():
    m = machine_from_dict({"servo_period": 1e-3, "tool_lengths": {"2": 5.0}, "axes": {
        "x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}, "z": {"vmax": 1, "amax": 1}}})
    segs = moves("G43 H2 G0 Z1\nG49 G0 Z1", m)
    assert segs[0].end[2] == 6.0 and segs[1].end[2] == 1.0


def test_stops_dwell_and_end(xy):
    items = segments("G1 X1 F60\nG4 P0.5\nM0\nG1 X2\nM2\nG1 X9", xy)
    stops = [i for i in items if isinstance(i, Stop)]
    assert stops[0].hold == 0.5 and stops[0].reason == "dwell"
    assert stops[1].reason == "M0"
    assert stops[2].reason == "M2"
    assert max(s.end[0] for s in items if not isinstance(s, Stop)) == 2   # ends at M2


def test_exact_stop_mode_stops_after_every_move(xy):
    items = segments("G61.1 G1 X1 F60\nX2\nG64 P0.02\nX3", xy)
    kinds = [type(i).__name__ for i in items]
    assert kinds[:4] == ["Line", "Stop", "Line", "Stop"]
    assert kinds[4] == "Line"


def test_g64_p_kept_in_mm():
    it = Interpreter(machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}}}))
    list(it.run(lines_of("G20 G64 P0.001")))
    assert it.path_tolerance == pytest.approx(0.0254)


@pytest.mark.parametrize("r, jerk, scale", [("0.5", True, 0.5), ("1", True, 1.0),
                                            ("2.5", True, 1.0), ("0.05", True, 0.1),
                                            ("0", False, None), ("-3", False, None),
                                            ("5000000", True, 1.0)])
def test_g64_r_sets_the_planner_mode_until_the_next_r(xy, r, jerk, scale):
    """LinuxCNC 2.10: R > 1 counts as 1, 0 < R < 0.1 as 0.1, R <= 0 plans without the jerk
    limits; G64 without R, G61 and inch units (R is no length) keep the mode in force."""
    it = Interpreter(xy)
    assert it.jerk and it.peak_scale is None
    text = f"G1 X1 F600\nG20 G64 P0.01 R{r}\nX2\nG64 P0.02\nX3\nG64\nX4\nG61\nX5\nG21"
    segs = [i for i in it.run(lines_of(text)) if isinstance(i, Line)]
    assert [s.jerk for s in segs] == [True] + [jerk] * 4
    assert it.jerk is jerk and it.peak_scale == scale
    list(it.run(lines_of("G64 R0.3\nG1 X0")))
    assert it.jerk and it.peak_scale == 0.3


test_r_without_g64_or_claimed_twice_is_refused = refusal_table("xyz", [
    ("G61 R0.5", "word R has no meaning"),
    ("G1 X1 F60 R0", "word R has no meaning"),
    ("G2 X1 Y1 R1 F60\nG64 R0.5 X2 Y0", "ambiguous on a line with both G64 and G2"),
    ("G81 X1 Y1 Z-1 R1 F60\nG64 R0 X2", "ambiguous on a line with both G64 and G81"),
    ("G10 L2 P1 R30 G64", "ambiguous on a line with both G64 and G10"),
])


def test_events_are_carried_and_do_not_stop(xy):
    it = Interpreter(xy)
    items = list(it.run(lines_of("T1 M6\nS8000 M3\nG1 X1 F60\nM8\nG1 X2\nM9 M5")))
    assert [e.word for e in it.events] == ["T1", "M6", "S8000", "M3", "M8", "M9", "M5"]
    assert [type(i).__name__ for i in items] == ["Line", "Line", "Stop"]


def test_no_op_codes(xy):
    segs = moves("G17 G21 G90 G94 G40 G49 G80 G54 G98\nG1 X1 F60", xy)
    assert len(segs) == 1


test_errors = refusal_table("xy", [
    ("G1 G2 X1 F60", "two motion codes on one line (G1 and G2)"),
    ("G1 X1 Y0 F60\nG2 X0 Y-1.2 I-1 J0", "radius to end of arc"),
    ("G1 X3 F60\nG2 X0 Y0 R1", "too small for a chord"),
    ("G1 X1", "no feed rate"),
    ("G1 X1 F-5", "negative feed"),
    ("G1 X F60", "word X has no number"),
    ("G1 X1e999 F60", "word E is not supported"),
    ("G1 X" + "9" * 400 + " F60", "non-finite"),
    ("G1 X#1 F60\nG1 X#<_nope> F60", "#<_nope> not defined"),
    ("G1 X[1/0] F60", "divide by zero"),
    ("O100 call", "O100"),
    ("G93 G1 X1 F1\nG1 X2", "inverse time feed (G93) needs F on every feed move"),
    ("G87 X1 Y1 Z-1 R1 F60", "canned cycle G87"),
    ("G38.2 Z-1 F60", "probing"),
    ("G84 X1 Z-1 R1 F60", "spindle-synchronised"),
    ("G41 G1 X1 F60", "cutter radius compensation"),
    ("G2.2 X1", "G2.2 is not supported"),
    ("M200", "M200 is not supported"),
    ("G1 X1 A5 F60", "axis A"),
    ("G1 Z1 F60", "axis Z is not on this machine"),
    ("G1 X1 F60 (open comment", "Unclosed comment"),
    ("$H", "grbl '$'"),
    ("G1 X1 @ F60", "word @ has no number"),
    ("G4", "G4 dwell needs P"),
    ("G1 X1 Y0 F60\nG3 X1 Y0 R1", "R-format arc with start equal to end"),
    ("G1 X1 X2 F60", "word X appears twice"),
    ("G5.2 X1 Y1 F60\nX2 Y2\nG2 X3 Y0 R2", "inside a NURBS block"),
    ("G5 X1 Y1 P0 Q1 F60", "G5 needs I and J"),
    ("G18 G5 X1 Y1 I0 J1 P0 Q1 F60", "XY plane"),
])


def test_bytes_that_are_not_gcode(xy):
    with pytest.raises(GCodeError) as info:
        list(Interpreter(xy).run(read_lines([b"G1 X1 F60\n", b"G1 \xff X2\n"], "f")))
    assert info.value.line == 2 and "0xff" in info.value.message


@pytest.mark.parametrize("name,ok", [
    ("LinuxCNC_arcspiral.ngc", True), ("LinuxCNC_tort.ngc", True),
    ("grbl_HSM_test.nc", True), ("grbl_8x_gear_test.nc", True),
    ("winder_arc_rword_test.gcode", True), ("winder_circle_test.nc", True),
    ("cncjs_tball-pocket.gcode", True),
    ("cncjs_helical-thread-milling.gcode", "cutter radius compensation"),
    ("marcio-pessoa_Escriba_calibration.gcode", "grbl '$'"),
    ("pete-restall_Enclosure.nc", True),
    ("cncjs_Circle_Diamond_Square_Calibration.gcode", "radius to end of arc"),
    ("grbl_braid_cut2d.nc", "no feed rate"),
])
def test_real_programs(xyz, name, ok):
    path = SHARED / "gcode" / name
    if not path.exists():
        pytest.skip("../shared/gcode is not here")
    it = Interpreter(xyz)
    with path.open("rb") as f:
        if ok is True:
            items = list(it.run(read_lines(f, name)))
            assert sum(not isinstance(i, Stop) for i in items) > 10
        else:
            with pytest.raises(GCodeError) as info:
                list(it.run(read_lines(f, name)))
            assert ok in info.value.message


@pytest.mark.parametrize("code,ends", [("M1", False), ("M30", True), ("M2", True)])
def test_program_stops(xy, code, ends):
    items = segments(f"G1 X1 F60\n{code}\nG1 X2", xy)
    assert any(isinstance(i, Stop) and i.reason == code for i in items)
    assert (max(s.end[0] for s in items if not isinstance(s, Stop)) == 1) == ends


# -- issue 8: tracebacks, malformed input, valid input refused -----------------------------

@pytest.mark.parametrize("text", ["M6 T1", "M06 T15", "M6T1", "G0 Z5 M6 T1"])
def test_m6_before_t_selects_the_tool(xyz, text):
    it = Interpreter(xyz)
    list(it.run(lines_of(text)))
    assert it.tool == int(text.split("T")[-1])
    assert {e.word for e in it.events} >= {"M6", f"T{it.tool}"}


test_huge_coordinates_refused = refusal_table("xy", [
    ("G1 X1000000000 F100", "sanity bound"),
    ("G1 X1e12 F100", "word E"),
    ("G1 X" + "9" * 300 + " F100", "sanity bound"),
    ("G20 G1 X50000 F60", "sanity bound"),
    ("G92 X-999999\nG1 X999999 F100", "axis X would move to 1999998 mm"),
])


def limited():
    return machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": {"vmax": 1, "amax": 1, "min": -10.0, "max": 100.0},
        "y": {"vmax": 1, "amax": 1, "max": 50.0}}})


test_travel_limits = refusal_table(limited(), [
    ("G1 X100.5 F60", "axis X would move to 100.5 mm, outside its travel [-10, 100] mm"),
    ("G0 Y51", "axis Y would move to 51 mm, outside its travel [-inf, 50] mm"),
    ("G0 X-11", "axis X would move to -11 mm"),
    ("G0 X95\nG2 X95 Y0 I3 J0 F60", "axis X would move to 101 mm"),     # the arc's bulge
])


def test_inside_the_travel_limits_runs():
    segs = moves("G0 X100 Y50\nG1 X-10 F60", limited())
    assert segs[-1].end.tolist() == [-10, 50]


def test_a_six_megabyte_line_is_refused_at_once(xy):
    """Refused before it is tokenised (its time: benchmarks/parse_speed.py --pathological)."""
    text = "G1" + " X1" * 2_000_000
    exc = error(text, xy)
    assert "line too long" in exc.message and exc.line == 1


def test_repeated_words_refused_in_linear_time(xy):
    exc = error("G1" + "X1" * 1000 + " F60", xy)
    assert exc.message == "word X appears twice"


test_malformed_words_refused = refusal_table("xy", [
    ("G1 X1..2 F60", "malformed number 'X1..2'"),
    ("G1 X1.2.3 F60", "malformed number 'X1.2.3'"),
    ("G1 X+-1 F60", "malformed number 'X+-1'"),
    ("G64 P-1", "must not be negative"),
    ("G1 X1 F60 M3 M8 M48 M0 M6", "more than four M codes"),
    ("G1 X1 F60 (a (nested) comment)", "Nested comment"),
])


@pytest.mark.parametrize("comment", ["( Piece #1, position [0;0] )",
                                     "(tool 1: 3 mm flat; carbide)"])
def test_semicolon_inside_a_parenthesised_comment(xy, comment):
    segs = moves(f"{comment}\nG1 X1 F60 {comment} Y2", xy)
    assert segs[0].end.tolist() == [1, 2]


def test_bom_and_non_ascii_comments(xy):
    raw = "\ufeffG21 (Ø 3 mm fräser)\nG1 X1 F60 ; Öl\n".encode()
    it = Interpreter(xy)
    items = list(it.run(read_lines(raw.splitlines(keepends=True), "f")))
    assert items[0].end.tolist() == [1, 0]
    latin1 = [b"(\xd8 3 mm)\n", b"G1 X1 F60\n"]
    assert len(list(Interpreter(xy).run(read_lines(latin1, "f")))) == 2


@pytest.mark.parametrize("raw,needle", [
    ("G1 X1 F60 Ø".encode(), "character 'Ø' (U+00D8) is not valid G-code outside a comment"),
    (b"G1 X1 \xd8 F60", "byte 0xd8 is not valid G-code"),
    ("\ufeff\ufeffG1 X1".encode(), "U+FEFF"),
])
def test_non_gcode_bytes_outside_comments_stay_errors(xy, raw, needle):
    with pytest.raises(GCodeError) as info:
        list(Interpreter(xy).run(read_lines([raw], "f")))
    assert needle in info.value.message and info.value.line == 1


# -- issue 11: events, block delete, offsets and tools, feed modes, canned cycles ---------

def test_non_motion_words_are_events(xyz):
    _, it = ends("M62 P1\nM66 P0 L3 Q5\nM68 E0 Q2.5\nM100 P1 Q2\nM52 P1\nG96 S200 D3000\n"
                 "G97 S1000\nM7\nM50 P0\nM61 Q4\nG1 X1 F60", xyz)
    assert [e.word for e in it.events] == [
        "M62 P1", "M66 L3 P0 Q5", "M68 E0 Q2.5", "M100 P1 Q2", "M52 P1", "S200",
        "G96 D3000 S200", "S1000", "G97", "M7", "M50 P0", "M61 Q4"]
    assert it.tool == 4


def test_block_delete_runs_unless_switched_on(xy):
    text = "G1 X1 F60\n/G1 X5\nG1 Y1"
    assert ends(text, xy)[0] == [[1, 0], [5, 0], [5, 1]]
    assert ends(text, xy, block_delete=True)[0] == [[1, 0], [1, 1]]


def test_system_parameters_follow_each_block(xyz):
    params = {}
    it = Interpreter(xyz, params=params)
    seen = []
    for item in it.run(lines_of("G20 G0 X1 Y2 Z3\nG10 L2 P2 X1\nT5 M6\nG92 X0\nG28.1")):
        seen.append(params[5420])
    assert params[5420] == pytest.approx(0.0) and params[5421] == pytest.approx(2.0)
    assert params[5241] == pytest.approx(1.0)         # G55 X, in inch
    assert params[5211] == pytest.approx(1.0) and params[5210] == 1.0
    assert params[5400] == 5.0
    assert params[5161] == pytest.approx(1.0) and params[5163] == pytest.approx(3.0)


def test_a_macro_program_equals_its_plain_program(xy):
    macro = "#1 = 2\nG1 X[#1 * 3] F60\no100 repeat [2]\nG91 G1 Y#1\no100 endrepeat\nG90"
    assert ends(macro, xy)[0] == ends("G1 X6 F60\nG91 G1 Y2\nY2\nG90", xy)[0]


def test_g10_l2_l20_work_offsets_and_g52(xyz):
    got, it = ends("G10 L2 P1 X10 Y5\nG0 X1 Y1\nG10 L20 P1 X0 Y0\nG0 X1\n"
                   "G52 X2\nG0 X0\nG52 X0\nG0 X0", xyz)
    # G10 L20 makes (11, 6) read (0, 0): X1 is then 12; G52 X2 shifts by 2 more
    assert got == [[11, 6, 0], [12, 6, 0], [13, 6, 0], [11, 6, 0]]


def test_g10_l1_l10_tool_table_and_g43_1(xyz):
    got, it = ends("G10 L1 P3 Z2.5\nT3 M6 G43\nG0 Z0\nG43.1 Z-1\nG0 Z0\nG49\nG0 Z0\n"
                   "G0 Z4\nG10 L10 P3 Z1\nG43 H3\nG0 Z1", xyz)
    # L10: Z4 (machine) must read Z1 with the tool: offset 3
    assert [p[2] for p in got] == [2.5, -1.0, 0.0, 4.0]
    assert it.tools[3].offset[2] == pytest.approx(3.0)


def test_tool_lengths_and_tools_table_in_the_machine_file():
    m = machine_from_dict({"servo_period": 1e-3, "tools": {"2": {"length": 5.0,
                                                                 "diameter": 6.0}},
                           "axes": {a: {"vmax": 1, "amax": 1} for a in "xyz"}})
    got, it = ends("G43 H2 G0 Z1", m)
    assert got == [[0, 0, 6]] and it.tools[2].diameter == 6.0


def test_inverse_time_and_feed_per_revolution(xy):
    segs = moves("G93 G1 X3 Y4 F2\nG1 X3 Y0 F6", xy)
    assert segs[0].feed == pytest.approx(5 * 2 / 60) and segs[1].feed == pytest.approx(4 * 6 / 60)
    segs = moves("G95 S600 G1 X1 F0.1", xy)
    assert segs[0].feed == pytest.approx(0.1 * 600 / 60)
    assert "needs a spindle speed S" in error("G95 G1 X1 F0.1", xy).message


def test_canned_cycles_by_hand(xyz):
    got, _ = ends("G0 X0 Y0 Z5\nG99 G83 X1 Y1 Z-2 R1 Q1.5 F60", xyz)
    # R plane 1, pecks to -0.5 and -2 with the rapid re-entry 0.254 mm above the last peck
    assert got == [[0, 0, 5], [1, 1, 5], [1, 1, 1], [1, 1, -0.5], [1, 1, 1],
                   [1, 1, -0.246], [1, 1, -2], [1, 1, 1]]
    items = segments("G0 Z5\nG82 X2 Z-1 R2 P0.5 F60\nX4\nG80", xyz)
    dwells = [i.hold for i in items if isinstance(i, Stop) and i.reason == "dwell"]
    assert dwells == [0.5, 0.5]
    got, _ = ends("G0 Z5\nG91 G98 G81 X2 Z-3 R-2 L3 F60", xyz)
    assert [p[0] for p in got if p[2] == 0] == [2, 4, 6]
    assert got[-1] == [6, 0, 5]


def test_g91_cycle_repeated_by_later_blocks_measures_r_from_the_initial_level(xyz):
    # initial level Z5: R plane 5 - 2 = 3, bottom 3 - 3 = 0, G99 back to 3. The next block
    # (and the next M98 call) measures R from Z5 again, not from the Z3 it starts at, and
    # goes to the next hole at the initial level, as LinuxCNC's CYCLE_MACRO (cycle_il).
    hole = [[10, 0, 5], [10, 0, 3], [10, 0, 0], [10, 0, 3]]
    got, _ = ends("G0 X0 Y0 Z5\nG91 G99 G81 X10 Z-3 R-2 F60\nX10\nG90 G0 Z5", xyz)
    assert got == [[0, 0, 5]] + hole + [[20, 0, 5], [20, 0, 3], [20, 0, 0], [20, 0, 3], [20, 0, 5]]
    sub = "G0 X0 Y0 Z5\nM98 P1 L2\nM30\nO1\nG91 G99 G81 X10 Z-3 R-2 F60\nM99"
    assert ends(sub, xyz)[0][:9] == got[:9]


def test_a_motion_that_is_not_a_cycle_ends_the_initial_level(xyz):
    # G98: back to the initial level Z5; after G0 Z8 a new series starts at Z8 (R 6, bottom 3)
    got, _ = ends("G0 X0 Y0 Z5\nG91 G98 G81 X10 Z-3 R-2 F60\nG90 G0 Z8\n"
                  "G91 G81 X10 Z-3 R-2", xyz)
    assert got == [[0, 0, 5], [10, 0, 5], [10, 0, 3], [10, 0, 0], [10, 0, 5], [10, 0, 8],
                   [20, 0, 8], [20, 0, 6], [20, 0, 3], [20, 0, 8]]
    # G80 ends it too: the G90 cycle after it retracts (G98) to Z2, where it starts
    got, _ = ends("G0 Z5\nG98 G81 X1 Z-1 R1 F60\nG80\nG0 Z2\nG81 X2 Z-1 R1", xyz)
    assert got[-1] == [2, 0, 2]


test_cycle_and_offset_errors = refusal_table("xyz", [
    ("G0 Z0\nG81 X1 Z1 R0.5 F60", "R value less than Z value"),
    ("G0 Z5\nG81 X1 Z-1 F60", "G81 needs R"),
    ("G0 Z5\nG83 X1 Z-1 R1 Q0 F60", "negative or zero Q"),
    ("G0 Z5\nG86 X1 Z-1 R1 P1 F60", "spindle not turning in G86"),
    ("G0 Z5\nG82 X1 Z-1 R1 F60", "G82 needs P"),
    ("G0 G92 X0", "G92 and G0 both use the axis words"),
    ("G10 L20 P1 X1 R30", "R not allowed in G10 L20"),
])


# -- no input gives anything but a GCodeError -----------------------------------------------

from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_WORDS = st.sampled_from(["G0", "G1", "G2", "G3", "G5", "G5.2", "G5.3", "G81", "G83", "G80",
                          "G91", "G90", "G20", "G21", "G10 L2 P1", "G10 L1 P2", "G43", "G52",
                          "G92", "G93", "G95", "M3", "M6", "T1", "S100", "M62 P1", "/", "(c;)",
                          "X", "Y", "Z", "R", "I", "J", "P", "Q", "L", "F", "H", "..", "+",
                          "-", "1", "0.5", "-2", "1e3", "#1=2", "[1/0]", "%", "Ø", ";"])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                        HealthCheck.function_scoped_fixture])
@given(st.lists(st.lists(_WORDS, max_size=8).map(" ".join), max_size=6))
def test_any_program_runs_or_is_refused_with_a_line(xyz, program):
    try:
        list(Interpreter(xyz).run(list(enumerate(program, start=1))))
    except GCodeError as exc:
        assert 1 <= exc.line <= len(program) and exc.message


def test_g92_2_and_g92_3_and_g10_l11(xyz):
    got, it = ends("G0 X5\nG92 X0\nG92.2\nG0 X1\nG92.3\nG0 X1\n"
                   "G10 L2 P9 Z10\nG0 Z4\nG10 L11 P1 Z1\nG43 H1\nG0 Z0", xyz)
    # G92.2 drops the G92 offset (X1 is 1), G92.3 restores it (X1 is 6)
    assert [p[0] for p in got[:3]] == [5, 1, 6]
    # L11: as if in G59.3 (Z offset 10) without G92: Z4 reads Z1 -> tool offset -7
    assert it.tools[1].offset[2] == pytest.approx(-7.0) and got[-1][2] == pytest.approx(-7.0)


def test_work_offsets_are_read_back_from_the_parameters(xyz):
    got, it = ends("#5241 = 3\nG55 G0 X1", xyz)
    assert got == [[4, 0, 0]] and it.params[5220] == 2.0


# -- issue 23's dialect: G80 beside G0, large feeds, NURBS in every plane ---------------------

def test_g80_beside_g0_cancels_nothing_more_and_g0_moves(xyz):
    """The CAM header line: G0 is the motion; a canned cycle before it ends (G0 is no
    cycle), as in LinuxCNC where the G80 is dropped."""
    segs = moves("G0 Z5\nG81 X1 Z-1 R1 F60\nG90 G17 G40 G80 G00 G21 X5\nY3", xyz)
    assert segs[-2].rapid and segs[-2].end.tolist() == [5, 0, 5]     # G98: back at Z5
    assert segs[-1].rapid and segs[-1].end.tolist() == [5, 3, 5]


@pytest.mark.parametrize("f", ["100000", "9990000", "1" + "0" * 300])
def test_a_large_feed_is_capped_by_the_axes_not_refused(f):
    """LinuxCNC's violation_checks feeds (F100000, F9.99e6) and beyond: the feed handed on
    is at most the interpreter's ceiling, and the plan keeps every axis limit."""
    from cncinterp.machine.config import preset

    from .conftest import run_plan
    from .guarantees import check_trajectory

    xyz = preset("router1k")

    text = f"G21 G64\nG1 X20 Y5 F{f}\nG2 X30 Y5 R5\nG1 X0 Y0 Z-2\nM2"
    segs = moves(text, xyz)
    ceiling = max(1e6 / 60, float(np.linalg.norm(xyz.vmax)))
    assert all(s.feed == min(float(f) / 60, ceiling) for s in segs)
    summary, cols = run_plan(text, xyz)
    check_trajectory(cols, xyz, segs, corner_tol=0.2)
    assert max(summary["velocity_fraction_of_limit"].values()) <= 1.0
    fastest = float(np.linalg.norm(xyz.vmax))
    assert all(w["feed_mm_s"] <= fastest for w in summary["time_lost"]["worst_lines"])


def test_an_inch_or_per_revolution_feed_past_the_float_range_is_capped(xyz):
    huge = "1" + "0" * 308
    for text in (f"G20 G1 X1 F{huge}", f"G95 S{huge} G1 X1 F{huge}",
                 f"G93 G1 X1 F{huge}"):
        assert moves(text, xyz)[-1].feed == pytest.approx(1e6 / 60)


def test_an_absurd_dwell_is_refused(xy):
    """A G4 P beyond DWELL_LIMIT (11.6 days) is one line, not a plan without its motion."""
    exc = error("G1 X1 F100\nG4 P" + "1" + "0" * 300 + "\nG1 X2", xy)
    assert exc.line == 2 and "sanity bound" in exc.message
    assert moves("G4 P1000000\nG1 X1 F100", xy)


def test_the_bounds_of_slow_feeds_turns_weights_and_cycles_are_inclusive(xyz, monkeypatch):
    """At each bound (bounds.FEED_MIN, TURNS_LIMIT, MOVE_TIME_LIMIT, NURBS_WEIGHT_RATIO,
    cycles.MAX_CYCLE_MOVES) the program runs; just past it, it is refused."""
    assert len(moves("G1 X0.001 F0.001", xyz)) == 1
    assert "least feed" in error("G1 X0.001 F0.00099", xyz).message
    arc = moves("G1 F6000\nG2 X1 Y0 I0.5 P1000000", xyz)[0]
    assert arc.length == pytest.approx(math.pi * 1e6)
    assert "turns" in error("G1 F6000\nG2 X1 Y0 I0.5 P1000001", xyz).message
    assert len(moves("G1 X16.6 F0.001", xyz)) == 1                  # 996 000 s
    assert "1e+06 s per move" in error("G1 X16.7 F0.001", xyz).message
    nurbs = "G0 X1 Y0\nG5.2 L3 X1 Y1 P{} F60\nX0 Y1 P0.5\nG5.3"
    assert moves(nurbs.format(50), xyz)[-1].weights.tolist() == [1, 50, 0.5]
    assert "factor of 100" in error(nurbs.format(51), xyz).message
    monkeypatch.setattr("cncinterp.program.cycles.MAX_CYCLE_MOVES", 400)    # 100 000: 3 s to build
    holes = moves("G91 G0 Z1\nG81 X1 Z-2 R-0.5 L100 F600", xyz)    # 4 moves a hole
    assert len(holes) == 1 + 4 * 100
    assert "404 moves (L101 holes), beyond the bound of 400" in error(
        "G91 G0 Z1\nG81 X1 Z-2 R-0.5 L101 F600", xyz).message
    assert "pecks of Q0.1" in error("G0 Z1\nG83 Z-13.3 R0 Q0.1 F600", xyz).message
    assert len(moves("G0 Z1\nG83 Z-13.1 R0 Q0.1 F600", xyz)) < 400
