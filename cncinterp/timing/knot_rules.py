"""The chapter-4 rules at one knot (thesis, chapter 4, with NOTES.md's corrected formulas):
the least sample times a = dt_i, b = dt_{i+1} (s), only ever increased, that keep every axis
within amax at the knot joining increments dX_i and dX_{i+1} (mm), for the window of its
kind (knot_windows.py: the mean window of the thesis and the ramp window of the output share
these rules; only the closed-form roots differ).

Rules (thesis names):
  1xy  velocity: dt_i >= max(|dX_i,j| / vmax_j, |dX_i| / feed, ...), the largest least time of
       the stage's velocity constraints (constraints.py, taken by feedrate.FeedrateStage)
  2x   acceleration of an axis: raise b (4.12, corrected in NOTES.md)
  2xb  deceleration of an axis: raise a (4.14 corrected: 4.12 with the increments swapped)
  2xc  reversal of an axis: a = b = sqrt(|dX_{i+1} - dX_i| / amax)          (4.16)
  2xy  two axes in conflict (one needs b, the other a): both rules alternate to their common
       least solution; the ray scaling of the thesis's proof (4.29, 4.30) is the fallback
  3x   backtracking (feedrate.optimize): whenever a rises, knot i-1 is checked again, and so
       on backwards, which stops by itself within the stopping distance (4.18, 4.19, 4.32).

``solve_knot`` applies 2x ... 2xy at one knot (the kinds around an exact corner by
knot_windows.solve_searched); ``rest_time`` is the start from and the stop at rest.
"""

from __future__ import annotations

import numpy as np

from .. import portable_math as pm
from ..jit import kernel
from .knot_windows import knot_ratio, solve_searched, window
from .kinds import EDGE_IN, HALF_NEXT, HALF_PREV, MEAN, RAMP

#: The thesis's windows, whose start from rest has a zero increment of time 0 before it.
THESIS_KINDS = (MEAN, HALF_PREV, HALF_NEXT)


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
        return solve_searched(a, b, x0, x1, inv_amax, kind)
    rows = np.empty((2, x0.shape[0]))
    rows[0] = x0
    rows[1] = x1
    return solve_rows(a, b, rows, 0, inv_amax, kind)


@kernel
def solve_rows(a, b, dx, k, inv_amax, kind):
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
    s = np.sqrt(knot_ratio(a, b, dx[k], dx[k + 1], inv_amax, kind)) * (1.0 + 1e-12)
    if s > 1.0:
        a *= s
        b *= s
    return a, b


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
def within(a, b, dx, k, inv_amax, kind):
    """Whether the knot between rows k and k + 1 of ``dx`` (mm; times a, b s) passes
    solve_rows' first check (the same arithmetic), which then returns (a, b) unchanged."""
    w = window(a, b, kind)
    for j in range(dx.shape[1]):
        g = (dx[k + 1, j] * inv_amax[j] / b - dx[k, j] * inv_amax[j] / a) / w
        if not abs(g) <= 1.0 + 1e-12:     # (a NaN fails, as there)
            return False
    return True
