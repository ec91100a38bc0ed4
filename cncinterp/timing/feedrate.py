"""Feedrate modulation (thesis, chapter 4): keep the position increments, choose a sample time
for each so that at every knot one axis sits on its velocity or acceleration limit.

Notation follows the thesis: increment i is dX_i (vector, mm) with sample time dt_i (s); knot i
joins increments i and i+1. With q = dX / amax (s^2) per axis, the acceleration at knot i is

    mean window (4.7):  a_i = 2 (dX_{i+1}/dt_{i+1} - dX_i/dt_i) / (dt_i + dt_{i+1})
    ramp window:        a_i =   (dX_{i+1}/dt_{i+1} - dX_i/dt_i) / min(dt_i, dt_{i+1})

The mean window is the thesis's parabola. The ramp window is what the constant-period output
uses (resample.py): the velocity changes linearly over a ramp of width min(dt_i, dt_{i+1})
centred on the knot, which keeps every position exact (no drift) and makes a_i the true
acceleration of the output. Both share the rules below; only the closed-form roots differ.

Rules (thesis names), applied at each knot with a = dt_i, b = dt_{i+1}, sample times only ever
increased:
  1xy  velocity: dt_i >= max(|dX_i,j| / vmax_j, |dX_i| / feed, ...), the largest least time of
       the stage's velocity constraints (constraints.py)
  2x   acceleration of an axis: raise b (4.12, corrected in NOTES.md)
  2xb  deceleration of an axis: raise a (4.14 corrected: 4.12 with the increments swapped)
  2xc  reversal of an axis: a = b = sqrt(|dX_{i+1} - dX_i| / amax)          (4.16)
  2xy  two axes in conflict (one needs b, the other a): both rules alternate to their common
       least solution; the ray scaling of the thesis's proof (4.29, 4.30) is the fallback
  3x   backtracking: whenever a rises, knot i-1 is checked again, and so on backwards, which
       stops by itself within the stopping distance (4.18, 4.19, 4.32).

``FeedrateStage`` streams: increments go in, and leave once they are farther than the
stopping distance behind the newest one (or behind a full stop), so memory is bounded by the
look-ahead window, not by the program.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import portable_math as pm
from .constraints import least_times
from ..jit import kernel
from .kinds import CURVED, EDGE, EDGE_IN, EDGE_OUT, HALF_NEXT, HALF_PREV, MEAN, RAMP
from .records import Record, Timed
from ..portable_math import row_norms

# Relative amount by which a sample time must grow to count as a change.
_GROW = 1e-12
#: The share of an exact corner's flank that the ramp at its outer end may take (EDGE_IN,
#: EDGE_OUT, EDGE); the corner's ramp (WIDE) takes the rest. On a curve a flank is a chord,
#: which turns from the curve's tangent by curvature * length / 2 at its outer end: the half
#: share passes that turn at the curve's own centripetal speed, sqrt(2 s amax / kappa).
#: 0.25 took benchmarks/optimality.py's rotated corner from 1.013 to 1.003 of the optimum
#: (a67f1cd). Defined here, beside the kernels that read them: numba's cache only sees this
#: file.
EDGE_SHARE = 0.25
CURVED_EDGE_SHARE = 0.5
#: The corner kinds' two-axis search (``_best_ray``) runs only where the single directions
#: raise a + b by more than this share: it could save less than that of a smaller raise
#: (hsm_pocket exact keeps 21.506 s with it and costs 0.95 s of CPU, 0.91-0.97 without the
#: search, 2956411).
RAY_SKIP = 1e-3
#: The thesis's windows, whose start from rest has a zero increment of time 0 before it.
THESIS_KINDS = (MEAN, HALF_PREV, HALF_NEXT)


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
def _stable_root(p, c):
    """Positive root of x^2 + p x - c = 0 for c >= 0, without cancellation."""
    disc = np.sqrt(p * p + 4.0 * c)
    if p >= 0.0:
        return 2.0 * c / (p + disc) if c > 0.0 else 0.0
    return 0.5 * (disc - p)


@kernel
def _root_next(a, q0, q1, kind):
    """Least b with q1/b - q0/a <= W(a, b), for q1 > 0 and a^2 > -q0 (rule 2x, 2xc)."""
    if kind == MEAN:
        # a b^2 + (a^2 + 2 q0) b - 2 a q1 = 0  (4.12)
        return _stable_root(a + 2.0 * q0 / a, 2.0 * q1)
    if kind == RAMP:
        b = _stable_root(q0 / a, q1)        # branch b <= a: b^2 + (q0/a) b - q1 = 0
        if b <= a:
            return b
        return q1 * a / (a * a + q0)        # branch b >= a: q1/b <= a + q0/a
    if kind == HALF_PREV:
        den = q0 / a + 0.5 * a
        return q1 / den if den > 0.0 else np.inf
    return _stable_root(2.0 * q0 / a, 2.0 * q1)   # b^2/2 + (q0/a) b - q1 = 0


@kernel
def _root_prev(b, p0, p1, kind):
    """Least a with p0/a - p1/b <= W(a, b), for p0 > 0 and p1 >= 0 (rule 2xb)."""
    if kind == MEAN:
        # b a^2 + (b^2 + 2 p1) a - 2 b p0 = 0  (4.14 corrected)
        return _stable_root(b + 2.0 * p1 / b, 2.0 * p0)
    if kind == RAMP:
        a = _stable_root(p1 / b, p0)
        if a <= b:
            return a
        return p0 * b / (b * b + p1)
    if kind == HALF_PREV:
        return _stable_root(2.0 * p1 / b, 2.0 * p0)
    return p0 / (p1 / b + 0.5 * b)


@kernel
def _reversal_time(q0, q1, kind):
    """Equal sample times a = b that put the knot on the limit (4.16 for a reversal)."""
    d = max(q1 - q0, 0.0)
    if kind == MEAN or kind == RAMP:
        return np.sqrt(d)
    return np.sqrt(2.0 * d)


@kernel
def _knot_ratio(a, b, x0, x1, inv_amax, kind):
    """Largest |acceleration| / amax over the axes at a knot (1 means on the limit)."""
    w = window(a, b, kind)
    worst = 0.0
    for j in range(x0.shape[0]):
        g = abs((x1[j] / b - x0[j] / a) * inv_amax[j] / w)
        if g > worst:
            worst = g
    return worst


@kernel
def _axis_ratio(a, b, x0, x1, inv_amax, kind):
    """|acceleration| / amax of one axis at a knot."""
    return abs((x1 / b - x0 / a) * inv_amax / window(a, b, kind))


@kernel
def _corner(ja, jb, x0, x1, inv_amax, kind):
    """Rule 2xy: the times at which axis ``ja`` (that needs a longer dt_i) and axis ``jb``
    (that needs a longer dt_{i+1}) are both on their limit. Every acceleration scales as
    1/s^2 when both times scale by s (4.29, 4.30), so along a ray a = r b the binding scale is
    sqrt(ratio); bisection on r finds the ray where the two axes bind together. Returns
    (-1, -1) when no such ray exists (a longer dt_i helps both axes, as in the half windows)."""
    lo, hi = -30.0, 30.0                      # log r
    for edge in (lo, hi):
        r = pm.exp(edge)
        ga = _axis_ratio(r, 1.0, x0[ja], x1[ja], inv_amax[ja], kind)
        gb = _axis_ratio(r, 1.0, x0[jb], x1[jb], inv_amax[jb], kind)
        if (edge == lo and ga < gb) or (edge == hi and ga > gb):
            return -1.0, -1.0                 # no true conflict: one axis dominates
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        r = pm.exp(mid)
        ga = _axis_ratio(r, 1.0, x0[ja], x1[ja], inv_amax[ja], kind)
        gb = _axis_ratio(r, 1.0, x0[jb], x1[jb], inv_amax[jb], kind)
        if ga > gb:
            lo = mid                          # axis ja dominates: a must grow relative to b
        else:
            hi = mid
    r = pm.exp(0.5 * (lo + hi))
    s = np.sqrt(max(_axis_ratio(r, 1.0, x0[ja], x1[ja], inv_amax[ja], kind),
                    _axis_ratio(r, 1.0, x0[jb], x1[jb], inv_amax[jb], kind)))
    return r * s, s


@kernel
def solve_knot(a, b, x0, x1, inv_amax, kind):
    """Least sample times (a', b') >= (a, b) that keep every axis within amax at the knot
    joining increments x0 (time a) and x1 (time b). Returns (a', b')."""
    if kind >= EDGE_IN:
        return _solve_searched(a, b, x0, x1, inv_amax, kind)
    rows = np.empty((2, x0.shape[0]))
    rows[0] = x0
    rows[1] = x1
    return _solve_rows(a, b, rows, 0, inv_amax, kind)


@kernel
def _solve_rows(a, b, dx, k, inv_amax, kind):
    """solve_knot for the kinds below EDGE_IN at the knot between rows k (time a) and k + 1
    (time b) of ``dx`` (mm), read in place: no row is copied or sliced unless two axes are
    in conflict. Returns (a', b') s."""
    for _ in range(64):
        na, nb = a, b
        ok = True
        w = window(a, b, kind)
        need_a, need_b = -1, -1              # axes that ask only for a longer a (or b)
        grow_a, grow_b = 0.0, 0.0
        for j in range(dx.shape[1]):
            q0 = dx[k, j] * inv_amax[j]
            q1 = dx[k + 1, j] * inv_amax[j]
            g = (q1 / b - q0 / a) / w
            if abs(g) <= 1.0 + 1e-12:
                continue
            ok = False
            if g < 0.0:                 # orient the change of velocity to be positive
                q0, q1 = -q0, -q1
            if q1 > 0.0 and q0 >= 0.0:  # 2x: the axis speeds up into increment i+1
                ca, cb = a, _root_next(a, q0, q1, kind)
            elif q1 <= 0.0:             # 2xb: the axis slows down (q0 < q1 <= 0)
                ca, cb = _root_prev(b, -q0, -q1, kind), b
            else:                       # 2xc: reversal (q0 < 0 < q1)
                t_rev = _reversal_time(q0, q1, kind)
                if a >= t_rev:
                    ca, cb = a, _root_next(a, q0, q1, kind)
                else:
                    ca, cb = max(a, t_rev), max(b, t_rev)
            if kind != MEAN:
                # The window of these kinds grows with the other sample time too: the
                # equal-times solution (the form of 4.16) may cost less in total.
                t = max(a, b, _reversal_time(q0, q1, kind))
                if 2.0 * t < ca + cb:
                    ca, cb = t, t
            if ca > a and cb <= b and ca - a > grow_a:
                need_a, grow_a = j, ca - a
            if cb > b and ca <= a and cb - b > grow_b:
                need_b, grow_b = j, cb - b
            na = max(na, ca)
            nb = max(nb, cb)
        if ok:
            return a, b
        if need_a >= 0 and need_b >= 0:
            # 2xy: one axis asks for a longer dt_i, another for a longer dt_{i+1}; raising
            # both by their own rule would overshoot.
            ca, cb = _corner(need_a, need_b, dx[k], dx[k + 1], inv_amax, kind)
            if ca > 0.0:
                na, nb = max(a, ca), max(b, cb)
                if na == a and nb == b:
                    na, nb = a * (1 + 1e-9), b * (1 + 1e-9)
        a, b = na, nb
    # Fallback (thesis 4.29-4.30): scaling both times by s divides every acceleration by s^2.
    s = np.sqrt(_knot_ratio(a, b, dx[k], dx[k + 1], inv_amax, kind)) * (1.0 + 1e-12)
    if s > 1.0:
        a *= s
        b *= s
    return a, b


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
        if _knot_ratio(ta, tb, x0, x1, inv_amax, kind) <= 1.0 + 1e-12:
            return x
    return np.inf


@kernel
def _solve_searched(a, b, x0, x1, inv_amax, kind):
    """solve_knot for the kinds around an exact corner (EDGE_IN ... WIDE, + CURVED), whose
    window is piecewise in the times: the cheapest of raising b alone (2x), a alone (2xb),
    both to one time (2xc) and both in proportion, each the least change along its direction
    (``_least_along``), and of the rays a = r b for two axes in conflict (2xy, ``_best_ray``;
    least to within its search, checked against a brute-force grid in the tests)."""
    if _knot_ratio(a, b, x0, x1, inv_amax, kind) <= 1.0 + 1e-12:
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
    s = max(a / r, b, np.sqrt(_knot_ratio(r, 1.0, x0, x1, inv_amax, kind)) * (1.0 + 1e-12))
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
                _knot_ratio(ta, tb, x0, x1, inv_amax, kind) <= 1.0 + 1e-12:
            best_a, best_b = max(ta, a), max(tb, b)
    return best_a, best_b


@kernel
def rest_time(x, inv_amax, kind):
    """Least sample time (s) of an increment that starts or ends at rest: the window is the
    half increment next to the stop (MEAN: the thesis's zero increment with dt = 0) or the
    whole increment (RAMP)."""
    worst = 0.0
    for j in range(x.shape[0]):
        q = abs(x[j]) * inv_amax[j]
        if q > worst:
            worst = q
    return np.sqrt(q_scale(kind) * worst)


@kernel
def q_scale(kind):
    """2 for the thesis's windows (THESIS_KINDS: a zero increment of time 0 before a start),
    1 for the ramps, whose window at rest is the whole increment."""
    return 2.0 if kind in THESIS_KINDS else 1.0


@kernel
def _within(a, b, dx, k, inv_amax, kind):
    """Whether the knot between rows k and k + 1 of ``dx`` (mm; times a, b s) passes
    _solve_rows' first check (the same arithmetic), which then returns (a, b) unchanged."""
    w = window(a, b, kind)
    for j in range(dx.shape[1]):
        g = (dx[k + 1, j] * inv_amax[j] / b - dx[k, j] * inv_amax[j] / a) / w
        if not abs(g) <= 1.0 + 1e-12:     # (a NaN fails, as there)
            return False
    return True


@kernel
def optimize(dx, dt, rest_after, kinds, inv_amax, lo, start):
    """Apply the chapter-4 rules in place to the knots from ``start`` on.

    dx: (n, d) increments (mm); dt: (n,) sample times (s), only ever increased; rest_after: (n,)
    True where increment i ends at rest (its knot is a full stop); kinds: (n,) window kind of
    knot i. Sample times below index ``lo`` are frozen (already sent on). Returns (next knot to
    process, number of times the backtracking wanted to change a frozen sample time).
    """
    n = dx.shape[0]
    overflow = 0
    front = start            # first knot never solved so far
    k = start
    while k < n:
        b_grew = False
        if rest_after[k]:
            a = rest_time(dx[k], inv_amax, kinds[k])
        else:
            if k + 1 >= n:
                break                    # knot k waits for increment k+1
            a, b = dt[k], dt[k + 1]
            if kinds[k] >= EDGE_IN:
                a, b = _solve_searched(a, b, dx[k], dx[k + 1], inv_amax, kinds[k])
            elif not _within(a, b, dx, k, inv_amax, kinds[k]):
                a, b = _solve_rows(a, b, dx, k, inv_amax, kinds[k])
            if b > dt[k + 1] * (1.0 + _GROW):
                dt[k + 1] = b
                b_grew = True
        a_grew = False
        if a > dt[k] * (1.0 + _GROW):
            if k < lo:
                overflow += 1            # a frozen sample time would have to rise
            else:
                dt[k] = a
                a_grew = True
        if k + 1 > front:
            front = k + 1
        if a_grew and k > 0 and not rest_after[k - 1]:
            if b_grew:
                front = k + 1            # knot k+1 was solved with the old dt_{k+1}
            k -= 1                       # 3x: dt_k rose, so knot k-1 must be checked again
        elif b_grew:
            k += 1                       # dt_{k+1} rose: knot k+1 must be checked again
        else:
            k = front
    return k, overflow


@kernel
def _final_rows(length, dt_start, rest_after, done, window_mm, inv_amax_max):
    """The final rows of a feedrate stage's buffer (length mm, dt_start s, rest_after), with
    ``done`` knots processed: one past the last processed full stop, or past the last
    increment (but for the last 16 processed) whose path to the end (mm, summed from the
    end as np.cumsum of the reversed lengths) exceeds the backtracking's reach."""
    cut = 0
    for i in range(min(done, len(rest_after)) - 1, -1, -1):
        if rest_after[i]:
            cut = i + 1
            break
    # The backtracking reaches at most the stopping distance from the speeds in the
    # buffer (4.18, 4.19): sample times only grow, so length / dt_start bounds them.
    v = -np.inf
    for i in range(len(length)):
        r = length[i] / dt_start[i]
        if r > v or r != r:               # as np.max: a NaN wins
            v = r
            if v != v:
                break
    far = 1.5 * v * v * inv_amax_max / 2.0 + 1e-6
    reach = far if far < window_mm else window_mm
    tail = 0.0
    for i in range(len(length) - 1, -1, -1):
        tail += length[i]
        if i < done - 16 and tail > reach:   # and a few increments always
            return max(cut, i + 1)
    return cut


@kernel
def _optimize_window(dx, dt, rest_after, kinds, inv_amax, lo, start, length, dt_start,
                     window_mm, inv_amax_max, final):
    """A feedrate stage's step over its buffer (FeedrateStage._run), one kernel to load:
    ``optimize`` from knot ``start`` on, then the index up to which the buffer is final
    (all of it when ``final``; else ``_final_rows``: the last processed full stop, or what
    lies more than the backtracking's reach behind the newest increment). Returns (next
    knot to process, overflow count, that index)."""
    done, overflow = optimize(dx, dt, rest_after, kinds, inv_amax, lo, start)
    if final:
        return done, overflow, len(dt)
    return done, overflow, _final_rows(length, dt_start, rest_after, done, window_mm,
                                       inv_amax_max)


@dataclass(frozen=True)
class _Window(Record):
    """The look-ahead buffer of a feedrate stage: the record and its per-increment state."""

    inc: Record             # the increments pushed, m rows
    dt: np.ndarray          # (m,) s: sample times, raised in place by ``optimize``
    dt_min: np.ndarray      # (m,) s: velocity-rule times (what the stage reports)
    dt_start: np.ndarray    # (m,) s: velocity-rule times after the start-from-rest rule
    length: np.ndarray      # (m,) mm
    kind: np.ndarray        # (m,) int64: window kind of the knot at the end


class FeedrateStage:
    """Streaming chapter-4 optimizer with a look-ahead window of ``window_mm`` of path.

    ``push(rec)`` appends a record (records.Increments or ServoIncrements): the least sample
    time of each increment is the largest of the ``velocity`` constraints' (constraints.py),
    then the ``knot`` constraint (constraints.AxisAcceleration) raises them at every knot.
    It returns the increments that can no longer change as a records.Timed (or None);
    ``finish()`` returns the rest, and the last increment pushed must end at rest. ``kind``
    is the window kind of every knot, or None to read the record's ``kind``. ``overflow``
    counts the times the backtracking wanted to change an increment already sent on.
    """

    def __init__(self, velocity, knot, window_mm, kind=None, rest_before_first=True):
        self.velocity = tuple(velocity)
        self.knot = knot
        self.inv_amax, self._reach_scale = knot.kernel_params()
        self.window_mm = float(window_mm)
        self.kind = kind
        self._buf = None
        self._processed = 0
        self._guard = 0              # 1 once a frozen increment is kept at index 0
        self._rest_pending = rest_before_first
        self.overflow = 0

    def push(self, rec) -> Timed | None:
        if rec is None or len(rec) == 0:
            return None
        length = row_norms(rec.dx)
        dt_min = least_times(self.velocity, rec, length)
        kind = rec.kind if self.kind is None else np.full(len(rec), self.kind)
        dt = np.array(dt_min, float)
        self._start_from_rest(rec, dt, kind)
        self._buf = _Window.concat([self._buf, _Window(rec, dt, dt_min, dt.copy(),
                                                       length, np.asarray(kind, np.int64))])
        return self._run(final=False)

    def _start_from_rest(self, rec, dt, kind):
        """A start from rest (first increment, or after a stop): rule 2x with a zero
        increment before; raises ``dt`` in place."""
        rest_after = rec.rest_after
        starts = np.empty(len(dt), bool)
        starts[0] = self._rest_pending
        starts[1:] = rest_after[:-1]
        self._rest_pending = bool(rest_after[-1])
        if starts.any():
            scale = np.where(np.isin(np.asarray(kind)[starts], THESIS_KINDS), 2.0, 1.0)  # q_scale
            dt[starts] = np.maximum(dt[starts], self.knot.rest_start(rec.dx[starts], scale))

    def finish(self) -> Timed | None:
        if self._buf is None:
            return None
        return self._run(final=True)

    def _run(self, final):
        b = self._buf
        dx = np.ascontiguousarray(b.inc.dx, float)
        self._processed, over, cut = _optimize_window(
            dx, b.dt, b.inc.rest_after, b.kind, self.inv_amax, self._guard, self._processed,
            b.length, b.dt_start, self.window_mm, self._reach_scale, final)
        self.overflow += over
        n = len(b)
        lo = self._guard
        if cut <= lo:
            return None
        out = b[lo:cut]
        keep = cut - 1 if not final else n
        self._buf = b[keep:] if not final else None
        self._guard = 1 if not final else 0
        self._processed = max(self._processed - keep, 0)
        return Timed(out.inc, out.dt, out.dt_min)
