"""Checks of the corner oracle's motions (benchmarks/corner_oracle.py), independent of the LP:
the accelerations re-integrated exactly, and the limits, the band both ways and the end sampled
inside every step. Positions mm, velocities mm/s, accelerations mm/s^2, jerks mm/s^3.

    from corner_check import check
    check(problem, result.solution)      # {"accel": 0.99999, "band": 1.0, ...}: <= 1 is met
"""

from __future__ import annotations

import numpy as np

try:                                         # run from benchmarks/ or with it on sys.path
    from corner_geometry import segment_distance
except ImportError:                          # imported as benchmarks.corner_check
    from benchmarks.corner_geometry import segment_distance


def integrate(sol, start):
    """Knot positions (d, N+1) mm and velocities (d, N+1) mm/s integrated exactly from rest
    at ``start`` from the solution's accelerations alone (a check of the LP's dynamics)."""
    h, a = sol.time_s / sol.steps, sol.a
    dv = h * (a[:, :-1] + a[:, 1:]) / 2 if sol.ramp else h * a
    v = np.concatenate([np.zeros((a.shape[0], 1)), np.cumsum(dv, axis=1)], axis=1)
    dp = h * v[:, :-1] + (h * h * (2 * a[:, :-1] + a[:, 1:]) / 6 if sol.ramp else h * h * a / 2)
    p = np.asarray(start, float)[:, None] + np.concatenate(
        [np.zeros((a.shape[0], 1)), np.cumsum(dp, axis=1)], axis=1)
    return p, v


def check(problem, sol, per_step=16):
    """How the motion meets the limits, sampled ``per_step`` times per step: ratios to the
    limit (<= 1 means met) of the axis accelerations, velocities, jerks, the path speed, the
    distance from the polyline and from each inner vertex, the miss of the end (mm) and how far
    the knots lie from the exact integral of the accelerations (``integrate``)."""
    t, p, v, a = sol.sample(per_step)
    h = sol.time_s / sol.steps
    rp, rv = integrate(sol, problem.points[0])
    out = {"accel": float(np.max(np.abs(a) / problem.amax[:, None])),
           "velocity": float(np.max(np.abs(v) / problem.vmax[:, None])),
           "end_mm": float(np.max(np.abs(p[:, -1] - problem.points[-1]))),
           "end_speed": float(np.max(np.abs(v[:, -1]))),
           "integration_mm": float(np.max(np.abs(rp - sol.p))),
           "integration_mm_s": float(np.max(np.abs(rv - sol.v)))}
    if problem.jmax is not None:
        da = np.abs(np.diff(sol.a, axis=1, prepend=0.0, append=0.0)) if not sol.ramp else \
            np.abs(np.diff(sol.a, axis=1))
        out["jerk"] = float(np.max(da / (problem.jmax[:, None] * h)))
    if problem.feed:
        out["speed"] = float(np.max(np.linalg.norm(v, axis=0)) / problem.feed)
    edges = [0, *sol.switches, sol.steps]
    step = np.minimum((t / h).astype(int), sol.steps - 1)
    worst = 0.0
    for leg, poly in enumerate(problem.legs):
        inside = (step >= edges[leg]) & (step < edges[leg + 1])
        worst = max(worst, float(np.max(poly.normals @ p[:, inside] - poly.offsets[:, None],
                                        initial=-np.inf)))
    out["region_excess_mm"] = worst
    if problem.tol:
        pts = problem.points
        dist = np.min([segment_distance(p, a0, b0) for a0, b0 in zip(pts[:-1], pts[1:])], axis=0)
        out["band"] = float(np.max(dist) / problem.tol)
        out["visit"] = max((float(np.min(np.linalg.norm(p - b[:, None], axis=0))) / problem.tol
                            for b in pts[1:-1]), default=0.0)
    return out
