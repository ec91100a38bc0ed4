import numpy as np
import pytest

from cncinterp.machine.config import (MachineError, PRESETS, load_machine, machine_from_dict,
                                      preset, preset_table)


def test_default_preset_is_table_5_1_with_z_at_25_khz():
    m = preset()
    assert m.servo_period == pytest.approx(4e-5)
    assert m.axes == ("x", "y", "z")
    assert m.vmax.tolist() == [120, 120, 60] and m.amax.tolist() == [5000, 5000, 2000]


@pytest.mark.parametrize("name,period,v,a", [
    ("table3.2", 4e-5, [200, 200], [5000, 5000]), ("table4.1", 4e-5, [120, 120], [3680, 3680]),
    ("table5.1", 4e-5, [120, 120], [5000, 5000]),
    ("router1k", 1e-3, [100, 100, 50], [1000, 1000, 500]),
    ("mill1k", 1e-3, [400, 400, 400], [4000, 4000, 3000])])
def test_presets(name, period, v, a):
    m = preset(name)
    assert m.servo_period == period and m.vmax.tolist() == v and m.amax.tolist() == a
    assert name in PRESETS


def test_preset_table_lists_every_preset_and_its_values():
    rows = preset_table().splitlines()
    assert [r.split()[0] for r in rows] == list(PRESETS)
    router = next(r for r in rows if r.startswith("router1k"))
    assert "1000 Hz" in router and "z 50 mm/s 500 mm/s^2" in router
    assert "(default)" in rows[0] and rows[0].startswith("table5.1-xyz")


def test_unknown_preset():
    with pytest.raises(MachineError, match="unknown preset"):
        preset("table9")


def test_toml_file(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text("servo_period = 1e-3\n[axes.x]\nvmax = 50\namax = 500\n"
                 "[axes.y]\nvmax = 40\namax = 400\nrapid = 30\n[axes.z]\nvmax=10\namax=100\n")
    m = load_machine(f)
    assert m.axes == ("x", "y", "z")
    assert m.rapid.tolist() == [50, 30, 10]
    assert m.stopping_distance == pytest.approx((50**2 + 40**2 + 10**2) / (2 * 100))


@pytest.mark.parametrize("data,needle", [
    ({"servo_period": 1e-3, "axes": {"x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1}}},
     "axes.y.amax"),
    ({"servo_period": 1e-3, "axes": {"x": {"vmax": 1, "amax": 1, "jerk": 3},
                                     "y": {"vmax": 1, "amax": 1}}}, "axes.x.jerk"),
    ({"servo_period": 1e-3, "speed": 3, "axes": {}}, "speed"),
    ({"axes": {"x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1}}}, "servo_period"),
    ({"servo_period": -1, "axes": {}}, "servo_period"),
    ({"servo_period": 1e-3, "axes": {"x": {"vmax": 1, "amax": 1}}}, "axes.y"),
    ({"servo_period": 1e-3, "axes": {"x": {"vmax": "fast", "amax": 1},
                                     "y": {"vmax": 1, "amax": 1}}}, "axes.x.vmax"),
    ({"servo_period": 1e-3, "axes": {"x": {"vmax": 1, "amax": 1, "rapid": 2},
                                     "y": {"vmax": 1, "amax": 1}}}, "rapid"),
    ({"servo_period": 1e-3, "axes": {"x": {"vmax": 1, "amax": 1}, "y": {"vmax": 1, "amax": 1},
                                     "q": {"vmax": 1, "amax": 1}}}, "axes.q"),
])
def test_errors_name_the_key(data, needle):
    with pytest.raises(MachineError, match=needle.replace(".", r"\.")):
        machine_from_dict(data)


def test_bad_toml_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("servo_period = \n")
    with pytest.raises(MachineError, match="bad.toml"):
        load_machine(f)


def _xy(**extra):
    return {"servo_period": 1e-3, "axes": {"x": {"vmax": 1, "amax": 1, **extra},
                                           "y": {"vmax": 1, "amax": 1}}}


def test_plant_table_is_checked_when_the_machine_is_loaded():
    with pytest.raises(MachineError, match=r"plant\.foo"):
        machine_from_dict({**_xy(), "plant": {"foo": 1}})
    with pytest.raises(MachineError, match=r"plant\.x\.inertia"):
        machine_from_dict({**_xy(), "plant": {"x": {"inertia": -1}}})
    assert machine_from_dict({**_xy(), "plant": {"bandwidth": 300}}).plant == {"bandwidth": 300}


def test_travel_limits_default_to_none():
    m = machine_from_dict({**_xy(min=-5, max=200)})
    assert m.travel_min.tolist() == [-5, -np.inf] and m.travel_max.tolist() == [200, np.inf]
    with pytest.raises(MachineError, match=r"axes\.x\.min \(3.0\) must be below"):
        machine_from_dict(_xy(min=3, max=2))
    with pytest.raises(MachineError, match=r"axes\.x\.max"):
        machine_from_dict(_xy(max="far"))


def test_tools_table_and_tool_lengths():
    m = machine_from_dict({**_xy(), "tool_lengths": {"1": 3.0},
                           "tools": {"2": {"length": 5.0, "diameter": 6.0}}})
    assert m.tool_lengths == {1: 3.0} and m.tools == {2: {"length": 5.0, "diameter": 6.0}}
    with pytest.raises(MachineError, match=r"tools\.2\.length"):
        machine_from_dict({**_xy(), "tool_lengths": {"2": 3.0}, "tools": {"2": {}}})
    with pytest.raises(MachineError, match=r"tools\.2\.radius"):
        machine_from_dict({**_xy(), "tools": {"2": {"radius": 3.0}}})


def test_sample_mill_uses_every_key():
    from pathlib import Path
    m = load_machine(Path(__file__).resolve().parents[1] / "samples" / "mill3.toml")
    assert m.axes == ("x", "y", "z") and m.travel_max.tolist() == [1000, 1000, 500]
    assert m.tool_lengths == {1: 0.0} and m.tools == {2: {"length": 35.0, "diameter": 6.0}}
    assert m.work_offsets["G54"].tolist() == [0, 0, 0] and m.home.tolist() == [0, 0, 50]


def test_parameters_table_and_param_values(tmp_path):
    from cncinterp.machine.config import with_parameters

    path = tmp_path / "m.toml"
    path.write_text('servo_period = 1e-3\n[axes.x]\nvmax = 1\namax = 1\n[axes.y]\nvmax = 1\n'
                    'amax = 1\n[parameters]\n"_hal[plasmac.cut-feed-rate]" = 3000.0\n'
                    '"_INI[Vars] TOOLCHANGE_X" = 10\n')
    m = load_machine(path)
    assert m.parameters == {"_hal[plasmac.cut-feed-rate]": 3000.0,
                            "_ini[vars]toolchange_x": 10.0}
    m2 = with_parameters(m, ["#<_HAL[plasmac.cut-feed-rate]>=1500", "_hal[other] = -2.5"])
    assert m2.parameters == {"_hal[plasmac.cut-feed-rate]": 1500.0,
                             "_ini[vars]toolchange_x": 10.0, "_hal[other]": -2.5}
    assert with_parameters(m, []) is m


@pytest.mark.parametrize("table,message", [
    ('"foo" = 1', "m.toml: parameters key 'foo' is not a LinuxCNC HAL or INI name "
                  "(\"_hal[NAME]\" or \"_ini[SECTION]NAME\")"),
    ('"_ini[vars]" = 1', "not a LinuxCNC HAL or INI name"),
    ('"_hal[x]" = "fast"', "m.toml: parameters._hal[x]: expected a number, got 'fast'"),
    ('"_hal[x]" = nan', "expected a number, got nan"),
])
def test_parameters_table_refusals(tmp_path, table, message):
    path = tmp_path / "m.toml"
    path.write_text(f"servo_period = 1e-3\n[axes.x]\nvmax = 1\namax = 1\n[axes.y]\nvmax = 1\n"
                    f"amax = 1\n[parameters]\n{table}\n")
    with pytest.raises(MachineError) as info:
        load_machine(path)
    assert message in str(info.value)


@pytest.mark.parametrize("pair,message", [
    ("_hal[x]", "--param _hal[x]: expected NAME=VALUE, VALUE a finite number"),
    ("_hal[x]=inf", "--param _hal[x]=inf: expected NAME=VALUE, VALUE a finite number"),
    ("x=1", "--param x=1: 'x' is not a LinuxCNC HAL or INI name (_hal[NAME] or "
            "_ini[SECTION]NAME)"),
])
def test_param_refusals(pair, message):
    from cncinterp.machine.config import with_parameters

    with pytest.raises(MachineError) as info:
        with_parameters(preset(), [pair])
    assert str(info.value) == message
