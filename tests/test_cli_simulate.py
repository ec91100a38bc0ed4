"""The simulate and plot commands: inputs, pipeline, errors, figures."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from cncinterp.cli import main
from cncinterp.output import ERROR_COLUMNS

from .conftest import SAMPLES

CIRCLE = str(SAMPLES / "thesis_circle.nc")


def _invoke(args, **kw):
    return CliRunner().invoke(main, args, **kw)


def test_simulate_program_writes_errors_and_summary(tmp_path):
    out, summ = tmp_path / "e.csv", tmp_path / "s.json"
    r = _invoke(["simulate", CIRCLE, "--preset", "table3.2", "--controller", "tff-csc-pid",
                 "-o", str(out), "--summary", str(summ)])
    assert r.exit_code == 0, r.output
    lines = out.read_text().splitlines()
    assert tuple(lines[0].split(",")) == ERROR_COLUMNS
    s = json.loads(summ.read_text())
    assert s["controller"] == "tff-csc-pid" and s["input"] == "G-code"
    assert s["samples"] == len(lines) - 1
    assert 0 < s["max_contour_error_mm"] < 0.05
    assert s["plan"]["cycle_time_s"] > 0.4
    assert "contour error" in r.stderr and "peak current" in r.stderr


def test_trajectory_csv_and_pipeline_give_the_program_result(tmp_path):
    traj, e1, e2 = tmp_path / "t.csv", tmp_path / "e1.csv", tmp_path / "e2.csv"
    assert _invoke(["plan", CIRCLE, "--preset", "table3.2", "-o", str(traj), "-q"]).exit_code == 0
    r = _invoke(["simulate", str(traj), "--preset", "table3.2", "--controller", "csc-pid",
                 "-o", str(e1), "-q"])
    assert r.exit_code == 0, r.output
    r = _invoke(["simulate", CIRCLE, "--preset", "table3.2", "--controller", "csc-pid",
                 "-o", str(e2), "-q"])
    assert e1.read_bytes() == e2.read_bytes()
    # the shell pipeline of README, through real processes
    cmd = (f"{sys.executable} -m cncinterp.cli plan {CIRCLE} --preset table3.2 -q | "
           f"{sys.executable} -m cncinterp.cli simulate - --preset table3.2 "
           f"--controller csc-pid -q")
    piped = subprocess.run(cmd, shell=True, capture_output=True, check=True).stdout
    assert piped == e1.read_bytes()


def test_unknown_controller_is_one_line_listing_the_valid_ones(tmp_path):
    out = tmp_path / "e.csv"
    r = _invoke(["simulate", CIRCLE, "--controller", "pid", "-o", str(out)])
    assert r.exit_code == 2
    assert len(r.stderr.strip().splitlines()) == 1
    assert "tff-csc-pid" in r.stderr and "zpetc-csc-sf" in r.stderr
    assert not out.exists()


def test_bad_program_and_bad_csv_name_the_line(tmp_path):
    prog = tmp_path / "bad.nc"
    prog.write_text("G1 X1 F600\nG1 X2 Q\n")
    out = tmp_path / "e.csv"
    r = _invoke(["simulate", str(prog), "--controller", "csc-sf", "-o", str(out)])
    assert r.exit_code == 2 and r.stderr.startswith(f"{prog}:2:")
    assert not out.exists() and not list(tmp_path.glob(".e.csv*"))
    csv = tmp_path / "t.csv"
    csv.write_text("t,x,y,dx,dy,vx,vy,ax,ay,line\n0,0,0,0,0,0,0,0,0,1\n"
                   "0.00004,0.1,0,0,0,0,0,0,0,1\n0.00008,abc,0,0,0,0,0,0,0,1\n")
    r = _invoke(["simulate", str(csv), "--controller", "csc-sf", "-o", str(out)])
    assert r.exit_code == 2 and r.stderr.startswith(f"{csv}:4:"), r.stderr
    assert not out.exists()
    csv.write_text("t,x,y,dx,dy,vx,vy,ax,ay,line\n0,0,0,0,0,0,0,0,0,1\n"
                   "0.00004,0.1,0,0,0,0,0,0,0,1,7\n")
    r = _invoke(["simulate", str(csv), "--controller", "csc-sf", "-o", str(out)])
    assert r.exit_code == 2 and r.stderr.strip() == f"{csv}:3: expected 10 fields, got 11"


def test_csv_planned_for_another_servo_period_is_refused(tmp_path):
    csv = tmp_path / "t.csv"
    csv.write_text("t,x,y,dx,dy,vx,vy,ax,ay,line\n0,0,0,0,0,0,0,0,0,1\n"
                   "0.0001,0,0,0,0,0,0,0,0,1\n")
    r = _invoke(["simulate", str(csv), "--controller", "csc-sf"])
    assert r.exit_code == 2 and "servo period" in r.stderr and f"{csv}:3:" in r.stderr


def test_plant_key_errors_name_the_key(tmp_path):
    machine = tmp_path / "m.toml"
    machine.write_text('servo_period = 4e-5\n[axes.x]\nvmax = 100.0\namax = 1000.0\n'
                       '[axes.y]\nvmax = 100.0\namax = 1000.0\n[plant.x]\nfriction = 0.1\n')
    r = _invoke(["simulate", CIRCLE, "--machine", str(machine), "--controller", "csc-sf"])
    assert r.exit_code == 2 and "plant.x.friction" in r.stderr


def test_sample_machine_with_plant_and_tolerance(tmp_path):
    out, summ = tmp_path / "e.csv", tmp_path / "s.json"
    exact = None
    for tol in ("0", "0.1"):
        r = _invoke(["simulate", str(SAMPLES / "corner.nc"), "--machine",
                     str(SAMPLES / "table3.2.toml"), "--controller", "tff-csc-pid",
                     "--tolerance", tol, "-o", str(out), "--summary", str(summ), "-q"])
        assert r.exit_code == 0, r.output
        s = json.loads(summ.read_text())
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        assert data.shape == (s["samples"], len(ERROR_COLUMNS))
        if exact is None:
            exact = s
            assert s["plan"]["corners_rounded"] == 0
        else:   # the rounded corner is planned, then simulated: a shorter cycle
            assert s["plan"]["corners_rounded"] == 1
            assert s["plan"]["cycle_time_s"] < exact["plan"]["cycle_time_s"]


def test_plot_trajectory_errors_and_overlay(tmp_path):
    traj = tmp_path / "t.csv"
    _invoke(["plan", CIRCLE, "--preset", "table3.2", "-o", str(traj), "-q"])
    errs = []
    for c in ("csc-sf", "tff-csc-pid"):
        errs.append(tmp_path / f"{c}.csv")
        _invoke(["simulate", str(traj), "--preset", "table3.2", "--controller", c, "-o",
                 str(errs[-1]), "-q"])
    for files, name in (([traj], "t.png"), ([errs[0]], "e.png"), (errs, "both.svg")):
        r = _invoke(["plot", *map(str, files), "-o", str(tmp_path / name), "--preset",
                     "table3.2"])
        assert r.exit_code == 0, r.output
        assert (tmp_path / name).stat().st_size > 10000
    svg = (tmp_path / "both.svg").read_text()
    assert "csc-sf" in svg and "tff-csc-pid" in svg and "magnified" in svg
    r = _invoke(["plot", str(traj), str(errs[0]), "-o", str(tmp_path / "mixed.png")])
    assert r.exit_code == 2 and not (tmp_path / "mixed.png").exists()


def test_header_only_csv_and_motionless_program(tmp_path):
    csv = tmp_path / "t.csv"
    csv.write_text("t,x,y,dx,dy,vx,vy,ax,ay,line\n")
    r = _invoke(["simulate", str(csv), "--controller", "csc-sf"])
    assert r.exit_code == 2 and r.stderr.strip() == f"{csv}:2: no rows after the header"
    r = _invoke(["simulate", "-", "--controller", "csc-pid", "-q", "--settle", "0.01"],
                input="G21\nM2\n")
    assert r.exit_code == 0, r.output
    data = np.loadtxt(r.stdout.splitlines()[1:], delimiter=",")
    assert len(data) == 1 + 250 and not data[:, 1:].any()


def test_three_axis_machine_simulates_x_and_y(tmp_path):
    summ = tmp_path / "s.json"
    r = _invoke(["simulate", "-", "--machine", str(SAMPLES / "mill3.toml"), "--controller",
                 "tff-csc-pid", "-q", "--summary", str(summ)],
                input="G1 X1 Y1 Z-1 F600\nM2\n")
    assert r.exit_code == 0, r.output
    s = json.loads(summ.read_text())
    assert s["simulated_axes"] == ["x", "y"] and s["plan"]["end_mm"] == [1.0, 1.0, -1.0]
    assert tuple(r.stdout.splitlines()[0].split(",")) == ERROR_COLUMNS


def test_period_is_checked_across_read_blocks(tmp_path, monkeypatch):
    import cncinterp.output.reader as output
    monkeypatch.setattr(output, "READ_BLOCK", 2)
    csv = tmp_path / "t.csv"
    csv.write_text("t,x,y,dx,dy,vx,vy,ax,ay,line\n0,0,0,0,0,0,0,0,0,1\n"
                   "0.00004,0,0,0,0,0,0,0,0,1\n0.0004,0,0,0,0,0,0,0,0,1\n")
    r = _invoke(["simulate", str(csv), "--controller", "csc-sf"])
    assert r.exit_code == 2 and r.stderr.startswith(f"{csv}:4:"), r.stderr


def test_coarsely_rounded_trajectory_csv_is_refused_with_its_line(tmp_path):
    """Issue 8.16: a CSV rounded to 6 decimals (lccc-sf 95.7 -> 290 um, and 4 decimals took
    tff-csc-pid from 12 um to 6.4 mm) is refused, not simulated."""
    traj, coarse = tmp_path / "t.csv", tmp_path / "c.csv"
    assert _invoke(["plan", CIRCLE, "--preset", "table3.2", "-o", str(traj), "-q"]).exit_code == 0
    lines = traj.read_text().splitlines()
    rows = [lines[0]]
    for row in lines[1:]:
        f = row.split(",")
        if not row.startswith("#"):
            f[1:3] = [f"{float(v):.6f}" for v in f[1:3]]
        rows.append(",".join(f))
    coarse.write_text("\n".join(rows) + "\n")
    moved = next(i for i, r in enumerate(rows[2:], 3) if r.split(",")[1:3] != ["0.000000"] * 2)
    r = _invoke(["simulate", str(coarse), "--preset", "table3.2", "--controller", "lccc-sf"])
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    assert r.stderr.startswith(f"{coarse}:{moved}: positions are rounded to 1e-06 mm"), r.stderr
    r = _invoke(["simulate", str(traj), "--preset", "table3.2", "--controller", "lccc-sf",
                 "-o", str(tmp_path / "e.csv"), "-q"])
    assert r.exit_code == 0, r.output


def test_unknown_controller_and_plant_error_are_told_apart(tmp_path):
    """Issue 9.4: --controller is a choice, so a bad name and a bad [plant] key each give
    their own one line (they once shared one ``except KeyError``)."""
    machine = tmp_path / "m.toml"
    machine.write_text('servo_period = 4e-5\n[axes.x]\nvmax = 100.0\namax = 1000.0\n'
                       '[axes.y]\nvmax = 100.0\namax = 1000.0\n[plant.y]\nencoder_lines = 1.5\n')
    r = _invoke(["simulate", CIRCLE, "--machine", str(machine), "--controller", "csc-sf"])
    assert r.exit_code == 2 and "plant.y.encoder_lines" in r.stderr
    r = _invoke(["simulate", CIRCLE, "--controller", "nope"])
    assert r.exit_code == 2 and r.stderr.startswith("unknown controller 'nope'; choose one of")


def test_simulate_takes_the_files_servo_period_and_reads_old_files(tmp_path):
    """Issue 12: the trajectory's # line gives the servo period; a --machine that disagrees
    is warned about, and a file without the line (older plans) is read as before."""
    traj, old = tmp_path / "t.csv", tmp_path / "old.csv"
    assert _invoke(["plan", CIRCLE, "--preset", "table3.2", "-o", str(traj), "-q"]).exit_code == 0
    text = traj.read_text().splitlines(keepends=True)
    assert text[1].startswith("# servo_period=4e-05 axes=x,y ")
    old.write_text(text[0] + "".join(text[2:]))
    slow = tmp_path / "m.toml"
    slow.write_text((SAMPLES / "table3.2.toml").read_text().replace(
        "servo_period = 4.0e-5", "servo_period = 1.0e-4"))
    outs = []
    for src, machine in ((traj, slow), (old, SAMPLES / "table3.2.toml"),
                         (traj, SAMPLES / "table3.2.toml")):
        out = tmp_path / f"e{len(outs)}.csv"
        r = _invoke(["simulate", str(src), "--machine", str(machine), "--controller", "csc-pid",
                     "-o", str(out), "-q"])
        assert r.exit_code == 0, r.output
        outs.append((out.read_bytes(), r.stderr))
    assert outs[0][0] == outs[1][0] == outs[2][0]
    assert outs[0][1].strip() == (f"{traj}: warning: the file was planned for servo period "
                                  f"4e-05 s, not 0.0001 s (--machine); simulating at the "
                                  f"file's servo period")
    assert outs[1][1] == outs[2][1] == ""
    r = _invoke(["simulate", str(old), "--machine", str(slow), "--controller", "csc-pid"])
    assert r.exit_code == 2 and "servo period" in r.stderr


def test_simulate_shows_a_progress_bar_on_a_terminal(tmp_path):
    """Issue 12: as plan does, on stderr when it is a terminal, and not otherwise."""
    import os
    import pty

    for program, label in ((CIRCLE, "simulating"), (CIRCLE, "planning")):
        master, slave = pty.openpty()
        cmd = "simulate" if label == "simulating" else "plan"
        extra = ["--controller", "csc-sf"] if cmd == "simulate" else []
        proc = subprocess.run([sys.executable, "-m", "cncinterp.cli", cmd, program,
                               "--preset", "table3.2", *extra, "-o", os.devnull],
                              stderr=slave, stdout=subprocess.DEVNULL, timeout=120)
        os.close(slave)
        seen = b""
        try:
            while chunk := os.read(master, 65536):
                seen += chunk
        except OSError:
            pass
        os.close(master)
        assert proc.returncode == 0 and label.encode() in seen
    r = _invoke(["simulate", CIRCLE, "--preset", "table3.2", "--controller", "csc-sf", "-o",
                 str(tmp_path / "e.csv")])
    assert "simulating" not in r.stderr


def test_simulate_and_plot_take_parquet(tmp_path):
    import pytest
    pytest.importorskip("pyarrow")
    pq, e1, e2 = tmp_path / "t.parquet", tmp_path / "e1.csv", tmp_path / "e2.csv"
    assert _invoke(["plan", CIRCLE, "--preset", "table3.2", "-o", str(pq), "-q"]).exit_code == 0
    for src, out in ((str(pq), e1), (CIRCLE, e2)):
        r = _invoke(["simulate", src, "--preset", "table3.2", "--controller", "csc-pid",
                     "-o", str(out), "-q"])
        assert r.exit_code == 0, r.output
    assert e1.read_bytes() == e2.read_bytes()
    r = _invoke(["plot", str(pq), "-o", str(tmp_path / "p.png")])
    assert r.exit_code == 0, r.output
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"not parquet")
    r = _invoke(["simulate", str(bad), "--controller", "csc-pid"])
    assert r.exit_code == 2 and r.stderr.startswith(f"{bad}: not a Parquet trajectory")


def test_parquet_without_pyarrow_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)      # import pyarrow fails
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    out = tmp_path / "x.parquet"
    r = _invoke(["plan", CIRCLE, "-o", str(out)])
    assert r.exit_code == 2 and r.stderr.strip() == (f"{out}: Parquet needs pyarrow: pip "
                                                     f"install 'cncinterp[parquet]'")
    assert not out.exists()


def test_simulate_on_a_cold_cache_runs_as_python_and_writes_the_warm_bytes(tmp_path):
    """With numba's cache empty (a fresh NUMBA_CACHE_DIR) ``simulate`` of a short G-code
    program runs its kernels as Python (but the contour search, compiled), and the errors
    CSV and summary are the compiled run's (made first, warm)."""
    import os

    program = tmp_path / "arc.nc"
    program.write_text("G21 G90 G17\nG1 X2 F3000\nG3 X2 Y2 I0 J1\nM2\n")
    args = ["simulate", str(program), "--preset", "table3.2", "--controller", "lccc-sf", "-q"]
    child = ("import sys\nfrom cncinterp.cli import main\n"
             "try:\n    main(sys.argv[1:])\n"
             "except SystemExit as exc:\n    assert exc.code == 0, exc.code\n"
             "print(sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'scipy'}))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("CNCINTERP_KERNELS",
                                                            "NUMBA_CACHE_DIR")}
    outs = []
    for name, extra in (("warm", {"CNCINTERP_KERNELS": "compiled"}),
                        ("cold", {"NUMBA_CACHE_DIR": str(tmp_path / "empty")})):
        files = [str(tmp_path / f"{name}.csv"), str(tmp_path / f"{name}.json")]
        r = subprocess.run([sys.executable, "-c", child, *args, "-o", files[0], "--summary",
                            files[1]], capture_output=True, text=True, check=True,
                           env={**env, **extra})
        outs.append([Path(f).read_bytes() for f in files] + [r.stdout.strip()])
    assert "numba" in outs[1][2]
    assert outs[0][:2] == outs[1][:2]
