"""Corners at their physical limit (issues 21 and 22): the LP oracle's checks, and cncinterp
against it.

    python benchmarks/corner_limits.py              # checks and the full table, a few minutes
    python benchmarks/corner_limits.py --quick      # fewer steps and a reduced table
    python benchmarks/corner_limits.py --only checks --steps 400 --sides 256
    python benchmarks/corner_limits.py --only table --table-steps 200 --tolerances 0.01,0.1
    python benchmarks/corner_limits.py --only checks --jerk-model step
    python benchmarks/corner_limits.py --only table --multi        # + a square and a star

The oracle (benchmarks/corner_oracle.py) gives the least time from rest to rest through a
corner inside the tolerance band, no path imposed. Checks, each against the figure the issues
give: the closed form of the corner's square (0.1 %), the physical-limit row of the thesis
corner (0.5 %), the same with jmax 1e6 mm/s^3, and rest-to-rest moves against Ruckig
(skipped with a message if ``ruckig`` is not installed). Then cncinterp, with the tolerance
and exact, over turns of 30-150 degrees, axis-aligned and turned by 45 degrees, at 40 us (the
thesis table, 2.5 mm legs, F7200) and 1 ms (the router, 10 mm legs, F6000). Times in ms.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from corner_oracle import (band_problem, check, fastest, run_timed, square_problem,  # noqa: E402
                           square_time)
from jerk_references import THESIS as THESIS_RIG  # noqa: E402
from jerk_references import moves as ruckig_moves  # noqa: E402
from jerk_references import straight_time  # noqa: E402

THESIS = dict(vmax=[120.0, 120.0], amax=[5000.0, 5000.0], feed=120.0)
ROUTER = dict(vmax=[100.0, 100.0], amax=[1000.0, 1000.0], feed=100.0)
CORNER = [[0.0, 0.0], [2.5, 0.0], [2.5, 2.5]]
LIMIT_MS = {0.1: 74.72, 0.2: 69.63, 0.4: 63.98, 0.8: 58.66}
JERK_MS = {0.1: 80.09, 0.8: 63.75, 0.001: 94.59}
#: Issue 21's Ruckig table, its single moves (jerk_references.moves): (name, displacement mm,
#: limits, feed mm/s, jmax, Ruckig ms).
MOVES = [(m.name, list(m.legs[0]), THESIS if m.rig is THESIS_RIG else ROUTER, m.feed / 60,
          m.jmax, m.issue_ms) for m in ruckig_moves() if len(m.legs) == 1]


def verdict(got, want, rel):
    ok = abs(got - want) <= rel * want
    return f"{'PASS' if ok else 'FAIL'} ({100 * (got / want - 1):+.3f} %, allowed {100 * rel:g} %)"


def checked(prob, res):
    """The oracle's own check of a result: worst limit ratio and band excess, one line."""
    c = check(prob, res.solution)
    ratio = max(v for k, v in c.items() if k in ("accel", "velocity", "jerk", "speed", "band",
                                                  "visit"))
    return f"limits <= {ratio:.6f} of allowed, region excess {1e6 * c['region_excess_mm']:.2g} nm"


def closed_form(args):
    print("1. closed form: the corner's square, no visit, no feed (issue 22), 2.5 mm, 5000 mm/s^2")
    for tol, want in ((0.1, 76.79), (0.8, 53.67)):
        prob = square_problem(2.5, tol, 5000.0, 120.0)
        res = fastest(prob, args.steps)
        exact = 1e3 * square_time(2.5, tol, 5000.0)
        print(f"   tol {tol} mm: LP {1e3 * res.time_s:.4f} ms, formula {exact:.4f} (issue {want}) "
              f"{verdict(1e3 * res.time_s, exact, 1e-3)}; {res.lps} LPs; {checked(prob, res)}")


def limit_row(args):
    print(f"2. physical limit, thesis corner (2.5 mm legs, F7200, 120 mm/s, 5000 mm/s^2), "
          f"{args.steps} steps, {args.sides}-gons")
    for tol, want in LIMIT_MS.items():
        prob = band_problem(CORNER, tol, sides=args.sides, **THESIS)
        t0 = time.perf_counter()
        res = fastest(prob, args.steps)
        print(f"   tol {tol} mm: {1e3 * res.time_s:.4f} ms (issue {want}) {verdict(1e3 * res.time_s, want, 5e-3)}"
              f"; switch {res.switches[0]}/{args.steps}, {res.lps} LPs, "
              f"{time.perf_counter() - t0:.1f} s; {checked(prob, res)}")
    if not args.quick:
        convergence(args)


def convergence(args):
    print("   convergence in the steps (0.1 mm), with the between-knot allowance and knots only:")
    for between in (True, False):
        times = []
        for n in (args.steps, 2 * args.steps):
            times.append(fastest(band_problem(CORNER, 0.1, sides=args.sides, **THESIS), n,
                                 exact_between=between).time_s)
        print(f"     {'exact between knots' if between else 'knots only':20s} {args.steps}: "
              f"{1e3 * times[0]:.5f} ms, {2 * args.steps}: {1e3 * times[1]:.5f} ms, "
              f"difference {1e6 * (times[0] - times[1]):.2f} us")


def ruckig_time(disp, limits, jmax):
    """Ruckig's time-optimal rest-to-rest duration (s) along the line, or None without
    ruckig (jerk_references.straight_time)."""
    try:
        import ruckig  # noqa: F401
    except ImportError:
        return None
    return straight_time(disp, limits, jmax, limits.get("feed") or math.inf)


def jerk_rows(args):
    model = ("piecewise-linear acceleration, jerk bounded everywhere" if args.jerk_model == "ramp"
             else "piecewise-constant acceleration, |a_i - a_(i-1)| <= jmax h")
    print(f"3. with jerk ({model}), {args.steps} steps")
    steps, jm = args.steps, args.jerk_model
    for tol, want in JERK_MS.items():
        prob = band_problem(CORNER, tol, sides=args.sides, jmax=[1e6, 1e6], **THESIS)
        res = fastest(prob, steps, jerk_model=jm)
        line = (f"   thesis corner jmax 1e6, tol {tol} mm: {1e3 * res.time_s:.4f} ms (issue {want}) "
                f"{verdict(1e3 * res.time_s, want, 5e-3)}")
        if tol < 0.01 and not args.quick:
            fine = fastest(prob, 2 * steps, jerk_model=jm).time_s
            knots = fastest(prob, 2 * steps, exact_between=False, jerk_model=jm).time_s
            line += (f"; at {2 * steps} steps {1e3 * fine:.4f}, knots only {1e3 * knots:.4f}")
        print(line + f"; {checked(prob, res)}")
    if ruckig_time([1.0], {"vmax": [1.0], "amax": [1.0]}, 1.0) is None:
        print("   ruckig is not installed (pip install ruckig): its rows are skipped")
        return
    leg = fastest(band_problem([[0, 0], [2.5, 0]], 1e-3, sides=args.sides, jmax=[1e6, 1e6],
                               **THESIS), steps, jerk_model=jm).time_s
    rk = ruckig_time([2.5, 0.0], THESIS, 1e6)
    print(f"   two exact-stop legs: LP {2e3 * leg:.4f} ms, Ruckig {2e3 * rk:.4f} ms (issue 100.00) "
          f"{verdict(2e3 * leg, 2e3 * rk, 5e-3)}")
    moves = MOVES[1::3] if args.quick else MOVES
    for name, disp, lim, feed, jmax, want in moves:
        limits = dict(lim, feed=feed)
        prob = band_problem([[0, 0], disp], 1e-3, sides=args.sides, jmax=[jmax] * 2, **limits)
        res = fastest(prob, steps, jerk_model=jm)
        rk = 1e3 * ruckig_time(disp, limits, jmax)
        print(f"   {name}, jmax {jmax:g}: LP {1e3 * res.time_s:.4f} ms, Ruckig {rk:.4f} "
              f"(issue {want}) {verdict(1e3 * res.time_s, rk, 5e-3)}")


def corner_points(turn_deg, orient_deg, leg):
    """Polyline (3, 2) mm: ``leg`` along ``orient_deg``, then ``leg`` after a ``turn_deg`` turn."""
    a, b = math.radians(orient_deg), math.radians(orient_deg + turn_deg)
    p1 = leg * np.array([math.cos(a), math.sin(a)])
    return np.array([[0.0, 0.0], p1, p1 + leg * np.array([math.cos(b), math.sin(b)])])


def cncinterp_time(pts, machine, feed_mm_min, tol):
    """cncinterp's cycle time (s) of the two-line program through ``pts`` (mm)."""
    from cncinterp.pipeline.planner import plan_program
    text = (f"G21 G90 G1 X{pts[1][0]:.6f} Y{pts[1][1]:.6f} F{feed_mm_min:g}\n"
            f"X{pts[2][0]:.6f} Y{pts[2][1]:.6f}\nM2")
    lines = list(enumerate(text.splitlines(), start=1))
    return plan_program(lines, machine, None, tolerance=tol, time_only=True)["cycle_time_s"]


def table(args):
    from cncinterp.machine.config import preset
    turns = (30, 90, 150) if args.quick else (30, 60, 90, 120, 150)
    rigs = [("40 us", preset("table5.1"), THESIS, 2.5, 7200),
            ("1 ms", preset("router1k"), ROUTER, 10.0, 6000)]
    print(f"\n4. cncinterp against the oracle ({args.table_steps} steps, {args.sides}-gons); ms")
    print(f"{'servo':6s} {'turn':>4s} {'orient':>6s} {'tol mm':>6s} {'exact':>8s} {'cncinterp':>9s} "
          f"{'oracle':>8s} {'ratio':>6s}  note")
    ratios, slower = [], 0
    for servo, machine, lim, leg, feed in rigs:
        for turn in turns:
            for orient in (0, 45):
                pts = corner_points(turn, orient, leg)
                exact = cncinterp_time(pts, machine, feed, 0.0)
                for tol in args.tolerances:
                    ours = cncinterp_time(pts, machine, feed, tol)
                    res = fastest(band_problem(pts, tol, sides=args.sides, **lim),
                                  args.table_steps)
                    ratio = ours / res.time_s
                    ratios.append(ratio)
                    note = []
                    if ours > exact + 1e-12:
                        slower += 1
                        note.append("tolerance slower than exact")
                    if ratio > 1.01:
                        note.append("over 1 % from the limit")
                    print(f"{servo:6s} {turn:4d} {orient:6d} {tol:6.2f} {1e3 * exact:8.3f} "
                          f"{1e3 * ours:9.3f} {1e3 * res.time_s:8.3f} {ratio:6.3f}  "
                          f"{'; '.join(note)}")
    print(f"ratio cncinterp / oracle: min {min(ratios):.3f}, median {np.median(ratios):.3f}, "
          f"max {max(ratios):.3f}; within 1 %: {sum(r <= 1.01 for r in ratios)}/{len(ratios)}; "
          f"tolerance slower than exact: {slower}")


def program_time(pts, machine, feed_mm_min, tol):
    """cncinterp's cycle time (s) of the G1 polyline through ``pts`` (mm) from its first point."""
    from cncinterp.pipeline.planner import plan_program
    moves = [f"X{x - pts[0][0]:.6f} Y{y - pts[0][1]:.6f}" for x, y in pts[1:]]
    text = "\n".join([f"G21 G90 G1 {moves[0]} F{feed_mm_min:g}", *moves[1:], "M2"])
    lines = list(enumerate(text.splitlines(), start=1))
    return plan_program(lines, machine, None, tolerance=tol, time_only=True)["cycle_time_s"]


def multi_corner(args):
    """A square and a star, one switch knot per corner, against cncinterp (thesis table)."""
    from cncinterp.machine.config import preset
    machine = preset("table5.1")
    square = [[0, 0], [2.5, 0], [2.5, 2.5], [0, 2.5], [0, 0]]
    star = [[5 * math.cos(math.pi / 2 + k * 4 * math.pi / 5),
             5 * math.sin(math.pi / 2 + k * 4 * math.pi / 5)] for k in range(6)]
    steps_per_leg = max(20, args.table_steps // 2)
    print(f"\n5. multi-corner, thesis table, F7200, {steps_per_leg} steps per leg; ms")
    print(f"{'path':18s} {'tol mm':>6s} {'exact':>8s} {'cncinterp':>9s} {'oracle':>8s} {'ratio':>6s}")
    for name, pts in (("square 2.5 mm", square), ("star {5/2} r 5 mm", star)):
        pts = np.asarray(pts, float)
        exact = program_time(pts, machine, 7200, 0.0)
        for tol in (0.1, 0.8):
            ours = program_time(pts, machine, 7200, tol)
            res = fastest(band_problem(pts, tol, sides=args.sides, **THESIS),
                          steps_per_leg * (len(pts) - 1))
            print(f"{name:18s} {tol:6.2f} {1e3 * exact:8.3f} {1e3 * ours:9.3f} "
                  f"{1e3 * res.time_s:8.3f} {ours / res.time_s:6.3f}  ({res.lps} LPs)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps, a reduced table")
    ap.add_argument("--steps", type=int, help="LP steps per motion (default 200, quick 100)")
    ap.add_argument("--table-steps", type=int,
                    help="LP steps in the cncinterp table (default 100, quick 60)")
    ap.add_argument("--sides", type=int, default=128,
                    help="sides of the polygons inscribed in circles (default 128)")
    ap.add_argument("--tolerances", type=lambda s: [float(x) for x in s.split(",")],
                    help="table tolerances, mm, comma-separated (default 0.01,0.1,0.4,0.8)")
    ap.add_argument("--only", choices=("checks", "table"), help="run one part only")
    ap.add_argument("--multi", action="store_true",
                    help="also a square and a star, one switch knot per corner (minutes)")
    ap.add_argument("--jerk-model", choices=("ramp", "step"), default="ramp",
                    help="jerk checks: continuous piecewise-linear acceleration (default) or "
                         "piecewise-constant acceleration with |a_i - a_(i-1)| <= jmax h")
    args = ap.parse_args(argv)
    args.steps = args.steps or (100 if args.quick else 200)
    args.table_steps = args.table_steps or (60 if args.quick else 100)
    args.tolerances = args.tolerances or ([0.1, 0.8] if args.quick else [0.01, 0.1, 0.4, 0.8])
    checks, rows = args.only != "table", args.only != "checks"
    run_timed([(checks, closed_form), (checks, limit_row), (checks, jerk_rows), (rows, table),
               (rows and args.multi, multi_corner)], args)


if __name__ == "__main__":
    main()
