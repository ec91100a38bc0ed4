"""Contour error at the tool on a flexible table, with and without jerk limits: the residual
vibration that the plan's acceleration steps excite in the drives' resonance.

    python benchmarks/flexible_contour.py [--machine samples/table_flexible.toml]
        [--controller tff-csc-pid] [--hsm-lines N]

Runs ``cncinterp simulate`` (each in a subprocess, as a user would) on
samples/thesis_corners.nc (exact path) and samples/hsm_pocket.nc (``--tolerance 0.02``; the
whole program, 19 s of machine time, unless ``--hsm-lines N`` keeps its first N lines and an
M2), on the machine file, which should give its X and Y axes the flexible keys
(``resonance_hz``, ``damping``, ``load_share``) and ``jmax``. Each case runs with the file as
given and with ``--no-jerk``, and, for scale, on the rigid table (the same file without the
flexible keys, errors at the table). Where ``cncinterp simulate`` has no ``--no-jerk`` option
yet, the jerk-free row is left out, and the output says so. Prints the plan's cycle time, the
maximum and RMS contour error (um) and the samples with a current clipped.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
CLI = [sys.executable, "-c", "import sys; sys.argv[0] = 'cncinterp'; "
       "from cncinterp.cli import run; run()"]
#: The flexible-axis keys of a [plant.x] / [plant.y] table, one per line.
FLEXIBLE_LINE = re.compile(r"^\s*(resonance_hz|damping|load_share)\s*=")


def cncinterp(args, check=True):
    """Run the command with this checkout first on the path; returns the CompletedProcess."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    r = subprocess.run(CLI + list(args), capture_output=True, text=True, env=env)
    if check and r.returncode != 0:
        sys.exit(f"cncinterp {' '.join(args)} failed:\n{r.stderr}")
    return r


def has_no_jerk() -> bool:
    """Whether ``cncinterp simulate`` takes ``--no-jerk``."""
    return "--no-jerk" in cncinterp(["simulate", "--help"]).stdout


def rigid_copy(machine: Path, tmp: Path) -> Path:
    """The machine file without its flexible-axis keys: the rigid table of chapter 3."""
    out = tmp / f"rigid-{machine.name}"
    out.write_text("".join(line for line in machine.read_text().splitlines(keepends=True)
                           if not FLEXIBLE_LINE.match(line)))
    return out


def hsm_program(lines: int, tmp: Path) -> Path:
    """samples/hsm_pocket.nc, or its first ``lines`` lines and an M2 (0: the whole)."""
    path = SAMPLES / "hsm_pocket.nc"
    if not lines:
        return path
    out = tmp / f"hsm_pocket_first{lines}.nc"
    out.write_text("".join(path.read_text().splitlines(keepends=True)[:lines]) + "M2\n")
    return out


def run_case(program: Path, machine: Path, controller: str, extra, tmp: Path) -> dict:
    """Simulate; the summary's figures and the wall time (s)."""
    summary = tmp / "summary.json"
    t0 = time.perf_counter()
    cncinterp(["simulate", str(program), "--machine", str(machine), "--controller", controller,
               "-q", "-o", os.devnull, "--summary", str(summary), *extra])
    wall = time.perf_counter() - t0
    s = json.loads(summary.read_text())
    return {"cycle_s": s["plan"]["cycle_time_s"], "max_um": 1e3 * s["max_contour_error_mm"],
            "rms_um": 1e3 * s["rms_contour_error_mm"], "saturated": s["saturated_samples"],
            "flexible": "flexible_axes" in s, "wall_s": wall}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--machine", type=Path, default=SAMPLES / "table_flexible.toml",
                        help="machine file with flexible axes and jmax")
    parser.add_argument("--controller", default="tff-csc-pid")
    parser.add_argument("--hsm-lines", type=int, default=0,
                        help="simulate only the first N lines of hsm_pocket.nc (0: all)")
    args = parser.parse_args()
    no_jerk = has_no_jerk()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        rigid = rigid_copy(args.machine, tmp)
        hsm = hsm_program(args.hsm_lines, tmp)
        what = "whole program" if not args.hsm_lines else f"first {args.hsm_lines} lines + M2"
        cases = [("thesis_corners", SAMPLES / "thesis_corners.nc", []),
                 (f"hsm_pocket @0.02 ({what})", hsm, ["--tolerance", "0.02"])]
        modes = [("flexible, jerk as in the file", args.machine, [])]
        if no_jerk:
            modes.append(("flexible, --no-jerk", args.machine, ["--no-jerk"]))
        modes.append(("rigid table, jerk as in the file", rigid, []))
        shown = args.machine.resolve()
        shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else shown
        print(f"machine {shown}, controller {args.controller}; contour error at the tool "
              f"(flexible rows) or at the table (rigid)")
        if not no_jerk:
            print("note: `cncinterp simulate` has no --no-jerk option in this checkout, so "
                  "the jerk-free row is left out (the plan ignores jmax until the jerk "
                  "limits land)")
        print(f"{'case':40s} {'plant / plan':34s} {'cycle s':>8s} {'max um':>9s} "
              f"{'rms um':>8s} {'clipped':>8s} {'wall s':>7s}")
        for name, program, options in cases:
            for label, machine, extra in modes:
                r = run_case(program, machine, args.controller, options + extra, tmp)
                if machine == args.machine and not r["flexible"]:
                    print(f"warning: {args.machine} has no flexible axis", file=sys.stderr)
                print(f"{name:40s} {label:34s} {r['cycle_s']:8.4f} {r['max_um']:9.2f} "
                      f"{r['rms_um']:8.2f} {r['saturated']:8d} {r['wall_s']:7.1f}")


if __name__ == "__main__":
    main()
