"""The time law of a piece of stage-1 increments (thesis 4.1), which timelaw.TimeLaw samples
at the servo period: the path speed u_i = l_i / dt_i of each increment at nodes with fixed
path positions (the middle of a regular increment, both ends of an exact one pulled in by
half a corner ramp, the stop at speed 0), and between nodes the speed linear in time, i.e.
speed squared linear in path length, the form of the continuous time optimum. With fixed
positions each window lasts 2 dS / (u_a + u_b): the law passes exactly through the planned
positions, so it cannot drift over a long block.

``law_nodes`` lays the nodes (``half_ramps``: the pull at the ends of exact increments);
``SpeedLaw`` gives the path positions (mm) at times (s) and the times at path positions.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from .knot_windows import ramp_widths
from .kinds import EDGE_IN, RAMP
from .ranks import merge_rank
from ..portable_math import row_norms


class SpeedLaw:
    """A piece of the time law: nodes at times ``c`` (s) with path speeds ``un`` (mm/s) and
    path positions ``s`` (mm); the speed is linear in time between nodes."""

    def __init__(self, c, un, s_nodes, width, slope):
        self.c, self.un, self.s = c, un, s_nodes
        self.width, self.slope = width, slope      # (s) of each window, (mm/s^2) in it

    def s_at(self, tau):
        """Path positions (mm) at times ``tau`` (s)."""
        out = np.empty(len(tau))
        args = (self.c, self.width, self.s, self.un, self.slope, tau, out)
        if not _law_positions(*args):
            _law_positions_numpy(*args)
        return out

    def t_at(self, s):
        """Times (s) at path positions ``s`` (mm)."""
        c, width, un, slope = self.c, self.width, self.un, self.slope
        if not len(s):
            return np.empty(0)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(width) - 1)
        ds = np.maximum(s - self.s[i], 0.0)
        disc = np.sqrt(np.maximum(un[i] * un[i] + 2.0 * slope[i] * ds, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(un[i] + disc > 0, 2.0 * ds / (un[i] + disc), 0.0)
        return c[i] + np.minimum(h, width[i])


def _law_positions_numpy(c, width, s, un, slope, tau, out):
    """``_law_positions`` in numpy (the same numbers, for any ``c`` and ``tau``) for the
    kernels' Python phase (jit.py) and where the kernel declines."""
    i = np.clip(np.searchsorted(c, tau, side="right") - 1, 0, len(width) - 1)
    h = np.minimum(tau - c[i], width[i])
    out[:] = s[i] + un[i] * h + 0.5 * slope[i] * h * h
    return True


@kernel(python=_law_positions_numpy)
def _law_positions(c, width, s, un, slope, tau, out):
    """Into ``out``: the path positions (mm) of the law with nodes at times ``c`` (s),
    positions ``s`` (mm), speeds ``un`` (mm/s) and each window's ``width`` (s) and
    ``slope`` (mm/s^2), at the times ``tau`` (s), walking both in order. Returns False
    (``out`` unusable) when ``c`` or ``tau`` decrease somewhere (or hold a NaN) or the law
    has no window."""
    n = len(width)
    rank = np.empty(len(tau), np.int64)
    if n == 0 or not merge_rank(c, tau, rank, True):
        return False
    for t in range(len(tau)):
        i = min(max(rank[t] - 1, 0), n - 1)
        h = tau[t] - c[i]
        if not (h <= width[i] or h != h):     # as np.minimum (a NaN wins)
            h = width[i]
        out[t] = s[i] + un[i] * h + 0.5 * slope[i] * h * h
    return True


def half_ramps(a, b, kind):
    """Half the ramp (s) of each knot whose ramp is centred on it (0 for the others), between
    sample times ``a`` and ``b`` (s)."""
    if not len(kind):
        return np.empty(0)
    return np.where((kind == RAMP) | (kind >= EDGE_IN), 0.5 * ramp_widths(a, b, kind), 0.0)


def _law_nodes_numpy(dt, dx, exact, left, right, s_start, s_end, c0, u0, s0, closes):
    """``law_nodes`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    u = row_norms(dx) / dt
    n = len(dt)
    ex = np.flatnonzero(exact)
    first = 0.5 * (s_start + s_end)
    first[ex] = s_start[ex] + left * u[ex]
    second = np.full(n, np.nan)
    second[ex] = s_end[ex] - right * u[ex]
    second[n if closes else n - 1:] = np.nan     # the last increment's right node waits
    flat = np.stack([first, second], axis=1).ravel()
    ok = ~np.isnan(flat)                         # each increment's nodes in order
    s_nodes = np.concatenate([[s0], flat[ok], s_end[-1:] if closes else []])
    un = np.concatenate([[u0], np.repeat(u, 2)[ok], [0.0] if closes else []])
    node_inc = np.concatenate([[-1], np.repeat(np.arange(n), 2)[ok], [n] if closes else []])
    ds = np.maximum(np.diff(s_nodes), 0.0)
    both = un[:-1] + un[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        width = np.where(both > 0, 2.0 * ds / both, 0.0)
        c = c0 + np.concatenate([[0.0], np.cumsum(width)])
        width = np.diff(c)
        slope = np.where(width > 0, (un[1:] - un[:-1]) / width, 0.0)
    return c, un, s_nodes, node_inc.astype(np.int64), width, slope


@kernel(python=_law_nodes_numpy)
def law_nodes(dt, dx, exact, left, right, s_start, s_end, c0, u0, s0, closes):
    """The time law's nodes (timelaw.TimeLaw._nodes) of increments ``dx`` (m, d) mm with
    sample times ``dt`` (s), so path speeds u = |dx| / dt (mm/s; |dx| as portable_math.row_norms
    sums each row, in order), path positions ``s_start``, ``s_end`` (mm), flags ``exact``
    and the half ramps (s) at the ``left`` and ``right`` end of each exact one, after the
    carried node (time c0 s, speed u0 mm/s, position s0 mm); ``closes``: the last ends at
    rest. Returns node times c (s), speeds un (mm/s), positions (mm), the increment of each
    node (-1: the carried one, n: the stop), and each window's width (s) and speed slope
    (mm/s^2)."""
    n = len(dt)
    u = np.empty(n)
    for i in range(n):
        acc = dx[i, 0] * dx[i, 0]
        for j in range(1, dx.shape[1]):
            acc += dx[i, j] * dx[i, j]
        u[i] = math.sqrt(acc) / dt[i]
    last = n if closes else n - 1        # increments whose right node is known
    s_nodes, un = np.empty(2 * n + 2), np.empty(2 * n + 2)
    node_inc = np.empty(2 * n + 2, np.int64)
    s_nodes[0], un[0], node_inc[0] = s0, u0, -1
    m, e = 1, 0
    for i in range(n):
        x = 0.5 * (s_start[i] + s_end[i])
        y = np.nan                       # the right node: exact increments only
        if exact[i]:
            x = s_start[i] + left[e] * u[i]
            if i < last:
                y = s_end[i] - right[e] * u[i]
            e += 1
        for v in (x, y):
            if v == v:                   # a NaN is no node
                s_nodes[m], un[m], node_inc[m] = v, u[i], i
                m += 1
    if closes:
        s_nodes[m], un[m], node_inc[m] = s_end[n - 1], 0.0, n
        m += 1
    c = np.empty(m)
    c[0] = c0 + 0.0
    acc = 0.0
    for i in range(m - 1):
        d = s_nodes[i + 1] - s_nodes[i]
        ds = 0.0 if d < 0.0 else d       # as np.maximum(d, 0.0)
        both = un[i] + un[i + 1]
        w = 2.0 * ds / both if both > 0 else 0.0
        acc = w if i == 0 else acc + w   # as np.cumsum
        c[i + 1] = c0 + acc
    width, slope = np.empty(m - 1), np.empty(m - 1)
    for i in range(m - 1):
        width[i] = c[i + 1] - c[i]
        slope[i] = (un[i + 1] - un[i]) / width[i] if width[i] > 0 else 0.0
    return c, un[:m], s_nodes[:m], node_inc[:m], width, slope
