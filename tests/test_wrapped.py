"""Wrapped rotary axes (``wrapped = true`` in [axes.a], LinuxCNC's WRAPPED_ROTARY): G90 ends
by the sign of the word modulo 360, G91 as given, the read-back parameters modulo 360, the
planned trajectory continuous and within every axis's limits, and the machine file's
refusals."""

import numpy as np
import pytest
from click.testing import CliRunner

from cncinterp.cli import main
from cncinterp.machine.checks import MachineError
from cncinterp.machine.config import load_machine, machine_from_dict
from cncinterp.program.interpreter import Interpreter
from cncinterp.program.offsets import unwrap_angle, wrap_angle
from cncinterp.program.parameters import Parameters
from cncinterp.stream.segments import Segment

from .conftest import lines_of, refusal, run_plan
from .guarantees import check_trajectory

LINEAR = {"vmax": 100.0, "amax": 1000.0}
ROTARY = {"vmax": 360.0, "amax": 3600.0}


def machine(**a_keys):
    """X Y Z (100 mm/s, 1000 mm/s^2) and a wrapped A (360 deg/s, 3600 deg/s^2)."""
    axes = {"x": LINEAR, "y": LINEAR, "z": LINEAR, "a": {**ROTARY, "wrapped": True, **a_keys}}
    return machine_from_dict({"servo_period": 1e-3, "axes": axes}, source="mill4.toml")


def a_moves(text, m=None):
    """(start, end) of A (deg) of each move of ``text``, and the parameters after it."""
    params = Parameters()
    interp = Interpreter(m or machine(), params=params)
    ends = [(s.start[3], s.end[3]) for s in interp.run(lines_of(text))
            if isinstance(s, Segment)]
    return [(float(a), float(b)) for a, b in ends], params


def test_unwrap_angle_follows_the_sign_of_the_word():
    assert unwrap_angle(10.0, 350.0) == 370.0          # +20, not -340
    assert unwrap_angle(350.0, 10.0) == 350.0          # +340: a positive word turns positive
    assert unwrap_angle(-350.0, 10.0) == -10.0         # -20
    assert unwrap_angle(-0.0, 10.0) == 0.0 and unwrap_angle(0.0, 10.0) == 360.0
    assert unwrap_angle(180.0, 0.0) == 180.0 and unwrap_angle(-180.0, 0.0) == -180.0
    assert unwrap_angle(10.0, 370.0) == 370.0          # already there: no move
    assert wrap_angle(-10.0) == 350.0 and wrap_angle(720.0) == 0.0 and wrap_angle(-1e-20) == 0.0


def test_g90_moves_by_the_sign_and_g91_by_the_word():
    ends, params = a_moves("G90 G0 A350\nG0 A10\nG0 A-350\nG0 A350\nG91 G0 A720\nG0 A-30")
    # A350 at 350 (the fourth line) does not move
    assert [b - a for a, b in ends] == [350.0, 20.0, -20.0, 720.0, -30.0]
    assert ends[-1][1] == 1040.0                      # unwrapped inside: 350 + 720 - 30
    assert params[5423] == pytest.approx(320.0) and params[5024] == pytest.approx(320.0)


def test_read_back_is_modulo_360_in_program_coordinates():
    text = "G0 A350\nG0 A10\nG10 L2 P1 A5\nG54"       # machine 370, G54 offset 5: program 365
    _, params = a_moves(text)
    assert params[5423] == pytest.approx(5.0) and params[5024] == pytest.approx(10.0)
    ends, params = a_moves(text + "\nG0 A-350")        # program 365 (5) -> 350, the - way
    assert ends[-1] == (370.0, 355.0) and params[5423] == pytest.approx(350.0)


def test_g28_goes_home_by_the_sign_and_g28_1_stores_the_wrapped_angle():
    ends, params = a_moves("G0 A350\nG0 A100\nG28.1\nG91 G0 A400\nG90 G28")
    assert ends[1] == (350.0, 460.0) and params[5164] == pytest.approx(100.0)
    assert ends[-1] == (860.0, 1180.0)                # from 860 (140) on to 100, positive


def test_g53_and_out_of_range_words():
    ends, _ = a_moves("G0 A350\nG0 A10\nG53 G0 A-20")   # from 370 (10) to 20, the - way
    assert ends[-1] == (370.0, 20.0)
    err = refusal("G0 A360", machine())
    assert err.message.startswith("invalid absolute position A360 for wrapped rotary axis A")
    assert a_moves("G91 G0 A360")[0] == [(0.0, 360.0)]


def test_plan_is_continuous_and_within_the_limits():
    text = "G21 G90\nG1 X10 A350 F600\nG1 X20 A10\nG1 A-350 F3600\nG91 G1 A720\nG90 G1 X0 A90\nM2"
    m = machine()
    segs = [s for s in Interpreter(m).run(lines_of(text)) if isinstance(s, Segment)]
    _, cols = run_plan(text, m)
    assert np.max(np.abs(np.diff(cols["a"]))) < 1.0    # never a 360 deg jump
    # 350, 370, 350, 1070 (two turns), then A90 the + way from 1070 (350): 1170
    assert [b - a for a, b in a_moves(text)[0]] == [350.0, 20.0, -20.0, 720.0, 100.0]
    assert cols["a"][-1] == pytest.approx(1170.0, abs=1e-6)
    assert cols["a"].min() == pytest.approx(0.0, abs=1e-6)
    check_trajectory(cols, m, segs, {s.line: s.feed for s in segs})


@pytest.mark.parametrize("axes, message", [
    ({"x": {**LINEAR, "wrapped": True}}, "axes.x.wrapped: only a rotary axis (a, b, c) can be "
                                         "wrapped, x is linear"),
    ({"a": {**ROTARY, "wrapped": True, "min": -10.0}}, "axes.a.wrapped: a wrapped axis has no "
                                                       "travel limits (remove axes.a.min)"),
    ({"a": {**ROTARY, "wrapped": 1}}, "axes.a.wrapped must be true or false, got 1"),
])
def test_machine_file_refusals(axes, message):
    with pytest.raises(MachineError) as info:
        machine_from_dict({"servo_period": 1e-3,
                           "axes": {"x": LINEAR, "y": LINEAR, **axes}}, source="m.toml")
    assert str(info.value) == f"m.toml: {message}"


def test_without_wrapped_nothing_wraps():
    m = machine_from_dict({"servo_period": 1e-3, "axes": {"x": LINEAR, "y": LINEAR,
                                                          "z": LINEAR, "a": ROTARY}})
    ends, params = a_moves("G0 A350\nG0 A10\nG0 A400", m)
    assert ends == [(0.0, 350.0), (350.0, 10.0), (10.0, 400.0)] and params[5423] == 400.0


def test_linuxcnc_import_reads_wrapped_rotary(tmp_path):
    ini = tmp_path / "mill4.ini"
    ini.write_text("[AXIS_X]\nMAX_VELOCITY = 2\nMAX_ACCELERATION = 20\n[AXIS_Y]\n"
                   "MAX_VELOCITY = 2\nMAX_ACCELERATION = 20\n[AXIS_A]\nMAX_VELOCITY = 90\n"
                   "MAX_ACCELERATION = 900\nMIN_LIMIT = -9999\nMAX_LIMIT = 9999\n"
                   "WRAPPED_ROTARY = 1\n")
    out = tmp_path / "m.toml"
    r = CliRunner().invoke(main, ["machine", "import", str(ini), "--from", "linuxcnc",
                                  "-o", str(out)])
    assert r.exit_code == 0, r.output
    m, text = load_machine(out), out.read_text()
    assert m.wrapped == (False, False, True) and np.isinf(m.travel_max[2])
    assert "wrapped = true  # [AXIS_A] WRAPPED_ROTARY (line 12)" in text
    assert "travel limits are left out (min, max)" in text
