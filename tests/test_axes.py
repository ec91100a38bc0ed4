"""Rotary A B C (degrees) and linear U V W (mm) axes: the machine file's [axes.a] .. [axes.w],
their words, G20, offsets, LinuxCNC's feed rule, the CSV columns, the missing-axis and
refusals, and planned programs on 4-, 5- and 6-axis machines keeping every axis
within its limits at the servo rate."""

import io
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncinterp.machine.config import machine_from_dict, preset
from cncinterp.stream.segments import Segment
from cncinterp.program.interpreter import Interpreter
from cncinterp.output import position_decimals
from cncinterp.program.parameters import Parameters
from cncinterp.stream.errors import GCodeError

from .conftest import lines_of, refusal, run_plan, segments
from .guarantees import check_trajectory

LINEAR = {"vmax": 100.0, "amax": 1000.0}
ROTARY = {"vmax": 360.0, "amax": 3600.0}


def machine(letters="xyza", period=1e-3, name="mill4.toml", **extra):
    """A machine of the axes ``letters`` (x y z u v w: 100 mm/s, 1000 mm/s^2; a b c: 360
    deg/s, 3600 deg/s^2), known as ``name``."""
    axes = {a: dict(ROTARY if a in "abc" else LINEAR) for a in letters}
    return machine_from_dict({"servo_period": period, "axes": axes, **extra}, source=name)


def moves(text, m):
    return [s for s in segments(text, m) if isinstance(s, Segment)]


# -- machine file, words, units ---------------------------------------------------------
def test_axes_keep_linuxcncs_order_whatever_the_files_order():
    m = machine_from_dict({"servo_period": 1e-3, "axes": {
        "w": LINEAR, "a": ROTARY, "y": LINEAR, "x": LINEAR, "c": ROTARY}}, source="m.toml")
    assert m.axes == ("x", "y", "a", "c", "w")
    seg, = moves("G1 X1 Y2 A3 C4 W5 F600", m)
    assert seg.end.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_a_machine_without_z_takes_a_and_refuses_z():
    m = machine("xya")
    ends = [s.end.tolist() for s in moves("G1 X1 A5 F600\nG2 X3 Y0 I1 J0 A10\nG0 A0", m)]
    assert ends == [[1.0, 0.0, 5.0], [3.0, 0.0, 10.0], [3.0, 0.0, 0.0]]
    for text in ("G0 Z1", "G2 X3 Y0 I1 J0 Z1 F100", "G10 L2 P1 Z3"):
        assert refusal(text, m).message.startswith("axis Z is not on machine file mill4.toml")
    assert "needs an axis this machine lacks" in refusal("G18 G2 X1 Z1 I1 F60", m).message


def test_rotary_axis_takes_jmax_and_travel():
    m = machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": LINEAR, "y": LINEAR, "a": {**ROTARY, "jmax": 1e5, "min": -10, "max": 370}}})
    assert m.jmax[2] == 1e5 and m.travel_max[2] == 370
    err = refusal("G0 A400", m)
    assert "axis A would move to 400 deg, outside its travel [-10, 370] deg" in err.message


def test_missing_axis_names_the_machine_file_or_preset():
    err = refusal("G21\nG1 X1 B3 F100", machine("xyza", name="mill4.toml"))
    assert err.line == 2
    assert err.message == "axis B is not on machine file mill4.toml (add [axes.b] to it)"
    err = refusal("G0 A90", preset("table5.1-xyz"))
    assert err.message == ("axis A is not on this machine (preset table5.1-xyz): give a "
                           "machine file with [axes.a]")
    err = refusal("G0 Z1", preset("table5.1"))
    assert err.message.startswith("axis Z is not on this machine (preset table5.1)")
    err = refusal("G0 U1", machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": LINEAR, "y": LINEAR}}))
    assert err.message == "axis U is not on this machine (add [axes.u] to it)"


def test_g20_scales_x_y_z_u_v_w_never_a_b_c():
    m = machine("xyzabcuvw")
    seg, = moves("G20 G1 X1 Y1 Z1 A1 B2 C3 U1 V1 W1 F10", m)
    assert seg.end.tolist() == [25.4, 25.4, 25.4, 1.0, 2.0, 3.0, 25.4, 25.4, 25.4]


def test_offsets_g92_g10_g28_g53_cover_the_new_axes():
    m = machine("xyza", home=[0.0, 0.0, 0.0, 45.0])
    text = """G10 L2 P1 A10
G54 G0 X1 A5
G92 A0
G0 A20
G28
G53 G0 A7
G92.1
G10 L20 P1 A100
G0 A101"""
    ends = [s.end.tolist() for s in moves(text, m)]
    assert ends == [[1.0, 0.0, 0.0, 15.0],     # A5 in G54 (A origin 10)
                    [1.0, 0.0, 0.0, 35.0],     # A20 after G92 A0 (A read 0 at 15)
                    [0.0, 0.0, 0.0, 45.0],     # G28: the machine file's home
                    [0.0, 0.0, 0.0, 7.0],      # G53: machine coordinates
                    [0.0, 0.0, 0.0, 8.0]]      # L20: A7 reads 100 -> A101 at 8


def test_parameters_hold_every_axis_in_program_units():
    m = machine("xyzabcuvw")
    params = Parameters()
    text = "G20 G10 L2 P1 A4 W1\nG0 X1 A2 W3\nG92 B5"
    list(Interpreter(m, params).run(lines_of(text)))
    assert [params[5420 + i] for i in range(9)] == pytest.approx([1, 0, 0, 2, 5, 0, 0, 0, 3])
    assert params[5224] == pytest.approx(4.0) and params[5229] == pytest.approx(1.0)
    assert params[5024] == pytest.approx(6.0) and params[5029] == pytest.approx(4.0)
    assert params[5215] == pytest.approx(-5.0)       # G92 B5 at B0: offset -5 deg


def test_g43_applies_a_tool_tables_offsets_on_the_machines_axes():
    m = machine_from_dict({"servo_period": 1e-3, "axes": {"x": LINEAR, "y": LINEAR,
                                                          "z": LINEAR, "a": ROTARY},
                           "tools": {"1": {"length": 5.0}}})
    seg, = moves("G43 H1 G0 Z1 A2", m)
    assert seg.end.tolist() == [0.0, 0.0, 6.0, 2.0]
    seg, = moves("G43.1 A3\nG0 A2", m)
    assert seg.end.tolist() == [0.0, 0.0, 0.0, 5.0]


def test_g43_applies_a_tool_table_files_offsets_on_the_other_axes(tmp_path):
    from cncinterp.program.tooltable import with_tool_table

    table = tmp_path / "mill.tbl"
    table.write_text("T1 P1 Z10 A2 W3 ;\nT2 P2 Z1 B4\n")
    m = with_tool_table(machine("xyzaw"), table)
    seg, = moves("G43 H1 G0 X1 Z0 A0 W0", m)
    assert seg.end.tolist() == [1.0, 0.0, 10.0, 2.0, 3.0]
    err = refusal("G43 H2", m)
    assert "tool 2's B offset (4) is on an axis this machine lacks" in err.message


def test_arc_keeps_its_plane_and_moves_the_other_axes_along():
    seg, = moves("G17 G2 X10 Y0 I5 J0 A90 Z-1 F600", machine("xyza"))
    mid = seg.points(np.array([0.5 * seg.length]))[0]
    assert mid[:2] == pytest.approx([5.0, 5.0]) and mid[2:] == pytest.approx([-0.5, 45.0])


XYZ_CODES = ["G0", "G1 F300", "G2 F300", "G3 F300", "G92", "G92.1", "G92.2", "G92.3", "G52",
             "G10 L2 P1", "G10 L20 P2", "G10 L1 P1", "G10 L10 P1", "G10 L11 P1", "G28", "G30",
             "G28.1", "G30.1", "G53 G0", "G43.1", "G49", "G20", "G21", "G90", "G91", "G55",
             "G54", "G17", "G18", "G19", "G93 G1 F2", "G94", "G95 S100 G1 F1",
             "G81 R1 Z-1 F100", "G41.1 D1", "G40", "G10 L2 P1 R30", "G10 L2 P2 R45",
             "G5 I1 J1 P1 Q1 F100", "G5.1 I1 J0 F100"]


def test_a_nine_axis_machine_reads_an_xyz_program_as_an_xyz_machine():
    """The interpreter's 9-long vectors (offsets, rotation, G10 L10/L20, cycles, homes)
    give an XYZ program the X Y Z ends, feeds and refusals of its 3-long ones."""
    import random

    rng = random.Random(2)
    m3, m9 = machine("xyz"), machine("xyzabcuvw")

    def run(text, m):
        try:
            return [(s.end[:3].round(9).tolist(), round(s.feed, 9), s.rapid)
                    for s in moves(text, m)]
        except GCodeError as exc:
            return exc.line, exc.message
    for _ in range(300):
        text = "\n".join(f"{rng.choice(XYZ_CODES)} " + " ".join(
            f"{k}{rng.choice([-3, -1, 0, 0.5, 1, 2, 5])}" for k in
            rng.sample("XYZIJKR", rng.randint(0, 4))) for _ in range(rng.randint(1, 7)))
        assert run(text, m3) == run(text, m9), text


# -- the feed rule ----------------------------------------------------------------------
def test_feed_applies_to_the_xyz_length_of_a_mixed_move():
    seg, = moves("G1 X3 Y4 A90 F600", machine("xyza"))
    assert seg.length == pytest.approx(math.hypot(5.0, 90.0))
    assert seg.feed * 5.0 / seg.length == pytest.approx(10.0)     # XYZ at 10 mm/s


def test_feed_applies_to_the_uvw_length_without_xyz_then_to_the_angle():
    m = machine("xyzaw")
    w_move, a_move = moves("G1 W6 A8 F600\nG20 G1 A20 F600", m)
    assert w_move.feed * 6.0 / w_move.length == pytest.approx(10.0)   # W at 10 mm/s
    assert a_move.feed == pytest.approx(10.0)      # 600 deg/min, G20 does not scale it


def test_helical_arc_feed_is_on_its_xyz_length():
    seg, = moves("G3 X0 Y0 I5 J0 Z2 A180 F600", machine("xyza"))
    xyz = math.hypot(2 * math.pi * 5.0, 2.0)
    assert seg.feed * xyz / seg.length == pytest.approx(10.0)


def test_inverse_time_covers_all_axes():
    seg, = moves("G93 G1 X3 A90 F2", machine("xyza"))
    assert seg.feed == pytest.approx(seg.length * 2 / 60.0)     # the move takes 30 s


def test_xyz_machine_keeps_its_feed():
    seg, = moves("G1 X3 Y4 F600", preset("table5.1-xyz"))
    assert seg.feed == 10.0


# -- refusals ---------------------------------------------------------------------------
def test_a_tolerance_with_an_other_axis_move_is_planned():
    """--tolerance and G64 P round corners where A or W moves (tests/test_axes_tolerance.py
    checks them): what was refused until issue 23 plans."""
    summary, _ = run_plan("G1 X1 F600\nG1 X2 Y1 A30\nM2", machine("xyza"), tolerance=0.01)
    assert summary["corners_rounded"] == 1
    summary, _ = run_plan("G64 P0.01\nG1 X1 F600\nG1 X2 Y1 W3\nM2", machine("xyzw"))
    assert summary["corners_rounded"] == 1


def test_a_tolerance_applies_to_moves_that_leave_the_other_axes_alone():
    m = machine("xyza")
    text = "G61 G1 A30 F600\nG64 P0.01\nG1 X5 F3000\nG1 Y5\nG1 X0\nM2"
    summary, cols = run_plan(text, m)
    assert summary["corners_rounded"] == 2
    assert np.all(cols["a"][cols["line"] >= 4] == 30.0)    # line 3 begins on A's corner


def test_cutter_compensation_with_an_other_axis_move_is_refused():
    m = machine_from_dict({"servo_period": 1e-3, "axes": {"x": LINEAR, "y": LINEAR,
                                                          "a": ROTARY},
                           "tools": {"1": {"diameter": 2.0}}})
    err = refusal("G41 D1 G1 X5 F600\nG1 X10 A20", m)
    assert err.line == 2 and "axis A" in err.message


@pytest.mark.parametrize("like, name", [("grbl", "grbl 1.1"), ("linuxcnc", "LinuxCNC"),
                                        ("klipper", "Klipper")])
def test_estimate_refuses_a_machine_with_other_axes_at_the_first_move(like, name):
    from cncinterp.analysis.peers.blocks import Unsupported
    from cncinterp.analysis.peers.estimate import controller_plan

    with pytest.raises(Unsupported) as info:
        controller_plan(like, lines_of("G21\nG1 X1 F600\nG1 X2 A5\nM2"), machine("xyza"), 0.0)
    assert info.value.line == 2
    assert info.value.message == (f"the {name} model plans X Y Z machines only (this one "
                                  f"has axis A)")
    split, _ = controller_plan(like, lines_of("G1 X1 Y2 F600\nM2"), machine("xyz"), 0.0)
    assert split.cycle_time > 0


# -- planned trajectories ---------------------------------------------------------------
def chosen_speeds(cols, m, segs):
    """Per servo step: the speed (mm/s or deg/s) of the axes whose length the feed of its
    row's line is on (X Y Z, else U V W, else A B C), and that line's programmed feed."""
    T = m.servo_period
    step = np.diff(np.stack([cols[a] for a in m.axes], axis=1), axis=0)
    groups = [[k for k, a in enumerate(m.axes) if a in g] for g in ("xyz", "uvw", "abc")]
    rule = {}
    for s in segs:
        if s.rapid:
            continue
        delta = np.abs(s.end - s.start)
        k = next(i for i, g in enumerate(groups) if g and delta[g].max() > 1e-7)
        if not hasattr(s, "sweep"):
            rule[s.line] = (groups[k], s.feed * np.linalg.norm(delta[groups[k]]) / s.length)
        else:
            planar = abs(s.sweep) * s.radius
            xyz = math.hypot(planar, np.linalg.norm(s.linear[groups[0]]))
            rule[s.line] = (groups[0], s.feed * xyz / s.length)
    lines = cols["line"][1:].astype(int)
    speed = np.zeros(len(lines))
    feed = np.full(len(lines), np.inf)
    for n, (g, f) in rule.items():
        on = lines == n
        speed[on] = np.linalg.norm(step[on][:, g], axis=1) / T
        feed[on] = f
    return speed, feed


def check_feed_rule(cols, m, segs):
    """Every step moves the axes its line's feed is on at most at that feed, to the rounding
    of the written positions (2 q / T)."""
    speed, feed = chosen_speeds(cols, m, segs)
    slack = 2.0 * 10.0 ** -position_decimals(m) / m.servo_period
    worst = np.max(speed / (feed + slack)) if len(speed) else 0.0
    assert worst <= 1.0, worst


FOUR_AXIS = """G21 G90 G17
G0 X0 Y0 Z0 A0
G1 X10 Y5 A90 F900
G1 A180 F3600
G2 X20 Y5 I5 J0 A120 F1200
G1 Z-2 A0 F600
G0 X0 Y0 Z0
M2"""


def test_four_axis_program_keeps_every_axis_and_the_feed():
    m = machine("xyza")
    segs = moves(FOUR_AXIS, m)
    summary, cols = run_plan(FOUR_AXIS, m)
    check_trajectory(cols, m, segs, {s.line: s.feed for s in segs})
    check_feed_rule(cols, m, segs)
    speed, feed = chosen_speeds(cols, m, segs)
    on4 = cols["line"][1:] == 4              # the rotary-only move reaches its 60 deg/s
    assert feed[on4][0] == pytest.approx(60.0) and speed[on4].max() > 0.999 * 60.0
    on3 = cols["line"][1:] == 3              # the mixed move: XYZ at 15 mm/s
    assert speed[on3].max() == pytest.approx(15.0, rel=1e-4)
    assert np.abs(np.diff(cols["a"])).max() / m.servo_period <= 360.0 * (1 + 1e-6)


@pytest.mark.parametrize("text", [
    "G61\nG1 X0.125 F120\nG1 X0 F900\nG1 X-0.375 A0.25 F120\nM2",   # hypothesis found it
    "G61\nG1 X1 F150\nG1 X3 A0.5 F120\nM2",    # the path feed drops less than the XYZ one
    "G61\nG1 X1 F126\nG1 X3 A0.3 F120\nM2"])   # (each 1.005-1.02 times F without the cap)
def test_the_step_into_a_move_with_an_other_axis_keeps_its_xyz_feed(text):
    """Before a move whose XYZ share is smaller, the run-in keeps the XYZ speed at that
    move's F (axes.AxisLayout.run_in_feed): the servo step across the join is within it."""
    m = machine("xyza")
    segs = moves(text, m)
    summary, cols = run_plan(text, m)
    check_trajectory(cols, m, segs, {s.line: s.feed for s in segs})
    check_feed_rule(cols, m, segs)


def test_csv_names_every_declared_axis_in_order():
    m = machine("xyzacw")
    summary, cols = run_plan("G1 X1 A2 C3 W4 F600\nM2", m)
    names = list(cols)
    assert names[:7] == ["t", "x", "y", "z", "a", "c", "w"]
    assert names[7:13] == ["dx", "dy", "dz", "da", "dc", "dw"]
    assert [n for n in names if len(n) == 2 and n[0] in "va"] == [
        "vx", "vy", "vz", "va", "vc", "vw", "ax", "ay", "az", "aa", "ac", "aw"]
    assert cols["c"][-1] == 3.0 and cols["w"][-1] == 4.0
    assert list(summary["max_velocity_mm_s"]) == ["x", "y", "z", "a", "c", "w"]
    assert summary["path_length_mm"] == pytest.approx(math.hypot(1.0, 4.0))   # no degrees


def test_the_hash_line_names_the_units_with_a_rotary_axis_only():
    import io

    from cncinterp.output.reader import parse_metadata
    from cncinterp.pipeline.planner import plan_program

    for m, units in ((machine("xyza"), " units=mm,mm,mm,deg"), (machine("xyzw"), "")):
        buf = io.BytesIO()
        plan_program(lines_of("G1 X1 F600"), m, buf)
        second = buf.getvalue().splitlines()[1]
        assert second.decode().endswith(f"resolution=1e-08{units}")
        assert parse_metadata(second).axes == m.axes


coord = st.integers(-40, 40).map(lambda v: v / 8)
angle = st.integers(-720, 720).map(lambda v: v / 4)


@st.composite
def axes_program(draw, letters):
    """A random program of lines, arcs and rapids, some moving the machine's axes beyond
    X Y Z (``letters``), some those alone."""
    others = [a.upper() for a in letters if a in "abcuvw"]
    lines = ["G21 G90 G17 G61"]
    x = y = 0.0
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["G1", "G1", "G0", "G2", "other"]))
        words = {a: draw(angle if a in "ABC" else coord)
                 for a in others if draw(st.booleans())}
        f = draw(st.sampled_from([120, 900, 6000]))
        if kind == "other":
            words = words or {others[0]: draw(angle)}
            lines.append("G1 " + " ".join(f"{a}{v:g}" for a, v in words.items()) + f" F{f}")
            continue
        text = " ".join(f"{a}{v:g}" for a, v in words.items())
        if kind == "G2":
            r = draw(st.sampled_from([0.5, 2.0]))
            lines.append(f"G2 X{x + 2 * r:g} Y{y:g} I{r:g} J0 {text} F{f}")
            x += 2 * r
            continue
        x, y = draw(coord), draw(coord)
        lines.append(f"{kind} X{x:g} Y{y:g} {text}" + (f" F{f}" if kind == "G1" else ""))
    lines.append("M2")
    return "\n".join(lines)


@settings(max_examples=int(os.environ.get("CNCINTERP_EXAMPLES", "60")) // 4, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["xyza", "xyzaw", "xyzabw", "xyzabcuvw"]).flatmap(
    lambda letters: st.tuples(st.just(letters), axes_program(letters))))
def test_random_programs_with_other_axes_keep_every_guarantee(case):
    letters, text = case
    m = machine(letters, period=1e-3)
    segs = moves(text, m)
    summary, cols = run_plan(text, m)
    check_trajectory(cols, m, segs, {s.line: s.feed for s in segs})
    check_feed_rule(cols, m, segs)
    assert summary["window_overflows"] == 0


def test_a_time_only_path_length_counts_the_linear_axes_alone():
    """With a rotary axis, --time-only's path length and speed are the linear axes' (mm), as
    the full plan's: no degrees added to millimetres."""
    from cncinterp.machine.config import machine_from_dict
    from cncinterp.pipeline.planner import plan_program

    from .conftest import lines_of

    axes = {a: {"vmax": 100.0, "amax": 1000.0} for a in "xyz"} | {
        "a": {"vmax": 360.0, "amax": 3600.0}}
    m = machine_from_dict({"servo_period": 0.001, "axes": axes})
    text = "G1 X3 Y4 A90 F600\nM2\n"
    quick = plan_program(lines_of(text), m, None, time_only=True)
    full = plan_program(lines_of(text), m, io.BytesIO())
    assert quick["path_length_mm"] == pytest.approx(5.0, abs=1e-6)
    assert quick["path_length_mm"] == pytest.approx(full["path_length_mm"], abs=1e-6)
    assert quick["max_path_speed_mm_s"] <= 10.0 * (1 + 1e-6)
