import json
import os
import select
import subprocess
import sys

import numpy as np
from click.testing import CliRunner

from cncinterp.cli import main

from .conftest import SAMPLES


def test_plan_sample_to_file_with_summary(tmp_path):
    out, summ = tmp_path / "t.csv", tmp_path / "s.json"
    r = CliRunner().invoke(main, ["plan", str(SAMPLES / "corner.nc"), "-o", str(out),
                                  "--summary", str(summ)])
    assert r.exit_code == 0, r.output
    header = out.read_text().splitlines()[0]
    assert header == "t,x,y,dx,dy,vx,vy,ax,ay,line"
    s = json.loads(summ.read_text())
    assert s["end_mm"] == [2.5, 2.5] and s["samples"] > 2000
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
