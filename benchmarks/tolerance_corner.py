"""The corner experiment of thesis 5.6 with the tolerance smoothers.

    python benchmarks/tolerance_corner.py          # TOPP-RA column needs '.[bench]'

Orthogonal corner, 2.5 mm legs, programmed 0.12 m/s, axis limits 120 mm/s and 5000 mm/s^2,
25 kHz, tolerances 0.1 to 0.8 mm. Prints our travel time, its ratio to our own zero-tolerance
time, TOPP-RA on the very path we planned (the smoothed geometry, as a check of the planner),
the issue's TOPP-RA reference (largest inscribed arc, r = Tol / (sqrt 2 - 1)), the thesis's
measured ratios (Table 5.3 times over 81.7 ms), and the tolerance used against the allowed.
Then a real CAM program of short segments at 0.02 mm against exact mode.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from cncinterp.machine.config import load_machine, preset  # noqa: E402
from cncinterp.stream.segments import Segment  # noqa: E402
from cncinterp.program.interpreter import Interpreter, read_lines  # noqa: E402
from cncinterp.pipeline.planner import plan_program  # noqa: E402
from cncinterp.path.smooth import SMOOTHERS  # noqa: E402

CORNER = "G21 G90 G1 X2.5 F7200\nY2.5\nM2"
REFERENCE_MS = {0.1: 83.95, 0.2: 80.38, 0.4: 73.81, 0.8: 61.49}
THESIS_ARC_MS = {0.1: 70.6, 0.2: 67.3, 0.4: 61.1, 0.8: 55.7}
THESIS_AVG_MS = {0.1: 68.5, 0.2: 66.1, 0.4: 61.8, 0.8: 55.7}


def plan_time(text, machine, tol, smoother):
    lines = list(enumerate(text.splitlines(), start=1))
    return plan_program(lines, machine, io.BytesIO(), tolerance=tol, smoother=smoother)


def toppra_on_smoothed(text, machine, tol, smoother):
    try:
        from optimality import pieces, toppra_time
    except ImportError:
        return None
    lines = list(enumerate(text.splitlines(), start=1))
    items = SMOOTHERS[smoother](Interpreter(machine).run(lines), tol)
    segs = [s for s in items if isinstance(s, Segment)]
    for per_mm in (50, 200, 800):       # the spline through the samples must stay controllable
        try:
            return sum(toppra_time(p, machine, per_mm) for p in pieces(segs))
        except (ImportError, AttributeError):
            continue
    return None


def main():
    m = preset("table5.1")
    base = plan_time(CORNER, m, 0.0, "arc")["cycle_time_s"]
    print(f"zero tolerance: {1000 * base:.2f} ms (thesis measured 81.7 ms, below the 89.44 ms an "
          "exact stop allows)")
    print(f"{'smoother':8s} {'tol mm':>6s} {'ms':>7s} {'ratio':>6s} {'TOPP-RA same path':>17s} "
          f"{'issue ref ms':>12s} {'ref ratio':>9s} {'thesis arc':>10s} {'thesis avg':>10s} "
          f"{'used/allowed um':>15s}")
    for smoother in SMOOTHERS:
        for tol in (0.1, 0.2, 0.4, 0.8):
            s = plan_time(CORNER, m, tol, smoother)
            t = s["cycle_time_s"]
            ref = toppra_on_smoothed(CORNER, m, tol, smoother)
            ref_text = f"{1000 * ref:17.2f}" if ref else f"{'-':>17s}"
            print(f"{smoother:8s} {tol:6.1f} {1000 * t:7.2f} {t / base:6.3f} {ref_text} "
                  f"{REFERENCE_MS[tol]:12.2f} {REFERENCE_MS[tol] / 89.44:9.3f} "
                  f"{THESIS_ARC_MS[tol] / 81.7:10.3f} {THESIS_AVG_MS[tol] / 81.7:10.3f} "
                  f"{1000 * s['tolerance_used_mm']:7.1f}/{1000 * s['tolerance_allowed_mm']:.0f}")
    mill = load_machine(ROOT / "samples" / "mill3.toml")
    prog = ROOT / "samples" / "hsm_pocket.nc"
    with prog.open("rb") as f:
        exact = plan_program(read_lines(f, prog.name), mill, None)["cycle_time_s"]
    print(f"\n{prog.name} on mill3.toml: exact {exact:.3f} s")
    for smoother in SMOOTHERS:
        with prog.open("rb") as f:
            s = plan_program(read_lines(f, prog.name), mill, None, tolerance=0.02,
                             smoother=smoother)
        print(f"  tolerance 0.02 mm, {smoother:8s} {s['cycle_time_s']:.3f} s, ratio "
              f"{s['cycle_time_s'] / exact:.3f}, {s['corners_rounded']} corners rounded, "
              f"used {1000 * s['tolerance_used_mm']:.1f} um")

if __name__ == "__main__":
    main()
