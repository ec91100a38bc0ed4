"""Cycle time of `cncinterp plan` against models of grbl 1.1's and LinuxCNC's planners.

    python benchmarks/peers.py            # all cases, about 4 minutes of CPU
    python benchmarks/peers.py --quick    # the two long programs cut to 3000 lines

Machine: the 1 kHz router of issue 10 (x/y 100 mm/s, 1000 mm/s^2; z 50 mm/s, 500 mm/s^2).
Tolerances 0.01, 0.1, 0.8 mm: cncinterp's ``--tolerance`` and grbl's junction deviation (a
G64 P in a program overrides both, from its line on); grbl's arcs are chords of 0.002 mm
sagitta. The LinuxCNC column (benchmarks/linuxcnc_model.py: G64 P<tol>, Q = P, naive-CAM
merge, circular blend arcs, G2/G3 as single segments) is n/a where that model refuses the
program (splines, axes beyond X Y Z).

Cases: a square, a star, the zig-zag of issue 10, a contour of lines and tangent fillet arcs
(benchmarks/cases.py), samples/hsm_pocket.nc and the programs in ../shared/gcode that both
can run (grbl_HSM_test.nc is hsm_pocket.nc; grbl '$' command lines are dropped;
LinuxCNC_stellabee1.ngc is cut to its first 20000 of 169220 lines, cncjs_tball-pocket.gcode
to 10000 of 40306). grbl lets the axis velocities jump at every junction; cncinterp keeps
every axis within its acceleration limit.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import cases  # noqa: E402
from grbl_model import Unsupported, grbl_cycle_time, router  # noqa: E402
from linuxcnc_model import linuxcnc_cycle_time  # noqa: E402

from cncinterp.pipeline.planner import plan_program  # noqa: E402
from cncinterp.stream.errors import GCodeError  # noqa: E402

TOLERANCES = (0.01, 0.1, 0.8)
SHARED = ROOT.parent / "shared" / "gcode"
SAME_AS_SAMPLE = {"grbl_HSM_test.nc"}          # identical to samples/hsm_pocket.nc
PREFIX_LINES = {"LinuxCNC_stellabee1.ngc": 20000, "cncjs_tball-pocket.gcode": 10000}
QUICK_MAX_LINES, QUICK_PREFIX = 5000, 3000


def lines_of(text: str, limit: int | None = None):
    """(number, text) pairs; grbl '$' lines dropped; cut after ``limit`` lines (then M2)."""
    rows = [(n, t) for n, t in enumerate(text.splitlines(), start=1)
            if not t.lstrip().startswith("$")]
    if limit is not None and len(rows) > limit:
        rows = rows[:limit] + [(rows[limit - 1][0] + 1, "M2")]
    return rows


def all_cases(quick: bool):
    """(name, lines) for every case; files too long for --quick are cut or left out."""
    out = [("square 20 mm", cases.square()), ("star {5/2} r=10", cases.star()),
           ("zig-zag 200 x 0.2 mm", cases.zigzag()), ("fillet contour", cases.fillet_contour())]
    out = [(name, lines_of(text)) for name, text in out]
    files = [ROOT / "samples" / "hsm_pocket.nc"]
    if SHARED.is_dir():
        files += sorted(p for p in SHARED.iterdir() if p.suffix != ".md"
                        and p.name not in SAME_AS_SAMPLE)
    for path in files:
        text = path.read_text(errors="replace")
        n_lines = text.count("\n")
        limit = PREFIX_LINES.get(path.name)
        if quick:
            limit = QUICK_PREFIX if limit else limit
            if limit is None and n_lines > QUICK_MAX_LINES:
                print(f"{path.name}: left out by --quick ({n_lines} lines)", file=sys.stderr)
                continue
        name = path.name if limit is None else f"{path.name} (first {limit} lines)"
        out.append((name, lines_of(text, limit)))
    return out


def compare(name, lines, machine, tol):
    """(cncinterp s, grbl s, LinuxCNC s or None), or None with the reason printed when
    cncinterp or the grbl model cannot run the program."""
    try:
        grbl = grbl_cycle_time(lines, machine, tol)
        ours = plan_program(lines, machine, None, tolerance=tol)["cycle_time_s"]
    except (GCodeError, Unsupported) as exc:
        print(f"{name}: skipped: {exc}", file=sys.stderr)
        return None
    try:
        lcnc = linuxcnc_cycle_time(lines, machine, tol)
    except Unsupported:
        lcnc = None
    return ours, grbl, lcnc


def zigzag_vs_straight(machine):
    """Rows: zig-zag time against straight lines of its path length and of its span."""
    pts = cases.zigzag_points()
    zig = lines_of(cases.zigzag())
    path_d = 0.2 * (len(pts) - 1)
    span_d = float(pts[-1, 0])
    print("\n| tolerance mm | zig-zag s | line of its length "
          f"({path_d:.1f} mm) s | ratio | line of its span ({span_d:.2f} mm) s | ratio |")
    print("| --- | --- | --- | --- | --- | --- |")
    for tol in TOLERANCES:
        z = plan_program(zig, machine, None, tolerance=tol)["cycle_time_s"]
        a = plan_program(lines_of(cases.straight(path_d)), machine, None,
                         tolerance=tol)["cycle_time_s"]
        b = plan_program(lines_of(cases.straight(span_d)), machine, None,
                         tolerance=tol)["cycle_time_s"]
        print(f"| {tol:g} | {z:.4f} | {a:.4f} | {z / a:.3f} | {b:.4f} | {z / b:.3f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short programs only")
    args = parser.parse_args(argv)
    machine = router()
    print("| case | tolerance mm | cncinterp s | grbl s | ratio | LinuxCNC s | ratio |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    ratios = {tol: [] for tol in TOLERANCES}
    ratios_lcnc = {tol: [] for tol in TOLERANCES}
    for name, lines in all_cases(args.quick):
        t0 = time.perf_counter()
        for tol in TOLERANCES:
            res = compare(name, lines, machine, tol)
            if res is None:
                break
            ours, grbl, lcnc = res
            ratios[tol].append(ours / grbl)
            lc = "n/a | " if lcnc is None else f"{lcnc:.3f} | {ours / lcnc:.3f}"
            if lcnc is not None:
                ratios_lcnc[tol].append(ours / lcnc)
            print(f"| {name} | {tol:g} | {ours:.3f} | {grbl:.3f} | {ours / grbl:.3f} | {lc} |",
                  flush=True)
        print(f"{name}: {time.perf_counter() - t0:.1f} s wall", file=sys.stderr)
    for peer, table in (("grbl", ratios), ("LinuxCNC", ratios_lcnc)):
        for tol, r in table.items():
            if r:
                gm = math.exp(sum(map(math.log, r)) / len(r))
                print(f"tolerance {tol:g} mm: cncinterp / {peer} geometric mean {gm:.3f} over "
                      f"{len(r)} cases, slower on {sum(x > 1 for x in r)}")
    zigzag_vs_straight(machine)


if __name__ == "__main__":
    main()
