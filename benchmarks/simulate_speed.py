"""Speed and memory of `cncinterp simulate`: servo ticks per second, the real-time factor at
the machine's servo rate, the share of the errors CSV, and peak memory for a program and the
same program repeated 8 times.

    python benchmarks/simulate_speed.py

Each measurement runs in a fresh subprocess (peak RSS from getrusage), best of three, after
one warm-up run that fills numba's cache. Program: samples/hsm_pocket.nc (1733 short G1 moves)
on samples/mill3.toml (its [plant] is Table 3.2's default table). Modes: from G-code (planned,
then simulated, as `cncinterp simulate part.nc` does) with and without the errors CSV, and from
a trajectory CSV written by `plan` (as in `plan | simulate -`). Ticks include the settling time
after the reference ends.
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
import json, os, resource, sys, time
from cncinterp.machine.config import load_machine
from cncinterp.simulate.controllers import get_controller
from cncinterp.program.interpreter import read_lines
from cncinterp.output import ErrorsWriter, read_trajectory
from cncinterp.servo.plant import load_plant
from cncinterp.pipeline.planner import plan_program
from cncinterp.servo import Simulator
program, machine_file, mode, name = sys.argv[1:5]
spent = {"loop_s": 0.0, "contour_s": 0.0, "read_s": 0.0}
if mode == "breakdown":                      # time the stages by wrapping them
    import cncinterp.servo.loop as loop_module
    import cncinterp.servo.simulator as simulate_module
    def timed(f, key):
        def g(*a):
            t = time.perf_counter()
            out = f(*a)
            spent[key] += time.perf_counter() - t
            return out
        return g
    loop_module.run_loop = timed(loop_module.run_loop, "loop_s")
    simulate_module.contour_errors = timed(simulate_module.contour_errors, "contour_s")
machine = load_machine(machine_file)
plant = load_plant(machine)
t1 = time.perf_counter()
with open(os.devnull, "wb") as out:
    sim = Simulator(plant, get_controller(name),
                    ErrorsWriter(out if mode != "gcode-nocsv" else None, machine.servo_period))
    with open(program, "rb") as f:
        if mode in ("trajectory-csv", "breakdown"):
            header = f.readline()
            blocks = read_trajectory(f, header)
            while True:
                t = time.perf_counter()
                block = next(blocks, None)
                spent["read_s"] += time.perf_counter() - t
                if block is None:
                    break
                sim.push(block[1])
        else:
            plan_program(read_lines(f, "p"), machine, None, sink=sim.push)
    s = sim.finish()
wall = time.perf_counter() - t1
print(json.dumps({"wall_s": wall, "motion_s": s["duration_s"], "samples": s["samples"],
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  **spent}))
"""


def child(program, machine, mode, name):
    out = subprocess.run([sys.executable, "-c", CHILD, str(program), str(machine), mode, name],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(out.stdout)


def main():
    machine = ROOT / "samples" / "mill3.toml"
    short = ROOT / "samples" / "hsm_pocket.nc"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        long8 = tmp / "hsm_pocket_x8.nc"
        long8.write_text("\n".join(short.read_text().splitlines() * 8) + "\n")
        traj = tmp / "hsm_pocket.csv"
        subprocess.run([sys.executable, "-m", "cncinterp.cli", "plan", str(short), "--machine",
                        str(machine), "-o", str(traj), "-q"], check=True, cwd=ROOT)
        circle = ROOT / "samples" / "thesis_circle.nc"
        cli = [sys.executable, "-m", "cncinterp.cli", "simulate", str(circle), "--controller",
               "tff-csc-pid", "-q", "-o", str(tmp / "e.csv")]
        t = time.perf_counter()
        subprocess.run(cli, check=True, cwd=ROOT,
                       env={**os.environ, "NUMBA_CACHE_DIR": str(tmp / "numba-cold"),
                            "CNCINTERP_WARM": "0"})
        cold = time.perf_counter() - t
        child(short, machine, "gcode-csv", "tff-csc-pid")          # warm numba's cache
        t = time.perf_counter()
        subprocess.run(cli, check=True, cwd=ROOT)
        warm = time.perf_counter() - t
        print(f"`cncinterp simulate samples/thesis_circle.nc` (0.5 s of motion): {warm:.2f} s "
              f"with numba's cache warm, {cold:.2f} s with it empty (as Python: jit.py's cold "
              f"budget; benchmarks/cold_start.py for all of README's commands)")
        print(f"{'input':22s} {'controller':14s} {'mode':15s} {'motion s':>9s} {'ticks':>9s} "
              f"{'wall s':>7s} {'ticks/s':>9s} {'x real time':>11s} {'peak MB':>8s}")
        cases = [(short, "tff-csc-pid", "gcode-nocsv"), (short, "tff-csc-pid", "gcode-csv"),
                 (traj, "tff-csc-pid", "trajectory-csv"),
                 (short, "zpetc-csc-pid", "gcode-csv"), (short, "lccc-sf", "gcode-csv"),
                 (short, "tff-tc-pid", "gcode-csv"),
                 (long8, "tff-csc-pid", "gcode-nocsv"), (long8, "tff-csc-pid", "gcode-csv")]
        walls = {}
        for prog, name, mode in cases:
            r = min((child(prog, machine, mode, name) for _ in range(3)),
                    key=lambda x: x["wall_s"])
            walls[prog, name, mode] = r["wall_s"]
            print(f"{prog.name:22s} {name:14s} {mode:15s} {r['motion_s']:9.2f} "
                  f"{r['samples']:9d} {r['wall_s']:7.2f} {r['samples'] / r['wall_s']:9.0f} "
                  f"{r['motion_s'] / r['wall_s']:11.1f} {r['peak_mb']:8.1f}")
        r = child(traj, machine, "breakdown", "tff-csc-pid")
        print(f"from the trajectory CSV, of {r['wall_s']:.2f} s: closed loop (run_loop) "
              f"{r['loop_s']:.2f} s, contour search {r['contour_s']:.2f} s, reading the CSV "
              f"{r['read_s']:.2f} s, the rest (feedforward, frames, errors CSV) "
              f"{r['wall_s'] - r['loop_s'] - r['contour_s'] - r['read_s']:.2f} s")
        share = 1 - walls[short, "tff-csc-pid", "gcode-nocsv"] / \
            walls[short, "tff-csc-pid", "gcode-csv"]
        print(f"errors CSV formatting and writing: {100 * share:.0f} % of the wall time "
              f"(planning included)")


if __name__ == "__main__":
    main()
