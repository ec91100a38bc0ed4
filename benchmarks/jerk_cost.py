"""The cost of jerk limits, and their guarantee on real programs (issue 21).

    python benchmarks/jerk_cost.py [--preset router1k-jerk] [--tolerance 0.02] [--check]
                                   [--max-lines N]

For the samples and the programs in ../shared/gcode (and, with --check, the LinuxCNC
interpreter tests in ../shared/linuxcnc-interp), the cycle time planned with the preset's
jmax beside the same plan with --no-jerk (time-only plans: the same cycle times as the full
ones), and the program planned exact with jmax (``--tolerance 0``): a tolerance should never make
the jerk-limited plan slower than that (``slower`` counts the programs where it does, by more
than one servo period per line). With --check each program is also planned whole with the jerk limits and the written
positions are checked, block by block: |x[k+3] - 3 x[k+2] + 3 x[k+1] - x[k]| / T^3 <= jmax
+ 4 q / T^3 on every axis (q the CSV's resolution), and the three rest ticks at each end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cncinterp import api  # noqa: E402
from cncinterp.machine import config
from cncinterp.output import position_decimals  # noqa: E402
from cncinterp.stream.errors import GCodeError  # noqa: E402

SHARED = ROOT.parent / "shared"


def programs(with_interp: bool):
    """The programs to plan: samples, ../shared/gcode, and the LinuxCNC tests."""
    out = sorted((ROOT / "samples").glob("*.nc"))
    out += sorted(p for p in (SHARED / "gcode").glob("*") if p.suffix.lower() in
                  (".nc", ".ngc", ".gcode", ".tap", ".cnc"))
    if with_interp:
        out += sorted((SHARED / "linuxcnc-interp").glob("*/test.ngc"))
    return out


def program_text(program, max_lines):
    """The program's text, its first ``max_lines`` lines and M2 where it is longer."""
    text = Path(program).read_text(encoding="utf-8", errors="replace")
    lines = text.splitlines()
    return text if len(lines) <= max_lines else "\n".join(lines[:max_lines] + ["M2"]) + "\n"


def cycle_time(program, machine, tolerance, jerk, max_lines):
    """The time-only plan's cycle time (s)."""
    from cncinterp.pipeline.planner import plan_program

    lines = list(enumerate(program_text(program, max_lines).splitlines(), start=1))
    return plan_program(lines, machine, None, tolerance=tolerance, time_only=True, jerk=jerk,
                        program_dir=str(Path(program).parent))["cycle_time_s"]


def check_written(program, machine, tolerance, max_lines):
    """Plan ``program`` whole; the largest jerk over jmax + 4 q / T^3 per axis (<= 1 holds)."""
    T = machine.servo_period
    allowance = 4.0 * 10.0 ** -position_decimals(machine) / T ** 3
    tail, worst, first = None, np.zeros(machine.n_axes), True
    text = program_text(program, max_lines)
    whole = text == Path(program).read_text(encoding="utf-8", errors="replace")
    source = {"program": str(program)} if whole else {"text": text}   # a file finds its subs
    with api.plan_blocks(machine=machine, tolerance=tolerance, **source) as blocks:
        for block in blocks:
            pos = block.position
            if first and len(pos) > 1:
                assert np.all(pos[:4] == pos[0]), "no rest at the start"
                first = False
            both = pos if tail is None else np.vstack([tail, pos])
            if len(both) > 3:
                j = np.abs(np.diff(both, 3, axis=0)).max(axis=0) / T ** 3
                worst = np.maximum(worst, j / (machine.jmax + allowance))
            tail = both[-3:]
    if tail is not None and len(tail) == 3 and not np.all(tail == tail[0]):
        raise AssertionError("no rest at the end")
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="router1k-jerk")
    parser.add_argument("--tolerance", type=float, default=0.02)
    parser.add_argument("--check", action="store_true",
                        help="also plan each program whole and check the written jerk")
    parser.add_argument("--max-lines", type=int, default=10 ** 9,
                        help="plan only the first N lines of a longer program (and M2)")
    args = parser.parse_args()
    machine = config.preset(args.preset)
    print(f"preset {args.preset}, --tolerance {args.tolerance:g} mm"
          + (f", the first {args.max_lines} lines" if args.max_lines < 10 ** 9 else "")
          + ", jmax "
          f"{', '.join(f'{a} {j:g}' for a, j in zip(machine.axes, machine.jmax))} mm/s^3")
    print(f"{'program':44s} {'no jerk s':>10s} {'jerk s':>10s} {'ratio':>7s} "
          f"{'exact jerk s':>12s} {'tol/exact':>9s}"
          + (f" {'max jerk/limit':>15s}" if args.check else ""))
    totals, refused, slower = [0.0, 0.0, 0.0], [], []
    for prog in programs(args.check):
        name = str(prog.relative_to(SHARED) if SHARED in prog.parents else
                   prog.relative_to(ROOT))
        try:
            free = cycle_time(prog, machine, args.tolerance, False, args.max_lines)
            shaped = cycle_time(prog, machine, args.tolerance, True, args.max_lines)
            exact = cycle_time(prog, machine, 0.0, True, args.max_lines)
            worst = (check_written(prog, machine, args.tolerance, args.max_lines)
                     if args.check else None)
        except GCodeError as exc:
            refused.append(f"{name}: {exc}")
            continue
        totals[0] += free
        totals[1] += shaped
        totals[2] += exact
        ratio = shaped / free if free else float("nan")
        vs_exact = shaped / exact if exact else float("nan")
        lines = len(program_text(prog, args.max_lines).splitlines())
        if shaped > exact + lines * machine.servo_period:
            slower.append(name)
        print(f"{name:44s} {free:10.3f} {shaped:10.3f} {ratio:7.3f} {exact:12.3f} "
              f"{vs_exact:9.3f}" + (f" {float(np.max(worst)):15.4f}" if worst is not None else ""))
        if worst is not None and np.any(worst > 1.0):
            raise SystemExit(f"{name}: jerk over its limit: {worst}")
    print(f"{'all':44s} {totals[0]:10.3f} {totals[1]:10.3f} {totals[1] / totals[0]:7.3f} "
          f"{totals[2]:12.3f} {totals[1] / totals[2]:9.3f}")
    print(f"slower with the tolerance than exact: {len(slower)}"
          + (f" ({', '.join(slower)})" if slower else ""))
    if refused:
        print(f"\n{len(refused)} refused (not planned by cncinterp at all):")
        for r in refused:
            print("  " + r.splitlines()[0][:140])


if __name__ == "__main__":
    main()
