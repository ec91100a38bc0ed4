"""The thesis corner with jerk limits (issue 21): the LP oracle's least time, checked against
Ruckig and the issue's figures, and cncinterp's plan against it.

    pip install -e '.[bench]'                      # ruckig
    python benchmarks/jerk_optimality.py           # 200 LP steps, about a minute
    python benchmarks/jerk_optimality.py --steps 400 --jerk-model step
    python benchmarks/jerk_optimality.py --only corner --convergence     # a few minutes

The corner: 2.5 mm along X, then 2.5 mm along Y, F7200, 120 mm/s and 5000 mm/s^2 per axis,
jmax 1e6 mm/s^3, 40 us servo period; the band both ways at 0.1 and 0.8 mm, and 1 um for the
exact plan. The oracle (benchmarks/corner_oracle.py, ``corner_time``) gives each axis a
continuous, piecewise-linear acceleration (piecewise-constant jerk), zero at both ends: every
motion it returns is a jerk-limited one, so its time is an upper bound on the least time that
falls to it as the steps grow. Checks: its straight rest-to-rest moves against Ruckig, then the
corner against the issue's 80.09 / 63.75 / 94.59 ms (0.5 %), then cncinterp (``--tolerance``,
a machine TOML with jmax) against the oracle (1 %); then two corners in one stretch, the
oracle against cncinterp with a tolerance and exact. Times in ms.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from corner_oracle import (THESIS_CORNER, THESIS_LIMITS, band_problem, check, run_timed,  # noqa: E402
                           corner_time, fastest)
from jerk_references import THESIS, jerk_note, plan_summary, straight_time  # noqa: E402

JMAX = 1e6                            # mm/s^3
FEED = 7200.0                         # mm/min
#: tolerance (mm) -> the issue's least time (ms); 1 um stands for the exact plan.
ISSUE_MS = {0.1: 80.09, 0.8: 63.75, 0.001: 94.59}
PROGRAM = "G21 G90 G1 X2.5 Y0 F7200\nX2.5 Y2.5\nM2\n"


def pct(got, want):
    return f"{100 * (got / want - 1):+.3f} %"


def ruckig_checks(args):
    """The oracle's straight moves (a leg alone, and a corner that does not turn) and two
    exact-stop legs against Ruckig's time optimum."""
    rk = straight_time((2.5, 0.0), THESIS, JMAX, FEED / 60.0)
    print(f"1. the oracle against Ruckig, 2.5 mm along X, jmax {JMAX:g} ({args.steps} steps, "
          f"{args.jerk_model})")
    leg = [(0.0, 0.0), (2.5, 0.0)]
    for name, pts, tol, factor in (("one leg, 1 um band", leg, 1e-3, 1),
                                   ("a corner that does not turn, 0.01 mm",
                                    [(0.0, 0.0), (1.25, 0.0), (2.5, 0.0)], 0.01, 1),
                                   ("two exact-stop legs (issue: 100.00)", leg, 1e-3, 2)):
        t = factor * corner_time(tol, JMAX, points=pts, steps=args.steps, sides=args.sides,
                                 jerk_model=args.jerk_model)
        print(f"   {name:40s} LP {1e3 * t:9.4f}  Ruckig {1e3 * factor * rk:9.4f}  "
              f"{pct(t, factor * rk)}")


def worst_ratio(prob, res):
    """The oracle's motion checked between its knots (corner_check.check): the largest ratio
    of any axis's velocity, acceleration, jerk, the path speed or a band distance to its
    limit (<= 1 where met)."""
    c = check(prob, res.solution)
    return max(c[k] for k in ("accel", "velocity", "jerk", "speed", "band", "visit"))


def corner_rows(args):
    """The oracle and cncinterp on the thesis corner at each tolerance."""
    print(f"\n2. thesis corner, jmax {JMAX:g} on X and Y: the oracle ({args.steps} steps, "
          f"{args.sides}-gons, {args.jerk_model}) and cncinterp (table5.1 limits + jmax), ms")
    print(f"{'tol mm':>7s} {'oracle':>9s} {'issue':>7s} {'vs issue':>9s} {'cncinterp':>9s} "
          f"{'no jmax':>8s} {'ratio':>6s}  verdict (1 %); jerk")
    for tol, want in ISSUE_MS.items():
        t0 = time.perf_counter()
        prob = band_problem(THESIS_CORNER, tol, jmax=JMAX, sides=args.sides, **THESIS_LIMITS)
        res = fastest(prob, args.steps, jerk_model=args.jerk_model)
        oracle, worst = res.time_s, worst_ratio(prob, res)
        plan_tol = 0.0 if tol < 0.01 else tol
        summary = plan_summary(PROGRAM, THESIS, JMAX, plan_tol)
        ours = summary["cycle_time_s"]
        free = plan_summary(PROGRAM, THESIS, None, plan_tol)["cycle_time_s"]
        ratio = ours / oracle
        verdict = "PASS" if abs(ratio - 1) <= 0.01 else \
            ("FAIL (below the jerk-limited optimum)" if ratio < 1 else "FAIL")
        label = f"{tol:g}" if plan_tol else "exact"
        print(f"{label:>7s} {1e3 * oracle:9.4f} {want:7.2f} {pct(1e3 * oracle, want):>9s} "
              f"{1e3 * ours:9.3f} {1e3 * free:8.3f} {ratio:6.3f}  {verdict}; "
              f"{jerk_note(summary)}  (oracle's motion: limits, jerk, band "
              f"<= {worst:.6f} of allowed; {time.perf_counter() - t0:.1f} s)")
        allowance = summary.get("exact_corner_tolerance_mm")
        if not plan_tol and allowance:
            own = corner_time(allowance, JMAX, steps=args.steps, sides=args.sides,
                              jerk_model=args.jerk_model)
            print(f"{'':7s} (cncinterp exact keeps corners within {1e3 * allowance:g} um: the "
                  f"oracle there {1e3 * own:.4f} ms, cncinterp / that {ours / own:.3f})")


#: Two corners (an S of three 2.5 mm legs, F7200), as the thesis corner's second leg turns on.
ZIGZAG = ((0.0, 0.0), (2.5, 0.0), (2.5, 2.5), (5.0, 2.5))
ZIGZAG_PROGRAM = "G21 G90 G1 X2.5 Y0 F7200\nX2.5 Y2.5\nX5 Y2.5\nM2\n"


def zigzag_rows(args):
    """The oracle and cncinterp on two corners: a stretch of several corners (issue 21: a
    tolerance must not make it slower than exact)."""
    print(f"\n3. two corners (0,0) (2.5,0) (2.5,2.5) (5,2.5), jmax {JMAX:g}: the oracle and "
          "cncinterp, ms")
    exact = plan_summary(ZIGZAG_PROGRAM, THESIS, JMAX, 0.0)["cycle_time_s"]
    print(f"{'tol mm':>7s} {'oracle':>9s} {'cncinterp':>9s} {'ratio':>6s} {'exact plan':>10s} "
          f"{'vs exact':>8s}")
    for tol in (0.1, 0.8):
        oracle = corner_time(tol, JMAX, points=ZIGZAG, steps=args.steps, sides=args.sides,
                             jerk_model=args.jerk_model)
        ours = plan_summary(ZIGZAG_PROGRAM, THESIS, JMAX, tol)["cycle_time_s"]
        print(f"{tol:7g} {1e3 * oracle:9.4f} {1e3 * ours:9.3f} {ours / oracle:6.3f} "
              f"{1e3 * exact:10.3f} {ours / exact:8.3f}")


def convergence(args):
    """Both jerk models at ``steps`` and twice that: the ramp model falls to the least time
    from above, the stepped one rises to it (by O(h)); its first-order extrapolation
    2 T(2N) - T(N) estimates the least time."""
    n = args.steps
    print(f"\n4. convergence in the steps, thesis corner, jmax {JMAX:g}, ms")
    print(f"{'tol mm':>7s} {'ramp ' + str(n):>10s} {'ramp ' + str(2 * n):>10s} "
          f"{'step ' + str(n):>10s} {'step ' + str(2 * n):>10s} {'extrap.':>9s} {'issue':>7s} "
          f"{'issue vs extrap.':>16s}")
    for tol, want in ISSUE_MS.items():
        t = {(m, k): 1e3 * corner_time(tol, JMAX, steps=k, sides=args.sides, jerk_model=m)
             for m in ("ramp", "step") for k in (n, 2 * n)}
        extrap = 2 * t["step", 2 * n] - t["step", n]
        print(f"{tol:7g} {t['ramp', n]:10.4f} {t['ramp', 2 * n]:10.4f} {t['step', n]:10.4f} "
              f"{t['step', 2 * n]:10.4f} {extrap:9.4f} {want:7.2f} {pct(want, extrap):>16s}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200, help="LP steps (default 200)")
    ap.add_argument("--sides", type=int, default=128,
                    help="sides of the polygons inscribed in circles (default 128)")
    ap.add_argument("--jerk-model", choices=("ramp", "step"), default="ramp",
                    help="the oracle's jerk: continuous piecewise-linear acceleration "
                         "(default, achievable) or piecewise-constant acceleration with "
                         "|a_i - a_(i-1)| <= jmax h (undercuts the optimum by O(h))")
    ap.add_argument("--only", choices=("ruckig", "corner"), help="run one part only")
    ap.add_argument("--convergence", action="store_true",
                    help="also both jerk models at --steps and twice that (minutes)")
    args = ap.parse_args(argv)
    corners = args.only != "ruckig"
    run_timed([(args.only != "corner", ruckig_checks), (corners, corner_rows),
               (corners, zigzag_rows), (args.convergence, convergence)], args)


if __name__ == "__main__":
    main()
