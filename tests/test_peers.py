"""The controller models (cncinterp/peers): closed-form cases, and grbl-sim's and LinuxCNC's
measured times (tests/data/peers, a copy of ../shared/peers)."""

import json
import math

import pytest

from cncinterp.machine.config import machine_from_dict, preset
from cncinterp.stream.segments import Arc
from cncinterp.program.interpreter import Interpreter
from cncinterp.analysis.peers.grbl import arc_chords, grbl_cycle_time, grbl_estimate
from cncinterp.analysis.peers.klipper import KlipperSettings, klipper_estimate
from cncinterp.analysis.peers.linuxcnc import linuxcnc_cycle_time, merged_moves

from .conftest import DATA, SHARED, lines_of

PEERS = DATA / "peers"
V, A = 100.0, 1000.0            # the router preset's X and Y


def rest_to_rest(d, v, a):
    """Time (s) of d mm from rest to rest at speed v, acceleration a."""
    return d / v + v / a if d >= v * v / a else 2 * math.sqrt(d / a)


def program(text):
    return lines_of("G21 G90 G17\n" + text + "\nM2")


# 90-degree corner, 10 mm legs, d = 0.01: a_j = a sqrt(2) along (-1, 1)/sqrt(2).
_VJ2 = A * math.sqrt(2) * 0.01 * math.sqrt(0.5) / (1 - math.sqrt(0.5))
_LEG = V / A + (V - math.sqrt(_VJ2)) / A + (10 - V * V / (2 * A) - (V * V - _VJ2) / (2 * A)) / V


@pytest.mark.parametrize("text,d,want", [
    ("G1 X10 F6000", 0.0, rest_to_rest(10, V, A)),
    ("G1 X0.5 F6000", 0.0, rest_to_rest(0.5, V, A)),
    ("G1 X7.0710678 Y7.0710678 F9000", 0.0, rest_to_rest(10, V * math.sqrt(2), A * math.sqrt(2))),
    ("G1 Z-5 F6000", 0.0, rest_to_rest(5, 50, 500)),
    ("G1 X20 F6000\nY20\nX0\nY0", 0.0, 4 * rest_to_rest(20, V, A)),
    ("G1 X10 F6000\nY10", 0.01, 2 * _LEG),
    # 157 chords of r = 10 mm at 10 mm/s; the end chords lean pi/157 off the y axis
    ("G2 X0 Y0 I10 F600", 0.01, 157 * 2 * 10 * math.sin(math.pi / 157) / 10
     + 10 / (A / math.cos(math.pi / 157))),
    ("G0 X10\nG4 P0.5", 0.0, rest_to_rest(10, V, A) + 0.5),
    ("G1 X10 F6000\nM8\nX20", 0.01, 2 * rest_to_rest(10, V, A)),
    ("M8\nG1 X10 F6000\nM8\nX20", 0.01, rest_to_rest(20, V, A)),
])
def test_grbl_closed_form(text, d, want):
    assert grbl_cycle_time(program(text), preset("router1k"), d) == pytest.approx(want, rel=1e-9)


def test_grbl_arc_chords_and_buffer():
    m = preset("router1k")
    arc = next(s for s in Interpreter(m).run(program("G2 X0 Y0 I10 F600")) if isinstance(s, Arc))
    assert len(arc_chords(arc)) == 157
    # 100 collinear 0.5 mm blocks: a buffer of 6 plans 4 blocks (2 mm) ahead to rest, so no
    # entry exceeds v^2 = 2 a 2 mm = 4000; the middle blocks accelerate to v^2 = 4500 and
    # back within themselves, the first and last four ramp at a.
    text = "G1 X0.5 F6000\n" + "\n".join(f"X{0.5 * k:g}" for k in range(2, 101))
    full = grbl_cycle_time(program(text), m, 0.01)
    assert full == pytest.approx(rest_to_rest(50, V, A), rel=1e-9)
    want = 2 * math.sqrt(4000) / A + 92 * 2 * (math.sqrt(4500) - math.sqrt(4000)) / A
    assert grbl_cycle_time(program(text), m, 0.01, planner_blocks=6) == pytest.approx(want,
                                                                                     rel=1e-9)


def test_grbl_split_and_velocity_jumps():
    m = preset("router1k")
    s = grbl_estimate(program("G1 X10 F6000\nY10"), m, 0.01)
    assert s.cycle_time == pytest.approx(2 * _LEG, rel=1e-9)
    assert s.parts["at_feed_s"] == pytest.approx(2 * (10 - V * V / (2 * A)
                                                      - (V * V - _VJ2) / (2 * A)) / V)
    assert s.parts["joins_corners_s"] == pytest.approx(2 * (V - math.sqrt(_VJ2)) / A)
    assert s.parts["accel_curves_s"] == pytest.approx(2 * V / A)
    # at the corner X stops and Y starts at v_j: a jump of v_j in one servo period
    assert s.junctions == 1 and s.jumps_over == 1
    assert s.worst_jump == pytest.approx(math.sqrt(_VJ2) / (A * 1e-3))


def test_models_take_the_machine_times():
    data = {"servo_period": 1e-3, "axes": {"x": {"vmax": V, "amax": A},
                                           "y": {"vmax": V, "amax": A}},
            "times": {"tool_change": 7.0, "spindle_start": 2.0}}
    m = machine_from_dict(data)
    text = "T1 M6\nM3 S1000\nG1 X100 F6000\nM5\nT2 M6\nM3\nG1 X200"
    base = 2 * rest_to_rest(100, V, A)        # long enough to cruise half the way (Klipper)
    assert grbl_cycle_time(program(text), m, 0.01) == pytest.approx(base + 18.0)
    assert linuxcnc_cycle_time(program(text), m, 0.01) == pytest.approx(base + 18.0)
    assert klipper_estimate(program(text), m).cycle_time == pytest.approx(base + 18.0)


def test_linuxcnc_closed_form():
    m = preset("router1k")
    # 90-degree corner, 20 mm legs, P = 0.01: theta = pi/4, d_tol = R = 0.01 (1 + sqrt 2),
    # v = sqrt(a_n R) with a_n = sqrt(3)/2 a; the arc at that speed, lines accelerate at a.
    r = 0.01 * (1 + math.sqrt(2))
    vb = math.sqrt(math.sqrt(3) / 2 * A * r)
    leg_d = 20 - r
    leg = V / A + (V - vb) / A + (leg_d - V * V / (2 * A) - (V * V - vb * vb) / (2 * A)) / V
    assert linuxcnc_cycle_time(program("G1 X10 F6000"), m, 0.01) == pytest.approx(0.2)
    assert linuxcnc_cycle_time(program("G1 X20 F6000\nY20"), m, 0.01) == \
        pytest.approx(2 * leg + r * math.pi / 2 / vb, rel=1e-9)
    assert linuxcnc_cycle_time(program("G1 X2 F6000\nX4\nX6 Y0.005\nX10"), m, 0.01) == \
        pytest.approx(0.2, rel=1e-9)
    # exact path (G61): a stop at the corner, both legs keeping 1 - ARC_BLEND_KINK_RATIO of a
    assert linuxcnc_cycle_time(program("G61\nG1 X20 F6000\nY20"), m, 0.01) == \
        pytest.approx(2 * rest_to_rest(20, V, 0.9 * A), rel=1e-9)
    # a reversal (G61 or G64) stops without that mark
    assert linuxcnc_cycle_time(program("G61\nG1 X20 F6000\nX0"), m, 0.01) == \
        pytest.approx(2 * rest_to_rest(20, V, A), rel=1e-9)
    zig = "\n".join(f"G1 X{0.1 * k:.1f} Y{0.05 * (k % 2):.2f} F6000" for k in range(1, 201))
    runs = merged_moves(Interpreter(m).run(program(zig)), 0.1)
    assert [len(r) for r in runs] == [2]         # 101 points, then 99


def test_linuxcnc_circle_share_by_hand():
    # r = 10 mm circle at 30 mm/s; the share is set by the arc's maximum speed, 100 mm/s:
    # a_n = 100^2 / 10 = 1000 = a, beyond sqrt(3)/2 a, so the speed is cut to
    # sqrt(sqrt(3)/2 a r) (above the feed) and the tangential share is 1/2 (G61 and G64)
    m = preset("router1k")
    circle = "G2 X0 Y0 I10 J0 F1800"
    length, v = 2 * math.pi * 10, 30.0
    for text, tol in ((circle, 0.01), ("G61\n" + circle, 0.0)):
        got = linuxcnc_cycle_time(program(text), m, tol)
        assert got == pytest.approx(length / v + v / (0.5 * A), rel=1e-9)
    # r = 40 mm: a_n = 250; G61 keeps sqrt(1 - 0.25^2) of a, G64 (finalised as parabolic,
    # with a / 2: a_n = 250 < sqrt(3)/2 500) keeps sqrt(1 - 0.5^2) of a
    big = "G2 X0 Y0 I40 J0 F1800"
    length = 2 * math.pi * 40
    exact = linuxcnc_cycle_time(program("G61\n" + big), m, 0.0)
    assert exact == pytest.approx(length / v + v / (A * math.sqrt(1 - 0.25**2)), rel=1e-9)
    blended = linuxcnc_cycle_time(program(big), m, 0.01)
    assert blended == pytest.approx(length / v + v / (A * math.sqrt(1 - 0.5**2)), rel=1e-9)


def test_linuxcnc_last_move_and_ramps_by_hand():
    m = preset("router1k")
    # 90-degree corner, 2 mm legs, P1: T = L / 4 = 0.5, the blend takes half of each leg
    # (d = R = 1), v_plan = sqrt(sqrt(3)/2 a R); the last leg (1 mm left) is entered at
    # most at sqrt(a / 2 * 1) (not finalised, parabolic), so the arc slows to it at a / 2
    vb = math.sqrt(math.sqrt(3) / 2 * A)
    vl = math.sqrt(A / 2)
    arc = math.pi / 2
    slow_d = (vb * vb - vl * vl) / A
    leg1 = math.sqrt((A * 2 * 1 + vb * vb) / 2)          # peak of the first leg
    leg2 = math.sqrt((A * 2 * 1 + vl * vl) / 2)
    want = (leg1 / A + (leg1 - vb) / A + (arc - slow_d) / vb + (vb - vl) / (A / 2)
            + (leg2 - vl) / A + leg2 / A)
    assert linuxcnc_cycle_time(program("G1 X2 F6000\nY2"), m, 1.0) == pytest.approx(want,
                                                                                   rel=1e-9)
    # a zig-zag of 0.2 mm legs turning 60 degrees, P0.01, on the peers' machine: the inner
    # legs (7.5 ms) are ramps at the blend speed (no peak), the outer ones trapezoids
    zig = "\n".join(f"G1 X{0.17321 * k:.5f} Y{0.1 * (k % 2):.1f} F6000" for k in range(1, 5))
    leg, a_line = math.hypot(0.17321, 0.1), 5000 / (0.17321 / math.hypot(0.17321, 0.1))
    theta = math.acos((0.1**2 - 0.17321**2) / leg**2) / 2       # half of 180 - the turn
    d = math.cos(theta) * 0.01 / (1 - math.sin(theta))
    r = math.tan(theta) * d
    vz = math.sqrt(math.sqrt(3) / 2 * 5000 * r)
    peak = math.sqrt((2 * a_line * (leg - d) + vz * vz) / 2)
    want = 2 * (2 * peak - vz) / a_line + 2 * (leg - 2 * d) / vz + 3 * r * (math.pi - 2 * theta) / vz
    got = linuxcnc_cycle_time(program(zig), peers_machine(), 0.01)
    assert got == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("mcr", [0.0, 0.5])
def test_klipper_minimum_cruise_ratio_by_hand(mcr):
    # two collinear 2 mm moves: the pseudo-acceleration a (1 - mcr) caps the peak at
    # v_c^2 = 2 d a (1 - mcr), reached after d (1 - mcr); cruise over 2 d mcr
    m = preset("router1k")
    s = KlipperSettings(100.0, 1000.0, 100.0, 1000.0, mcr, 5.0)
    d, a = 2.0, 1000.0
    vc = math.sqrt(2 * d * a * (1 - mcr))
    want = 2 * d * (1 - mcr) / (vc / 2) + 2 * d * mcr / vc
    got = klipper_estimate(program("G1 X2 F6000\nG1 X4"), m, s).cycle_time
    assert got == pytest.approx(want, rel=1e-12)


def test_klipper_square_corner_velocity_and_z_limits_by_hand():
    m = preset("router1k")
    s = KlipperSettings(100.0, 1000.0, 10.0, 100.0, 0.0, 5.0)
    # a 90-degree corner is taken at square_corner_velocity (R jd a = scv^2)
    v, a, vj = 100.0, 1000.0, 5.0
    leg = v / a + (v - vj) / a + (20 - v * v / 2 / a - (v * v - vj * vj) / 2 / a) / v
    split = klipper_estimate(program("G1 X20 F6000\nG1 Y20"), m, s)
    assert split.cycle_time == pytest.approx(2 * leg, rel=1e-12)
    assert split.worst_jump == pytest.approx(vj / (a * 1e-3))
    # a 3-4-5 move with Z: speed and acceleration at most max_z_* x 5 / 4
    got = klipper_estimate(program("G1 X3 Z4 F6000"), m, s).cycle_time
    assert got == pytest.approx(rest_to_rest(5.0, 12.5, 125.0), rel=1e-12)
    # reversal: a stop
    back = klipper_estimate(program("G1 X10 F6000\nG1 X0"), m, s).cycle_time
    assert back == pytest.approx(2 * rest_to_rest(10, v, a), rel=1e-12)


def test_klipper_settings_from_the_machine():
    s = KlipperSettings.of(preset("router1k"))
    assert (s.max_velocity, s.max_accel, s.max_z_velocity, s.max_z_accel) == (100, 1000, 50, 500)
    assert (s.minimum_cruise_ratio, s.square_corner_velocity) == (0.5, 5.0)
    assert s.junction_deviation == pytest.approx(25 * (math.sqrt(2) - 1) / 1000)


# -- the measured peers -------------------------------------------------------------------

def peers_machine():
    """MANIFEST.md: X and Y 120 mm/s (7200 mm/min), 5000 mm/s^2; LinuxCNC at 40 us."""
    return machine_from_dict({"servo_period": 4e-5, "axes": {
        "x": {"vmax": 120.0, "amax": 5000.0}, "y": {"vmax": 120.0, "amax": 5000.0}}})


def measured(name):
    return json.loads((PEERS / name).read_text())["times"]


def peer_program(case, exact=False):
    lines = lines_of((PEERS / "programs" / f"{case}.nc").read_text())
    return ([(0, "G61")] if exact else []) + lines


GRBL_CASES = [(c, d) for c, by in measured("grbl_sim.json").items() for d in by]


@pytest.mark.parametrize("case,dev", GRBL_CASES)
def test_grbl_model_within_1_percent_of_grbl_sim(case, dev):
    want = measured("grbl_sim.json")[case][dev]
    got = grbl_cycle_time(peer_program(case), peers_machine(), float(dev))
    assert got == pytest.approx(want, rel=0.01)


LINUXCNC_CASES = [(c, k) for c, by in measured("linuxcnc.json").items() for k in by]


@pytest.mark.parametrize("case,key", LINUXCNC_CASES)
def test_linuxcnc_model_within_2_percent_of_linuxcnc(case, key):
    want = measured("linuxcnc.json")[case][key]
    exact = key == "exact"
    got = linuxcnc_cycle_time(peer_program(case, exact), peers_machine(),
                              0.0 if exact else float(key))
    assert got == pytest.approx(want, rel=0.02)


def test_copied_peer_data_is_shared_data():
    source = SHARED / "peers"
    if not source.is_dir():
        pytest.skip(f"{source} is absent (the copy in tests/data/peers is used)")
    for name in ("grbl_sim.json", "linuxcnc.json", *(f"programs/{c}.nc" for c in
                                                     ("corner", "square", "circle", "zigzag",
                                                      "star"))):
        assert (PEERS / name).read_bytes() == (source / name).read_bytes(), name


# -- cncinterp estimate -------------------------------------------------------------------

def run_cli(args):
    from click.testing import CliRunner

    from cncinterp.cli import main
    return CliRunner().invoke(main, args)


def test_estimate_prints_both_times_and_writes_the_summary(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text("servo_period = 4e-5\n[axes.x]\nvmax = 120.0\namax = 5000.0\n[axes.y]\n"
                 "vmax = 120.0\namax = 5000.0\n[controller.grbl]\njunction_deviation = 0.1\n"
                 "arc_tolerance = 0.002\nplanner_blocks = 16\n")
    out = tmp_path / "s.json"
    r = run_cli(["estimate", str(PEERS / "programs" / "square.nc"), "--like", "grbl",
                 "--machine", str(m), "--summary", str(out), "--planner-blocks", "0"])
    assert r.exit_code == 0, r.output
    s = json.loads(out.read_text())
    assert s["controller_cycle_time_s"] == pytest.approx(
        measured("grbl_sim.json")["square"]["0.1"], rel=0.01)
    assert s["controller_settings"] == {"junction_deviation_mm": 0.1, "arc_tolerance_mm": 0.002,
                                        "planner_blocks": None}
    assert s["cncinterp_cycle_time_s"] == pytest.approx(s["plan"]["cycle_time_s"])
    diff = s["split_s"]["difference"]
    assert sum(diff.values()) == pytest.approx(s["controller_cycle_time_s"]
                                               - s["cncinterp_cycle_time_s"], abs=1e-9)
    lim = s["controller_limits"]
    assert lim["junctions"] == 3 and lim["velocity_jumps_over_one_servo_period"] == 3
    assert f"cncinterp     {s['cncinterp_cycle_time_s']:.4f} s" in r.output
    assert "grbl 1.1 leaves the axis limits at 3 of 3 junctions (100.0 %)" in r.output


def test_estimate_from_the_controllers_settings(tmp_path):
    settings = DATA / "settings"
    prog = tmp_path / "p.nc"            # inside the printer's travel, X 0-235, Y 0-225
    prog.write_text("G21 G90\nG0 X50 Y50\nG1 X150 F9000\nY150\nX50\nY50\nM2\n")
    r = run_cli(["estimate", str(prog), "--like", "klipper", "--settings",
                 str(settings / "klipper_printer.cfg"), "-q", "--summary", "-"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output)
    assert s["controller_settings"]["minimum_cruise_ratio"] == 0.4
    assert s["controller_settings"]["max_velocity"] == 300.0
    assert s["plan"]["servo_period_s"] == 1e-3
    r = run_cli(["estimate", str(PEERS / "programs" / "star.nc"), "--like", "grbl",
                 "--settings", str(settings / "grbl_router.txt"), "--machine", "m.toml"])
    assert r.exit_code == 2 and r.output.strip() == "give --machine or --settings, not both"


def test_estimate_refuses_what_the_controller_lacks_with_the_line(tmp_path):
    prog = tmp_path / "p.nc"
    prog.write_text("G21 G90\nG1 X1 F600\nG5.1 X2 Y1 I1 J1\nM2\n")
    r = run_cli(["estimate", str(prog), "--like", "grbl"])
    assert r.exit_code == 2
    assert r.output.strip() == f"{prog}:3: grbl: Bezier (grbl has no splines)"


def test_report_shows_the_controllers_time_beside_cncinterps(tmp_path):
    out, summary = tmp_path / "r.html", tmp_path / "s.json"
    r = run_cli(["report", str(PEERS / "programs" / "star.nc"), "--like", "grbl", "-q",
                 "--preset", "table5.1", "-o", str(out), "--summary", str(summary)])
    assert r.exit_code == 0, r.output
    page = out.read_text()
    e = json.loads(summary.read_text())["estimate"]
    assert "<h2>Beside grbl 1.1</h2>" in page
    assert (f"<td>cycle time</td><td>{e['cncinterp_cycle_time_s']:.4f}</td>"
            f"<td>{e['controller_cycle_time_s']:.4f}</td>") in page
    assert e["controller_cycle_time_s"] == pytest.approx(
        measured("grbl_sim.json")["star"]["0.01"], rel=0.01)
