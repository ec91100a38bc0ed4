"""Speed and memory of `cncinterp plan`: servo samples per second, real-time factor at the
machine's servo rate, the share of CSV formatting, start-up time, and peak memory for a
program and the same program repeated 8 times.

    python benchmarks/plan_speed.py

Each measurement runs in a fresh subprocess (peak RSS from getrusage), best of three, after
one warm-up run that fills numba's cache. Program: samples/hsm_pocket.nc (grbl's high-speed pocketing test,
1733 short G1 moves) on samples/mill3.toml.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import io, json, os, resource, sys, time
t0 = time.perf_counter()
from cncinterp.config import load_machine
from cncinterp.gcode import read_lines
from cncinterp.planner import plan_program
t_import = time.perf_counter() - t0
machine = load_machine(sys.argv[2])
mode = sys.argv[3]
t1 = time.perf_counter()
with open(sys.argv[1], "rb") as f:
    if mode == "csv":
        with open(os.devnull, "wb") as out:
            s = plan_program(read_lines(f, "p"), machine, out)
    else:
        s = plan_program(read_lines(f, "p"), machine, None)
wall = time.perf_counter() - t1
print(json.dumps({"import_s": t_import, "wall_s": wall, "motion_s": s["cycle_time_s"],
                  "samples": s["samples"], "peak_mb": resource.getrusage(
                      resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def child(program, machine, mode, env=None):
    out = subprocess.run([sys.executable, "-c", CHILD, str(program), str(machine), mode],
                         capture_output=True, text=True, check=True, cwd=ROOT, env=env)
    return json.loads(out.stdout)


def repeated(program: Path, times: int, tmp: Path) -> Path:
    body = program.read_text().splitlines()
    path = tmp / f"{program.stem}_x{times}.nc"
    path.write_text("\n".join(body * times) + "\n")
    return path


def main():
    machine = ROOT / "samples" / "mill3.toml"
    short = ROOT / "samples" / "hsm_pocket.nc"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cold_env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "numba-cold")}
        t = time.perf_counter()
        child(short, machine, "csv", cold_env)
        cold = time.perf_counter() - t
        child(short, machine, "csv")                       # warm numba's cache
        long8 = repeated(short, 8, tmp)
        rate = 1.0 / 4e-5
        print(f"{'program':22s} {'mode':8s} {'motion s':>9s} {'samples':>9s} {'wall s':>7s} "
              f"{'samples/s':>10s} {'x real time':>11s} {'peak MB':>8s}")
        for prog in (short, long8):
            rows = {}
            for mode in ("nocsv", "csv"):
                runs = [child(prog, machine, mode) for _ in range(3)]
                r = min(runs, key=lambda x: x["wall_s"])       # best of three
                rows[mode] = r
                print(f"{prog.name:22s} {mode:8s} {r['motion_s']:9.2f} {r['samples']:9d} "
                      f"{r['wall_s']:7.2f} {r['samples'] / r['wall_s']:10.0f} "
                      f"{r['motion_s'] / r['wall_s']:11.1f} {r['peak_mb']:8.1f}")
            share = 1 - rows["nocsv"]["wall_s"] / rows["csv"]["wall_s"]
            print(f"{'':22s} CSV formatting and writing: {100 * share:.0f} % of the wall time")
        print(f"import time (warm numba cache): {r['import_s']:.2f} s; first run with an empty "
              f"numba cache (compiles the kernels): {cold:.1f} s wall")
        print(f"servo rate {rate:.0f} Hz")


if __name__ == "__main__":
    main()
