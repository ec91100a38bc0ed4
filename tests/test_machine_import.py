"""cncinterp machine import: grbl $$, LinuxCNC INI, Klipper printer.cfg -> machine TOML."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from cncinterp.cli import main
from cncinterp.machine.config import MachineError, load_machine, machine_from_dict
from cncinterp.machine.settings import SettingsError, import_machine

from .conftest import DATA

SETTINGS = DATA / "settings"


def imported(tmp_path, name, fmt):
    out = tmp_path / "m.toml"
    r = CliRunner().invoke(main, ["machine", "import", str(SETTINGS / name), "--from", fmt,
                                  "-o", str(out)])
    assert r.exit_code == 0, r.output
    return load_machine(out), out.read_text()


def test_grbl_dump_with_soft_limits(tmp_path):
    m, text = imported(tmp_path, "grbl_router.txt", "grbl")
    assert m.servo_period == 1e-3 and "grbl steps without a servo period: 1 ms" in text
    assert m.vmax.tolist() == pytest.approx([5000 / 60, 4800 / 60, 1000 / 60])
    assert m.amax.tolist() == [500.0, 400.0, 200.0]
    assert m.travel_min.tolist() == [-800.0, -600.0, -100.0] and m.travel_max.tolist() == [0] * 3
    assert m.controller == {"grbl": {"junction_deviation": 0.02, "arc_tolerance": 0.002}}
    assert "vmax = 83.3333333333  # $110 mm/min / 60 (line 26)" in text


def test_grbl_partial_dump_takes_stated_defaults_and_no_travel_without_soft_limits(tmp_path):
    m, text = imported(tmp_path, "grbl_partial.txt", "grbl")
    assert m.vmax.tolist() == pytest.approx([120.0, 120.0, 500 / 60])
    assert m.amax.tolist() == [5000.0, 5000.0, 10.0]
    assert all(math.isinf(v) for v in m.travel_min)
    assert "$122 not in the file: grbl 1.1's default 10" in text
    assert "$11 not in the file: grbl 1.1's default 0.01" in text
    assert "soft limits are off ($20=0)" in text
    assert m.controller["grbl"]["junction_deviation"] == 0.01


def test_linuxcnc_inch_config_is_converted_and_jerk_recorded(tmp_path):
    m, text = imported(tmp_path, "linuxcnc_inch.ini", "linuxcnc")
    assert m.servo_period == pytest.approx(1e-3)
    assert m.vmax.tolist() == pytest.approx([4 * 25.4, 3 * 25.4, 2 * 25.4])
    assert m.amax.tolist() == pytest.approx([2540.0, 2032.0, 1016.0])
    assert m.travel_min.tolist() == pytest.approx([-254.0, -127.0, -101.6])
    assert m.travel_max.tolist() == pytest.approx([254.0, 127.0, 12.7])
    assert m.controller["linuxcnc"]["max_jerk"] == pytest.approx({"x": 254000.0, "y": 203200.0})
    assert "[AXIS_X] MAX_VELOCITY (line 33)" in text and "x 25.4" in text
    # MAX_JERK is the planner's jmax too (mm/s^3), none on Z
    assert m.jmax[:2].tolist() == pytest.approx([254000.0, 203200.0]) and m.jerk_limited
    assert not np.isfinite(m.jmax[2])


def test_linuxcnc_joints_only_and_default_servo_period(tmp_path):
    m, text = imported(tmp_path, "linuxcnc_joints_mm.ini", "linuxcnc")
    assert m.axes == ("x", "y") and m.vmax.tolist() == [120.0, 120.0]
    assert m.servo_period == pytest.approx(1e-3)
    assert "SERVO_PERIOD not in the file: LinuxCNC's default 1e+06 ns" in text
    assert all(math.isinf(v) for v in m.travel_max)      # MAX_LIMIT 1e99 is none


def test_klipper_printer_cfg(tmp_path):
    m, text = imported(tmp_path, "klipper_printer.cfg", "klipper")
    assert m.servo_period == 1e-3 and "1 ms" in text
    assert m.vmax.tolist() == [300.0, 300.0, 5.0] and m.amax.tolist() == [3000.0, 3000.0, 100.0]
    assert m.travel_min.tolist() == [0.0, 0.0, -2.0]
    assert m.travel_max.tolist() == [235.0, 225.0, 250.0]
    k = m.controller["klipper"]
    assert k["minimum_cruise_ratio"] == 0.4 and k["square_corner_velocity"] == 5.0
    assert "square_corner_velocity not in the file: Klipper's default 5" in text


@pytest.mark.parametrize("fmt,text,line,message", [
    ("grbl", "$110=7200\n$111=x\n", 2, "$111: expected a number, got 'x'"),
    ("grbl", "$110=-5\n", 1, "x vmax from $110 mm/min / 60 must be > 0"),
    ("grbl", "ok\n", 1, "no grbl setting"),
    ("linuxcnc", "[AXIS_X]\nMAX_VELOCITY = 3\njunk line\n", 3, "not 'KEY = value'"),
    ("linuxcnc", "[TRAJ]\nLINEAR_UNITS = furlong\n[AXIS_X]\n", 2, "LINEAR_UNITS 'furlong'"),
    ("linuxcnc", "[AXIS_X]\nMAX_VELOCITY = 3\n", 1, "no [AXIS_Y]"),
    ("linuxcnc", "MAX_VELOCITY = 3\n", 1, "a setting before any [SECTION]"),
    ("klipper", "[printer]\nmax_velocity: 3x0\n", 2, "max_velocity: expected a number"),
    ("klipper", "[stepper_x]\nposition_max: 200\n\n[printer]\nmax_velocity: 300\n", 4,
     "[printer] has no max_accel (Klipper requires it)"),
])
def test_unreadable_settings_are_one_line_with_file_and_line(tmp_path, fmt, text, line, message):
    f = tmp_path / "settings"
    f.write_text(text)
    with pytest.raises(SettingsError) as info:
        import_machine(f, fmt)
    assert info.value.line == line and message in info.value.message
    out = tmp_path / "m.toml"
    r = CliRunner().invoke(main, ["machine", "import", str(f), "--from", fmt, "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    assert r.output.strip().startswith(f"{f}:{line}: ") and len(r.output.splitlines()) == 1


def test_controller_tables_are_checked():
    base = {"servo_period": 1e-3, "axes": {"x": {"vmax": 1.0, "amax": 1.0},
                                           "y": {"vmax": 1.0, "amax": 1.0}}}
    with pytest.raises(MachineError, match="unknown key 'controller.mach3'"):
        machine_from_dict({**base, "controller": {"mach3": {}}}, "m.toml")
    with pytest.raises(MachineError, match="unknown key 'controller.grbl.jd'"):
        machine_from_dict({**base, "controller": {"grbl": {"jd": 0.01}}}, "m.toml")
    with pytest.raises(MachineError, match="controller.linuxcnc.max_jerk.x: expected a "
                                           "positive number"):
        machine_from_dict({**base, "controller": {"linuxcnc": {"max_jerk": {"x": 0}}}}, "m.toml")


def test_linuxcnc_other_axes_come_from_their_axis_sections(tmp_path):
    ini = tmp_path / "mill4.ini"
    ini.write_text("[TRAJ]\nLINEAR_UNITS = inch\n[AXIS_X]\nMAX_VELOCITY = 2\n"
                   "MAX_ACCELERATION = 20\n[AXIS_Y]\nMAX_VELOCITY = 2\nMAX_ACCELERATION = 20\n"
                   "[AXIS_A]\nMAX_VELOCITY = 90\nMAX_ACCELERATION = 900\nMAX_LIMIT = 360\n"
                   "[AXIS_W]\nMAX_VELOCITY = 1\nMAX_ACCELERATION = 10\n")
    m, text = imported(tmp_path, ini, "linuxcnc")      # an absolute path: SETTINGS / ini is ini
    assert m.axes == ("x", "y", "a", "w")
    assert m.vmax.tolist() == pytest.approx([50.8, 50.8, 90.0, 25.4])   # A unscaled: degrees
    assert m.travel_max[2] == 360.0
    assert "[axes.a]  # rotary: deg, deg/s, deg/s^2" in text
