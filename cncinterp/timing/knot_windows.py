"""The window of a knot: the duration W(a, b) (s) over which the velocity changes at the knot
between sample times a = dt_i and b = dt_{i+1} (s), for each of motion_types' kinds, and
the least change of (a, b) that puts a knot within the limits where W is piecewise in them.

With q = dX / amax (s^2) per axis, the acceleration at knot i is

    mean window (4.7):  a_i = 2 (dX_{i+1}/dt_{i+1} - dX_i/dt_i) / (dt_i + dt_{i+1})
    ramp window:        a_i =   (dX_{i+1}/dt_{i+1} - dX_i/dt_i) / min(dt_i, dt_{i+1})

The mean window is the thesis's parabola. The ramp window is what the constant-period output
uses (resample.py, ramps.py): the velocity changes linearly over a ramp of width
min(dt_i, dt_{i+1}) centred on the knot, which keeps every position exact (no drift) and
makes a_i the true acceleration of the output. Around an exact corner (EDGE_IN ... WIDE, with
or without CURVED) a flank's outer ramp takes its share (``EDGE_SHARE``) of it and the
corner's ramp the rest: there the rules of knot_rules.py have no closed form, and
``solve_searched`` finds the least change by search.
"""

from __future__ import annotations

import numpy as np

from .. import portable_math as pm
from ..jit import kernel
from .kinds import CURVED, EDGE, EDGE_IN, EDGE_OUT, HALF_NEXT, HALF_PREV, MEAN, RAMP

#: The share of an exact corner's flank that the ramp at its outer end may take (EDGE_IN,
#: EDGE_OUT, EDGE); the corner's ramp (WIDE) takes the rest. On a curve a flank is a chord,
#: which turns from the curve's tangent by curvature * length / 2 at its outer end: the half
#: share passes that turn at the curve's own centripetal speed, sqrt(2 s amax / kappa).
#: 0.25 took benchmarks/optimality.py's rotated corner from 1.013 to 1.003 of the optimum
#: (a67f1cd). Defined here, beside the kernels that read them (``window``, ``_least_along``):
#: numba's cache only sees this file.
EDGE_SHARE = 0.25
CURVED_EDGE_SHARE = 0.5
#: The corner kinds' two-axis search (``_best_ray``) runs only where the single directions
#: raise a + b by more than this share: it could save less than that of a smaller raise
#: (hsm_pocket exact keeps 21.506 s with it and costs 0.95 s of CPU, 0.91-0.97 without the
#: search, 2956411).
RAY_SKIP = 1e-3


def ramp_widths(a, b, kind):
    """``window`` over arrays, for the kinds of a ramp centred on its knot (RAMP, and
    EDGE_IN ... WIDE with or without CURVED): the ramp width (s) of each knot between sample
    times ``a`` and ``b`` (s)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    kind = np.broadcast_to(kind, a.shape)
    width = np.array(np.minimum(a, b), dtype=float)   # an array even for scalars: written below
    for i in np.flatnonzero(kind >= EDGE_IN):      # the few knots around exact corners:
        # window's Python function gives the kernel's bits, without a dispatcher to load
        width.flat[i] = window.py_func(float(a.flat[i]), float(b.flat[i]), int(kind.flat[i]))
    return width


@kernel
def window(a, b, kind):
    """Duration (s) over which the velocity changes at a knot (motion_types' kinds)."""
    if kind == MEAN:
        return 0.5 * (a + b)
    if kind == RAMP:
        return min(a, b)
    if kind == HALF_PREV:
        return 0.5 * a
    if kind == HALF_NEXT:
        return 0.5 * b
    share = EDGE_SHARE if kind < EDGE_IN + CURVED else CURVED_EDGE_SHARE
    base = kind if kind < EDGE_IN + CURVED else kind - CURVED
    if base == EDGE_IN:
        return min(a, share * b)
    if base == EDGE_OUT:
        return min(share * a, b)
    if base == EDGE:
        return share * min(a, b)
    return (2.0 - share) * min(a, b)       # WIDE


@kernel
def knot_ratio(a, b, x0, x1, inv_amax, kind):
    """Largest |acceleration| / amax over the axes at a knot (1 means on the limit)."""
    w = window(a, b, kind)
    worst = 0.0
    for j in range(x0.shape[0]):
        g = abs((x1[j] / b - x0[j] / a) * inv_amax[j] / w)
        if g > worst:
            worst = g
    return worst


@kernel
def _roots(qa, qb, qc, out, n):
    """Append the positive real roots of qa x^2 + qb x + qc = 0 to ``out[n:]``; new n."""
    if qa == 0.0:
        if qb != 0.0 and -qc / qb > 0.0:
            out[n] = -qc / qb
            n += 1
        return n
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return n
    sq = np.sqrt(disc)
    q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)    # no cancellation
    for r in (q / qa, qc / q if q != 0.0 else 0.0):
        if r > 0.0:
            out[n] = r
            n += 1
    return n


@kernel
def _least_along(a, b, x0, x1, inv_amax, kind, mode):
    """Least x at which the knot is within the limits when ``mode`` moves the times: 0 b = x
    (a kept), 1 a = x (b kept), 2 a = b = x, 3 (a, b) scaled by x; inf if none. On every
    piece of the window W (a multiple of a or of b, affine in x) the edge of an axis's
    feasible set is a root of a quadratic, so the least feasible x is the start or one of
    those roots: each is tried in increasing order."""
    d = x0.shape[0]
    ka, kb = (0.0, 1.0) if mode == 0 else (1.0, 0.0) if mode == 1 else \
        (1.0, 1.0) if mode == 2 else (a, b)
    start = b if mode == 0 else a if mode == 1 else max(a, b) if mode == 2 else 1.0
    # a(x) = ka x (or a), b(x) = kb x (or b); W = f a(x) or f b(x) on each piece
    av = (ka, 0.0) if ka != 0.0 else (0.0, a)
    bv = (kb, 0.0) if kb != 0.0 else (0.0, b)
    cand = np.empty(1 + 10 * d * 4)
    cand[0] = start
    n = 1
    for j in range(d):
        q0, q1 = x0[j] * inv_amax[j], x1[j] * inv_amax[j]
        for f in (1.0, EDGE_SHARE, 2.0 - EDGE_SHARE, CURVED_EDGE_SHARE,
                  2.0 - CURVED_EDGE_SHARE):
            for al, be in ((f * av[0], f * av[1]), (f * bv[0], f * bv[1])):
                if mode == 0:         # |q1/x - c| <= W: al x^2 + (be -+ c) x -+ q1 >= 0
                    c = q0 / a
                    n = _roots(al, be + c, -q1, cand, n)
                    n = _roots(al, be - c, q1, cand, n)
                elif mode == 1:       # |c - q0/x| <= W
                    c = q1 / b
                    n = _roots(al, be - c, q0, cand, n)
                    n = _roots(al, be + c, -q0, cand, n)
                else:                 # |D| / x <= W
                    n = _roots(al, be, -abs(q1 / kb - q0 / ka), cand, n)
    xs = np.sort(cand[:n])
    for i in range(n):
        x = xs[i] * (1.0 + 1e-11)
        if x < start:
            continue
        ta = ka * x if ka != 0.0 else a
        tb = kb * x if kb != 0.0 else b
        if knot_ratio(ta, tb, x0, x1, inv_amax, kind) <= 1.0 + 1e-12:
            return x
    return np.inf


@kernel
def solve_searched(a, b, x0, x1, inv_amax, kind):
    """solve_knot for the kinds around an exact corner (EDGE_IN ... WIDE, + CURVED), whose
    window is piecewise in the times: the cheapest of raising b alone (2x), a alone (2xb),
    both to one time (2xc) and both in proportion, each the least change along its direction
    (``_least_along``), and of the rays a = r b for two axes in conflict (2xy, ``_best_ray``;
    least to within its search, checked against a brute-force grid in the tests)."""
    if knot_ratio(a, b, x0, x1, inv_amax, kind) <= 1.0 + 1e-12:
        return a, b
    best_a, best_b = np.inf, np.inf
    for mode in range(4):
        x = _least_along(a, b, x0, x1, inv_amax, kind, mode)
        if x == np.inf:
            continue
        ta = a if mode == 0 else x if mode < 3 else a * x
        tb = b if mode == 1 else x if mode < 3 else b * x
        if ta + tb < best_a + best_b:
            best_a, best_b = ta, tb
    if best_a + best_b <= (a + b) * (1.0 + RAY_SKIP):
        return best_a, best_b        # a small raise: the rays could save little of it
    return _best_ray(a, b, x0, x1, inv_amax, kind, best_a, best_b)


@kernel
def _on_ray(a, b, x0, x1, inv_amax, kind, r):
    """The cheapest point (r s, s) >= (a, b) of the ray a = r b within the limits: these
    windows are homogeneous (every acceleration scales as 1/s^2 with both times), so the
    knot is within them from s = sqrt(ratio at (r, 1)) on (2xy, 4.29-4.30). Returns
    (r s, s)."""
    s = max(a / r, b, np.sqrt(knot_ratio(r, 1.0, x0, x1, inv_amax, kind)) * (1.0 + 1e-12))
    return r * s, s


@kernel
def _ray_cost(a, b, x0, x1, inv_amax, kind, u):
    """a + b (s) of ``_on_ray`` on the ray r = exp(u), as s (r + 1)."""
    r = pm.exp(u)
    return _on_ray(a, b, x0, x1, inv_amax, kind, r)[1] * (r + 1.0)


@kernel
def _best_ray(a, b, x0, x1, inv_amax, kind, best_a, best_b):
    """Two axes in conflict (2xy): the cheapest ray a = r b, from the best of the single
    directions, the rays on which an axis keeps its velocity (r = x0_j / x1_j) and a log
    grid around a / b, each refined by golden-section search on log r; the cheaper of that
    and (best_a, best_b)."""
    d = x0.shape[0]
    base = pm.log(a / b)
    cands = np.empty(d + 2 + 33)
    n = 0
    if best_a < np.inf:
        cands[n] = pm.log(best_a / best_b)
        n += 1
    cands[n] = base
    n += 1
    for j in range(d):
        if x0[j] * x1[j] > 0.0:
            cands[n] = pm.log(x0[j] / x1[j])
            n += 1
    for k in range(33):
        cands[n] = base - 8.0 + 0.5 * k
        n += 1
    cost, at = np.inf, 0.0
    for i in range(n):
        c = _ray_cost(a, b, x0, x1, inv_amax, kind, cands[i])
        if c < cost:
            cost, at = c, cands[i]
    lo, hi = at - 0.5, at + 0.5
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    for _ in range(40):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if _ray_cost(a, b, x0, x1, inv_amax, kind, m1) < \
                _ray_cost(a, b, x0, x1, inv_amax, kind, m2):
            hi = m2
        else:
            lo = m1
    for u in (at, 0.5 * (lo + hi)):
        ta, tb = _on_ray(a, b, x0, x1, inv_amax, kind, pm.exp(u))
        if _ray_cost(a, b, x0, x1, inv_amax, kind, u) < best_a + best_b and \
                knot_ratio(ta, tb, x0, x1, inv_amax, kind) <= 1.0 + 1e-12:
            best_a, best_b = max(ta, a), max(tb, b)
    return best_a, best_b
