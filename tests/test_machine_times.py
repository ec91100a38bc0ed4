"""The machine file's [times]: rests for M6, M3/M4, M5, M0/M1 (machine/times.py)."""

import io

import numpy as np
import pytest
from click.testing import CliRunner

from cncinterp.cli import main
from cncinterp.machine.config import MachineError, machine_from_dict
from cncinterp.machine.times import describe
from cncinterp.pipeline.planner import plan_program

from .conftest import lines_of, run_plan

PROGRAM = "G21 G90\nT1 M6\nS1000 M3\nG1 X10 F3000\nM0\nM5\nT2 M6\nM3\nG1 Y10\nM4\nM5\nM30\n"


def machine(times=None):
    data = {"servo_period": 1e-3, "axes": {"x": {"vmax": 100.0, "amax": 1000.0},
                                           "y": {"vmax": 100.0, "amax": 1000.0}}}
    if times is not None:
        data["times"] = times
    return machine_from_dict(data, source="m.toml")


def csv_bytes(text, m):
    buf = io.BytesIO()
    summary = plan_program(lines_of(text), m, buf)
    return summary, buf.getvalue()


def test_times_table_is_read_and_checked():
    assert machine().times is None
    assert machine({"tool_change": 8, "pause": 0}).times == {"tool_change": 8.0, "pause": 0.0}
    with pytest.raises(MachineError, match=r"m.toml: unknown key 'times.tool_chnage'"):
        machine({"tool_chnage": 8})
    with pytest.raises(MachineError, match="times.pause: expected a non-negative number"):
        machine({"pause": -1})
    with pytest.raises(MachineError, match="times must be a table"):
        machine(3.0)


def test_without_times_or_with_zero_times_the_trajectory_is_the_same():
    plain, csv_plain = csv_bytes(PROGRAM, machine())
    zeros, csv_zeros = csv_bytes(PROGRAM, machine(dict.fromkeys(
        ("tool_change", "spindle_start", "spindle_stop", "pause"), 0.0)))
    assert csv_plain == csv_zeros
    assert "outside_motion" not in plain
    kinds = zeros["outside_motion"]["kinds"]
    assert {k: v["count"] for k, v in kinds.items()} == {
        "tool_change": 2, "spindle_start": 2, "spindle_stop": 2, "pause": 1}


def test_each_kind_adds_its_rest_at_the_position_and_counts_as_a_stop():
    times = {"tool_change": 5.0, "spindle_start": 2.0, "spindle_stop": 1.0, "pause": 3.0}
    plain, _ = run_plan(PROGRAM, machine())
    s, cols = run_plan(PROGRAM, machine(times))
    added = 2 * 5.0 + 2 * 2.0 + 2 * 1.0 + 3.0     # M3 -> M4 is no start, M5 after M5 no stop
    assert s["outside_motion"]["time_s"] == pytest.approx(added)
    assert s["cycle_time_s"] == pytest.approx(plain["cycle_time_s"] + added, abs=2e-3)
    split = s["time_lost"]
    assert split["stops_dwells_s"] == pytest.approx(
        plain["time_lost"]["stops_dwells_s"] + added, abs=2e-3)
    # the machine waits at X10 (M0, M5, M6, M3: 3 + 1 + 5 + 2 s) and at the start (M6, M3)
    x, y = cols["x"], cols["y"]
    at_corner = np.sum((np.abs(x - 10) < 1e-9) & (np.abs(y) < 1e-9)) * 1e-3
    at_start = np.sum((np.abs(x) < 1e-9) & (np.abs(y) < 1e-9)) * 1e-3
    assert at_corner == pytest.approx(11.0, abs=0.01)
    assert at_start == pytest.approx(7.0, abs=0.01)


def test_untimed_pauses_are_counted_and_said_to_be_untimed():
    s, _ = run_plan("G1 X5 F600\nM1\nG1 X6\nM0\nM2\n", machine({"tool_change": 4.0}))
    om = s["outside_motion"]
    assert om["kinds"]["pause"] == {"count": 2, "each_s": None, "time_s": 0.0}
    assert om["untimed"] == ["pause"]
    assert describe(om) == ["outside motion 0.000 s: 2 pauses (not timed: no times.pause)"]


def _files(tmp_path, times: str):
    """A 1 kHz XY machine file with the ``[times]`` lines ``times``, and PROGRAM's file."""
    m = tmp_path / "m.toml"
    m.write_text("servo_period = 0.001\n[axes.x]\nvmax = 100.0\namax = 1000.0\n[axes.y]\n"
                 f"vmax = 100.0\namax = 1000.0\n[times]\n{times}")
    prog = tmp_path / "p.nc"
    prog.write_text(PROGRAM)
    return m, prog


def test_time_only_plan_and_cli_summary(tmp_path):
    m, prog = _files(tmp_path, "tool_change = 5.0\nspindle_start = 2\n")
    r = CliRunner().invoke(main, ["plan", str(prog), "--machine", str(m), "--time-only"])
    assert r.exit_code == 0, r.output
    assert ("outside motion 14.000 s: 2 tool changes 10.000 s, 2 spindle starts 4.000 s, "
            "2 spindle stops (not timed: no times.spindle_stop), 1 pause (not timed: no "
            "times.pause)") in r.output
    full, _ = run_plan(PROGRAM, machine({"tool_change": 5.0, "spindle_start": 2.0}))
    assert f"cycle time    {full['cycle_time_s']:.6f} s" in r.output
    m.write_text(m.read_text() + "coffee = 1\n")
    r = CliRunner().invoke(main, ["plan", str(prog), "--machine", str(m), "--time-only"])
    assert r.exit_code == 2 and r.output.strip() == f"{m}: unknown key 'times.coffee'"


def test_report_lists_the_time_by_kind(tmp_path):
    m, prog = _files(tmp_path, "tool_change = 5.0\n")
    out = tmp_path / "r.html"
    r = CliRunner().invoke(main, ["report", str(prog), "--machine", str(m), "-o", str(out),
                                  "-q"])
    assert r.exit_code == 0, r.output
    page = out.read_text()
    assert "<h2>Time outside motion</h2>" in page
    assert "<td>tool changes</td><td>2</td><td>5</td><td>10.000</td>" in page
    assert "<td>pauses</td><td>1</td><td>not timed</td>" in page
