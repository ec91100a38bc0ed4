"""The Python API (cncinterp/api.py, cncinterp/__init__.py): the CLI's numbers as arrays."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import cncinterp
from cncinterp.cli import main
from cncinterp.machine.config import DEFAULT_PRESET, preset
from cncinterp.pipeline.runner import PlanOptions, load_machine

from .conftest import SAMPLES

CORNER = SAMPLES / "corner.nc"
STAR = SAMPLES / "star.nc"


def _cli_csv(tmp_path, *args):
    """Run ``cncinterp ARGS -o FILE --summary FILE``: (header, rows as floats, summary)."""
    out, summary = tmp_path / "out.csv", tmp_path / "summary.json"
    r = CliRunner().invoke(main, [*args, "-q", "-o", str(out), "--summary", str(summary)])
    assert r.exit_code == 0, r.output
    with open(out) as f:
        rows = [row for row in csv.reader(f) if not row[0].startswith("#")]
    data = np.array([[float(v) for v in row] for row in rows[1:]])
    return rows[0], data, json.loads(summary.read_text())


@pytest.fixture(scope="module")
def corner():
    return cncinterp.plan(CORNER)


def test_plan_is_the_cli_csv(tmp_path, corner):
    """Every column of plan's result is the double the CLI's CSV text parses to, and the
    summary is the CLI's --summary."""
    header, data, summary = _cli_csv(tmp_path, "plan", str(CORNER))
    assert corner.axes == ("x", "y", "z") and len(corner) == len(data)
    for j, name in enumerate(header):
        assert np.array_equal(corner.column(name), data[:, j]), name
    assert np.array_equal(corner.position[:, 1], data[:, header.index("y")])
    assert np.array_equal(corner.acceleration[:, 0], data[:, header.index("ax")])
    assert corner.line.dtype == np.int64
    assert corner.summary == summary
    assert np.array_equal(corner.machine.amax, preset(DEFAULT_PRESET).amax)


def test_plan_options_reach_the_planner(tmp_path):
    """A tolerance and a machine file give the CLI's figures with the same options."""
    header, data, summary = _cli_csv(tmp_path, "plan", str(CORNER), "--tolerance", "0.02",
                                     "--machine", str(SAMPLES / "table3.2.toml"))
    r = cncinterp.plan(CORNER, SAMPLES / "table3.2.toml", tolerance=0.02)
    assert r.axes == ("x", "y") and r.summary == summary
    assert np.array_equal(r.velocity[:, 1], data[:, header.index("vy")])
    assert r.summary["corners_rounded"] > 0


def test_blocks_text_and_lines_give_the_same_arrays():
    """plan_blocks yields the plan in several blocks whose arrays, end to end, are plan's;
    the program as a string (text=), as lines or planned in two processes gives the same."""
    whole = cncinterp.plan(STAR)
    blocks = cncinterp.plan_blocks(STAR)
    assert blocks.summary is None
    parts = list(blocks)
    assert len(parts) > 2 and max(len(p) for p in parts) < len(whole) / 2
    assert blocks.summary == whole.summary
    for name in ("t", "position", "increment", "velocity", "acceleration", "line"):
        assert np.array_equal(np.concatenate([getattr(p, name) for p in parts]),
                              getattr(whole, name)), name
    text = STAR.read_text()
    others = [cncinterp.plan(text=text), cncinterp.plan(text.splitlines(keepends=True))]
    if sys.platform.startswith("linux"):
        others.append(cncinterp.plan(STAR, processes=2))
    for other in others:
        assert np.array_equal(other.position, whole.position)
        assert other.summary["cycle_time_s"] == whole.summary["cycle_time_s"]


def test_blocks_stop_early():
    """Closing the iterator after one block stops the plan and closes the program file."""
    with cncinterp.plan_blocks(STAR) as blocks:
        first = next(blocks)
    assert len(first) > 0 and blocks.summary is None
    with pytest.raises(StopIteration):
        next(blocks)


def test_load_machine():
    """A path, a Machine, a preset name or nothing (the default preset)."""
    m = load_machine(SAMPLES / "table3.2.toml")
    assert m.axes == ("x", "y") and load_machine(m) is m
    assert load_machine(preset="router1k").servo_period == 1e-3
    assert load_machine().axes == preset(DEFAULT_PRESET).axes
    with pytest.raises(TypeError):
        load_machine(m, preset="router1k")
    assert cncinterp.plan(text="G1 X1 F600\n", preset="router1k").summary[
        "servo_period_s"] == 1e-3


def test_program_error_carries_its_line():
    with pytest.raises(cncinterp.GCodeError) as err:
        cncinterp.plan(text="G21 G90\nG1 X1 F600\nG1 X2 Q\n")
    assert err.value.line == 3 and err.value.message
    with pytest.raises(TypeError):
        cncinterp.plan()


@pytest.mark.parametrize("toml, key", [
    ('servo_period = 4e-5\n[axes.x]\nvmax = -1\namax = 5000\n[axes.y]\nvmax = 1\namax = 1\n',
     "axes.x.vmax"),
    (('servo_period = 4e-5\n[axes.x]\nvmax = 1\namax = 1\nspeed = 2\n[axes.y]\nvmax = 1\n'
      'amax = 1\n'), "axes.x.speed"),
    ('[axes.x]\nvmax = 1\namax = 1\n[axes.y]\nvmax = 1\namax = 1\n', "servo_period"),
    (('servo_period = 4e-5\n[axes.x]\nvmax = 1\namax = 1\n[axes.y]\nvmax = 1\namax = 1\n'
      '[plant.x]\ninertia = 0\n'), "plant.x.inertia"),
    (('servo_period = 4e-5\nhome = [0, "a"]\n[axes.x]\nvmax = 1\namax = 1\n[axes.y]\n'
      'vmax = 1\namax = 1\n'), "home[1]"),
])
def test_machine_error_carries_its_key(tmp_path, toml, key):
    path = tmp_path / "m.toml"
    path.write_text(toml)
    with pytest.raises(cncinterp.MachineError) as err:
        cncinterp.load_machine(path)
    assert err.value.key == key and str(err.value).startswith(f"{path}: ")
    assert key in err.value.message
    with pytest.raises(cncinterp.MachineError) as err:
        cncinterp.load_machine(preset="no-such-preset")
    assert err.value.key is None


def test_simulate_is_the_cli_errors_csv(tmp_path, corner):
    """simulate gives the errors CSV's numbers to its decimals (1e-7 mm, 1e-6 A), the same
    from a Trajectory as from the program, and the CLI's summary."""
    header, data, summary = _cli_csv(tmp_path, "simulate", str(CORNER), "--controller",
                                     "tff-csc-pid")
    s = cncinterp.simulate(CORNER, controller="tff-csc-pid")
    assert len(s) == len(data) and s.summary == summary
    mm, amp = 0.5e-7 + 1e-12, 0.5e-6 + 1e-12
    columns = {"t": s.t, "x_ref": s.reference[:, 0], "y_ref": s.reference[:, 1],
               "x": s.position[:, 0], "y": s.position[:, 1], "e_x": s.error[:, 0],
               "e_y": s.error[:, 1], "e_contour": s.contour_error,
               "e_tangential": s.tangential_error, "i_x": s.current[:, 0],
               "i_y": s.current[:, 1], "saturation": s.saturation}
    for name, values in columns.items():
        tol = amp if name.startswith("i_") else 0 if name == "saturation" else mm
        assert np.max(np.abs(values - data[:, header.index(name)])) <= tol, name
    again = cncinterp.simulate(corner, controller="tff-csc-pid")
    assert np.array_equal(again.contour_error, s.contour_error)
    assert again.summary["plan"] == s.summary["plan"]
    with pytest.raises(KeyError):
        cncinterp.simulate(corner, controller="no-such-controller")


def test_import_is_lazy():
    """``import cncinterp`` loads none of the pipeline (nor numpy); names come on first use,
    and cncinterp.simulate stays the API's function once the servo package is imported."""
    code = ("import sys, cncinterp; assert not [m for m in sys.modules if m.startswith("
            "('numpy', 'cncinterp.'))], sorted(sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True)
    import cncinterp.servo

    from cncinterp.api import simulate

    assert cncinterp.simulate is simulate
    assert not hasattr(cncinterp, "no_such_name")
    assert set(cncinterp.__all__) <= set(dir(cncinterp))
    assert PlanOptions().keywords()["feed_override"] == 1.0
