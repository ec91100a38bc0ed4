import json
import os
import select
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from cncinterp.cli import main

from .conftest import SAMPLES


def test_plan_sample_to_file_with_summary(tmp_path):
    out, summ = tmp_path / "t.csv", tmp_path / "s.json"
    r = CliRunner().invoke(main, ["plan", str(SAMPLES / "corner.nc"), "-o", str(out),
                                  "--summary", str(summ)])
    assert r.exit_code == 0, r.output
    header = out.read_text().splitlines()[0]
    assert header == "t,x,y,z,dx,dy,dz,vx,vy,vz,ax,ay,az,line"     # default machine: XYZ
    s = json.loads(summ.read_text())
    assert s["end_mm"] == [2.5, 2.5, 0.0] and s["samples"] > 2000
    assert s["acceleration_fraction_of_limit"]["x"] <= 1.0
    assert "cycle time" in r.stderr


def test_plan_stdin_to_stdout():
    r = CliRunner().invoke(main, ["plan", "-", "-q"], input="G1 X1 F600\nM2\n")
    assert r.exit_code == 0
    rows = r.stdout.splitlines()
    assert rows[0].startswith("t,x,y") and rows[-1].split(",")[1] == "1"


def test_bad_program_one_line_exit_2_no_file(tmp_path):
    prog = tmp_path / "bad.nc"
    prog.write_text("G1 X1 F600\nG1 G2 X2\n")
    out = tmp_path / "t.csv"
    r = CliRunner().invoke(main, ["plan", str(prog), "-o", str(out)])
    assert r.exit_code == 2
    assert r.stderr.strip() == f"{prog}:2: two motion codes on one line (G1 and G2)"
    assert not out.exists() and list(tmp_path.iterdir()) == [prog]


def test_machine_file_errors_name_the_key(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text("servo_period = 1e-3\n[axes.x]\nvmax = 1\n[axes.y]\nvmax=1\namax=1\n")
    r = CliRunner().invoke(main, ["plan", str(SAMPLES / "corner.nc"), "--machine", str(m)])
    assert r.exit_code == 2 and "axes.x.amax" in r.stderr


def test_presets_by_name(tmp_path):
    r = CliRunner().invoke(main, ["plan", str(SAMPLES / "teardrop.nc"), "--preset",
                                  "table4.1", "-o", str(tmp_path / "t.csv"), "-q"])
    assert r.exit_code == 0
    data = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    assert np.abs(data[:, 7:9]).max() <= 3680 * (1 + 1e-3)


def test_first_rows_arrive_before_the_program_ends():
    """A program on stdin produces rows on stdout while it is still arriving."""
    proc = subprocess.Popen([sys.executable, "-m", "cncinterp.cli", "plan", "-", "-q"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**os.environ})
    lines = ["G21 G90 G1 F6000"] + [f"X{(i % 2) * 20} Y{i * 0.5:.1f}" for i in range(1, 400)]
    proc.stdin.write(("\n".join(lines) + "\n").encode())
    proc.stdin.flush()
    ready, _, _ = select.select([proc.stdout], [], [], 120.0)
    got = proc.stdout.read1(4096) if ready else b""
    still_open = proc.poll() is None
    proc.stdin.write(b"M2\n")
    proc.stdin.close()
    rest = proc.stdout.read()
    proc.wait(timeout=120)
    assert got.startswith(b"t,x,y"), proc.stderr.read()
    assert still_open
    assert proc.returncode == 0 and rest


# -- bad input, output paths and signals (issue 8) ---------------------------------------------

def _run(args, **kw):
    return CliRunner().invoke(main, args, **kw)


def test_unwritable_outputs_are_refused_before_any_work(tmp_path):
    prog = str(SAMPLES / "corner.nc")
    out = tmp_path / "t.csv"
    cases = [["plan", prog, "-o", str(tmp_path / "nodir" / "x.csv")],
             ["plan", prog, "-o", str(out), "--summary", str(tmp_path / "nodir" / "s.json")],
             ["plot", prog, "-o", str(tmp_path / "nodir" / "x.png")],
             ["simulate", prog, "--controller", "csc-sf", "-o",
              str(tmp_path / "nodir" / "e.csv")],
             ["plan", prog, "-o", str(tmp_path)]]
    for args in cases:
        r = _run(args)
        assert r.exit_code == 2, (args, r.output)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert not out.exists()


def test_full_device_is_one_line():
    if not os.path.exists("/dev/full"):
        return
    r = _run(["plan", str(SAMPLES / "corner.nc"), "-o", "/dev/full", "-q"])
    assert r.exit_code == 2
    assert r.stderr.strip() == "/dev/full: No space left on device"


def test_dev_stdout_into_a_pipe():
    proc = subprocess.run([sys.executable, "-m", "cncinterp.cli", "plan", "-", "-q", "-o",
                           "/dev/stdout"], input=b"G1 X1 F600\nM2\n", capture_output=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(b"t,x,y")


def test_bad_option_values_are_one_line(tmp_path):
    prog = str(SAMPLES / "corner.nc")
    for value in ("nan", "inf", "-1", "abc"):
        r = _run(["plan", prog, "--tolerance", value])
        assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    for args in (["plan", str(tmp_path)], ["plan", prog, "--machine", str(tmp_path)]):
        r = _run(args)
        assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_summary_to_stdout_ends_with_a_newline(tmp_path):
    r = _run(["plan", str(SAMPLES / "corner.nc"), "-o", str(tmp_path / "t.csv"), "-q",
              "--summary", "-"])
    assert r.exit_code == 0 and r.stdout.endswith("}\n")
    assert json.loads(r.stdout)["samples"] > 2000
    r = _run(["plan", str(SAMPLES / "corner.nc"), "--summary", "-"])
    assert r.exit_code == 2


def test_help_short_option():
    r = _run(["plan", "-h"])
    assert r.exit_code == 0 and "Usage" in r.output


def test_program_without_motion_writes_one_row_and_warns(tmp_path):
    prog = tmp_path / "empty.nc"
    prog.write_text("(only a comment)\n")
    out = tmp_path / "t.csv"
    r = _run(["plan", str(prog), "-o", str(out), "-q"])
    assert r.exit_code == 0
    assert r.stderr.strip() == f"{prog}: warning: the program has no motion: the trajectory " \
                               f"is one row at the start"
    assert len([r for r in out.read_text().splitlines() if not r.startswith("#")]) == 2


def test_exact_ignores_g64_p_and_feed_override_scales_the_feed(tmp_path):
    prog = tmp_path / "p.nc"
    prog.write_text("G64 P0.1\nG1 X2 F600\nY2\nX0\nM2\n")
    times = {}
    for name, extra in (("g64", []), ("exact", ["--exact"]), ("half", ["--feed-override", "50"]),
                        ("fast", ["--feed-override", "150"])):
        summ = tmp_path / f"{name}.json"
        r = _run(["plan", str(prog), "-o", str(tmp_path / "t.csv"), "-q", "--summary",
                  str(summ)] + extra)
        assert r.exit_code == 0, r.output
        times[name] = json.loads(summ.read_text())
    assert times["g64"]["corners_rounded"] == 2 and times["exact"]["corners_rounded"] == 0
    assert times["exact"]["cycle_time_s"] > times["g64"]["cycle_time_s"]
    assert times["half"]["max_path_speed_mm_s"] <= 5.0 * (1 + 1e-6)
    assert times["fast"]["max_path_speed_mm_s"] <= 15.0 * (1 + 1e-6)
    assert times["fast"]["max_path_speed_mm_s"] > 10.0
    for value in ("0", "-5", "nan", "2000"):
        r = _run(["plan", str(prog), "--feed-override", value])
        assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1


def test_time_only_prints_and_writes_the_summary_without_samples(tmp_path):
    prog = SAMPLES / "thesis_corners.nc"
    full, fast = tmp_path / "full.json", tmp_path / "fast.json"
    r_full = CliRunner().invoke(main, ["plan", str(prog), "-o", str(tmp_path / "t.csv"),
                                       "--summary", str(full)])
    r_fast = CliRunner().invoke(main, ["plan", str(prog), "--time-only", "--summary", str(fast)])
    assert r_full.exit_code == 0 and r_fast.exit_code == 0, r_fast.output
    assert r_fast.stdout == ""                               # no samples
    a, b = json.loads(full.read_text()), json.loads(fast.read_text())
    assert b["time_only"] is True and "time_only" not in a
    assert (b["cycle_time_s"], b["samples"]) == (a["cycle_time_s"], a["samples"])
    first = r_full.stderr.splitlines()[0]
    assert first.startswith("cycle time") and r_fast.stderr.splitlines()[0] == first
    r = CliRunner().invoke(main, ["plan", str(prog), "--time-only", "--summary", "-", "-q"])
    assert r.exit_code == 0 and json.loads(r.stdout)["samples"] == a["samples"]


def test_time_only_with_an_output_is_one_line_exit_2(tmp_path):
    for target in (str(tmp_path / "t.csv"), "-"):
        r = CliRunner().invoke(main, ["plan", str(SAMPLES / "corner.nc"), "--time-only", "-o",
                                      target])
        assert r.exit_code == 2
        assert r.stderr == "--time-only writes no trajectory: leave out -o\n"
    assert list(tmp_path.iterdir()) == []


def test_the_printed_summary_gives_the_band_and_the_path_deviation(tmp_path):
    prog = tmp_path / "zz.nc"
    moves = [f"G1 X{0.1732 * k:.4f} Y{0.1 * (k % 2):.4f}" for k in range(1, 41)]
    prog.write_text("G21 G90 G17\n" + moves[0] + " F6000\n" + "\n".join(moves[1:]) + "\nM2\n")
    summ = tmp_path / "s.json"
    r = _run(["plan", str(prog), "--preset", "router1k", "--tolerance", "0.1", "-o",
              str(tmp_path / "t.csv"), "--summary", str(summ)])
    assert r.exit_code == 0, r.output
    s = json.loads(summ.read_text())
    assert s["band_vertices_moved"] > 30
    dev = s["path_deviation_mm"]
    assert 0.04 < dev["used"] <= dev["allowed"] == 0.1
    line = next(x for x in r.output.splitlines() if x.startswith("band "))
    assert f"{s['band_vertices_moved']} vertices moved" in line
    assert f"path within {1000 * dev['used']:.1f} um of 100.0 um" in line


# -- --param and --tool-table (issue 23) ------------------------------------------------------

_PLASMA = "G21 G90\nF#<_hal[plasmac.cut-feed-rate]>\nG1 X#<_ini[vars]x> Y1\nM2\n"
_MACHINE = ('servo_period = 1e-3\n[axes.x]\nvmax = 100\namax = 1000\n[axes.y]\nvmax = 100\n'
            'amax = 1000\n[parameters]\n"_hal[plasmac.cut-feed-rate]" = 600.0\n'
            '"_ini[vars]x" = 2\n[tools.4]\nlength = 1\ndiameter = 9\n')


def test_param_wins_over_the_machine_file_and_a_missing_one_is_one_line(tmp_path):
    prog, machine = tmp_path / "p.ngc", tmp_path / "m.toml"
    prog.write_text(_PLASMA)
    machine.write_text(_MACHINE)
    summaries = []
    for extra in ([], ["--param", "#<_HAL[plasmac.cut-feed-rate]>=60", "--param",
                       "_ini[vars]x=4"]):
        out = tmp_path / "s.json"
        r = _run(["plan", str(prog), "--machine", str(machine), "-o", str(tmp_path / "t.csv"),
                  "--summary", str(out), "-q", *extra])
        assert r.exit_code == 0, r.output
        summaries.append(json.loads(out.read_text()))
    assert summaries[0]["end_mm"][0] == 2 and summaries[1]["end_mm"][0] == 4
    assert summaries[1]["cycle_time_s"] > 10 * summaries[0]["cycle_time_s"]   # F60 vs F600
    r = _run(["plan", str(prog), "-o", str(tmp_path / "u.csv")])
    assert r.exit_code == 2 and not (tmp_path / "u.csv").exists()
    assert r.output == (f"{prog}:2: Named parameter #<_hal[plasmac.cut-feed-rate]> not "
                        f"defined: give it in the machine file's [parameters] table "
                        f"(\"_hal[plasmac.cut-feed-rate]\" = VALUE) or with --param "
                        f"'_hal[plasmac.cut-feed-rate]=VALUE'\n")
    r = _run(["plan", str(prog), "--param", "cut=1"])
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "--param cut=1" in r.output


def test_tool_table_feeds_g41_d_and_wins_with_a_note(tmp_path):
    prog, machine, table = tmp_path / "p.ngc", tmp_path / "m.toml", tmp_path / "t.tbl"
    prog.write_text("G21 G90 F600\nG0 X-5 Y-5\nG41 D4 G1 X0 Y0\nG1 X10\nG40 G1 X20 Y10\nM2\n")
    machine.write_text(_MACHINE)
    table.write_text("T4 P4 Z2 D2 ; 2 mm\n")
    out = tmp_path / "s.json"
    r = _run(["plan", str(prog), "--machine", str(machine), "--tool-table", str(table),
              "-o", str(tmp_path / "t.csv"), "--summary", str(out)])
    assert r.exit_code == 0, r.output
    note = f"--tool-table {table}: tool 4 replaces the machine file's entry"
    assert f"{prog}: warning: {note}\n" in r.output
    assert note in json.loads(out.read_text())["warnings"]
    rows = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=2)
    assert np.abs(rows[:, 2] - 1.0).min() < 1e-6          # the X10 leg 1 mm (D2/2) left of Y0
    assert np.abs(rows[:, 2] - 4.5).min() > 1e-3          # not the machine file's D9
    table.write_text("T4 P4 Z2 D2\nT5 Zq\n")
    r = _run(["plan", str(prog), "--tool-table", str(table), "-o", str(tmp_path / "v.csv")])
    assert r.exit_code == 2 and not (tmp_path / "v.csv").exists()
    assert r.output == f"{table}:2: word 'Zq': 'q' is not a number\n"


_HUGE, _TINY = "1" + "0" * 300, "0." + "0" * 299 + "1"      # G-code has no exponents


@pytest.mark.parametrize("program, line, needle, extra", [
    (f"G1 X1 F{_TINY}", 1, "feed F1e-300 (1e-300 mm/min) is below the least feed of 0.001 "
                           "mm/min", []),
    (f"G20 G1 X1 F{_TINY}", 1, "(2.54e-299 mm/min) is below the least feed", []),
    (f"G95 S{_TINY} F1 G1 X1", 1, "feed F1 at S1e-300 (1e-300 mm/min) is below", []),
    (f"G93 G1 X1 F{_TINY}", 1, "F1e-300 (inverse time): a feed of 1e-300 mm/min is below", []),
    ("G1 X1000 F0.001", 1, "this 1000 mm move would take 6e+07 s at 0.001 mm/min, beyond the "
                           "sanity bound of 1e+06 s per move", []),
    ("G1 X1 F100", 1, "at a feed override of 1e-13 %, a feed of 1e-13 mm/min is below",
     ["--feed-override", "0.0000000000001"]),
    ("G1 F100\nG2 X1 Y0 I0.5 P1000000000000", 2, "P1e+12 (turns) is beyond the sanity bound "
                                                 "of 1e+06 turns", []),
    (f"G1 F100\nG2 X1 Y0 I0.5 P{_HUGE}", 2, "P1e+300 (turns) is beyond", []),
    (f"G0 X1 Y0\nG5.2 L3 X1 Y1 P{_HUGE} F60\nX0 Y1 P1\nG5.3", 2,
     "NURBS weights P1e+300 and P1 differ by more than the factor of 100", []),
    (f"G0 X1 Y0\nG5.2 L3 X1 Y1 P1 F60\nX0 Y1 P{_TINY}\nX0 Y2\nG5.3", 3,
     "NURBS weights P1e-300 and P1 differ", []),
    (f"G1 F100 X1\nG5 I1 J0 P{_HUGE} Q0 X2 Y0", 2, "word P1e+300 is beyond the sanity bound "
                                                  "of 1e+06 mm", []),
    (f"G64 P{_HUGE}\nG1 X1 F100", 1, "word P1e+300 is beyond the sanity bound", []),
    (f"G64 P1 Q{_HUGE}\nG1 X1 F100", 1, "word Q1e+300 is beyond the sanity bound", []),
    (f"G1 X0 Y0 F100\nG82 X1 Y1 Z-1 R1 P{_HUGE}", 2, "dwell P1e+300 is beyond the sanity "
                                                     "bound of 1e+06 s", []),
    (f"G1 X0 Y0 F100\nG83 X1 Y1 Z-1 R1 Q{_TINY}", 2, "G83 would make 6e+300 moves (L1 holes "
                                                     "of 2e+300 pecks of Q1e-300), beyond the "
                                                     "bound of 100000 moves per block", []),
    ("G91 G1 X0 Y0 F100\nG81 X1 Y1 Z-1 R1 L1000000000000", 2,
     "G81 would make 4e+12 moves (L1e+12 holes)", []),
    (f"G10 L20 P{_HUGE} X1", 1, "G10 L20 P1e+300: P must be 0 (current) to 9", []),
])
@pytest.mark.parametrize("tolerance", ["0", "0.01"])
def test_words_of_unbounded_magnitude_are_one_line_exit_2(tmp_path, program, line, needle,
                                                          extra, tolerance):
    """Feeds near 1e-300, arcs of 1e12 turns, NURBS weights of 1e300, and their siblings are
    refused with their line and bound (they gave tracebacks or planned for ever)."""
    prog, out = tmp_path / "p.nc", tmp_path / "t.csv"
    prog.write_text(program + "\nM2\n")
    r = CliRunner().invoke(main, ["plan", str(prog), "-o", str(out), "--tolerance", tolerance,
                                  *extra])
    assert r.exit_code == 2, r.output
    message = r.stderr.strip()
    assert message.startswith(f"{prog}:{line}: ") and needle in message, message
    assert "\n" not in message and not out.exists()
