"""The velocity ramps that resample.ServoResampler places around knots. Between knots the
motion has the constant velocity w_i = dX_i / dt_i; around knot i the velocity changes
linearly from w_i to w_{i+1} over a ramp of width W_i = min(dt_i, dt_{i+1}) centred on the
knot (W = dt for a start from or a stop at rest; around an exact corner the windows of
motion_types' EDGE_IN ... WIDE kinds, knot_windows.window). Times in s, positions in mm,
velocities in mm/s.

``ramp_rows`` gives the rows of a chunk's ramp table, ``with_stop_ramps`` adds the ramps to
rest, ``ramp_positions`` evaluates the ramps at the tick times, and ``dwell_end`` puts the
end of a dwell on the servo clock.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from .knot_windows import ramp_widths, window
from .kinds import EDGE_IN


def _ramp_rows_numpy(dx, pos, dt, dt_last, kind, rest, hold, start_rest, x_prev, w_prev,
                     dt_prev, kind_prev, base, period):
    """``ramp_rows`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    w = dx / dt[:, None]
    width_end = np.where(rest, dt, ramp_widths(dt, np.append(dt[1:], dt_last), kind))
    width_start = np.concatenate([[ramp_widths(dt_prev, dt[0], kind_prev)], width_end[:-1]])
    width_start[start_rest] = dt[start_rest]
    w_in = np.vstack([w_prev[None, :], w[:-1]])
    w_in[start_rest] = 0.0
    extra = np.zeros(len(dt))
    sr = np.flatnonzero(start_rest[1:]) + 1
    extra[sr] = 0.5 * dt[sr - 1] + hold[sr - 1] + 0.5 * dt[sr]
    t_start = np.empty(len(dt))
    first = 0                        # the clock restarts after each dwell, on a tick
    for end in np.append(sr[hold[sr - 1] > 0.0], len(dt)).tolist():
        t_start[first:end] = base + np.concatenate([[0.0], np.cumsum(dt[first:end - 1] +
                                                                     extra[first + 1:end])])
        if end < len(dt):
            arrive = (t_start[end - 1] + dt[end - 1]) + 0.5 * dt[end - 1]
            base = dwell_end(arrive, hold[end - 1], period) + 0.5 * dt[end]
        first = end
    return w, w_in, np.vstack([x_prev[None, :], pos[:-1]]), t_start, width_start, width_end


@kernel(python=_ramp_rows_numpy)
def ramp_rows(dx, pos, dt, dt_last, kind, rest, hold, start_rest, x_prev, w_prev, dt_prev,
               kind_prev, base, period):
    """Per increment (m of them: ``dx``, ``pos`` (m, d) mm, sample times ``dt`` (s), window
    ``kind``, ``rest`` after it with a dwell of ``hold`` s, a ``start_rest`` before it;
    ``dt_last`` s: the time of the one after the last): its velocity w = dx / dt (mm/s),
    the velocity before it (``w_prev`` first, 0 after a rest), the position before it
    (``x_prev`` first), the time of its start (``base`` s first; after a stop the next start
    ramp, dt wide, begins when the end ramp, dt wide, and the dwell are over: ``dwell_end``
    on the servo ``period`` s), and the
    widths (s) of the ramps at its start (``dt_prev``, ``kind_prev``: the increment before
    the first) and at its end (dt at a stop)."""
    m, d = dx.shape
    w, w_in, x_start = np.empty((m, d)), np.empty((m, d)), np.empty((m, d))
    t_start, width_start, width_end = np.empty(m), np.empty(m), np.empty(m)
    acc = 0.0
    first = 0                            # the increment the clock last restarted at
    for i in range(m):
        nxt = dt[i + 1] if i + 1 < m else dt_last
        width_end[i] = dt[i] if rest[i] else _ramp_width(dt[i], nxt, kind[i])
        if start_rest[i]:
            width_start[i] = dt[i]
        elif i == 0:
            width_start[i] = _ramp_width(dt_prev, dt[0], kind_prev)
        else:
            width_start[i] = width_end[i - 1]
        for j in range(d):
            w[i, j] = dx[i, j] / dt[i]
            x_start[i, j] = x_prev[j] if i == 0 else pos[i - 1, j]
            w_in[i, j] = 0.0 if start_rest[i] else (w_prev[j] if i == 0 else w[i - 1, j])
        if i == 0:
            t_start[i] = base + 0.0
        elif start_rest[i] and hold[i - 1] > 0.0:   # after a dwell: from its last tick
            arrive = (t_start[i - 1] + dt[i - 1]) + 0.5 * dt[i - 1]
            base = dwell_end(arrive, hold[i - 1], period) + 0.5 * dt[i]
            first = i
            t_start[i] = base + 0.0
        else:                            # base + np.cumsum, the stops' extra time added
            extra = 0.5 * dt[i - 1] + hold[i - 1] + 0.5 * dt[i] if start_rest[i] else 0.0
            acc = dt[i - 1] + extra if i == first + 1 else acc + (dt[i - 1] + extra)
            t_start[i] = base + acc
    return w, w_in, x_start, t_start, width_start, width_end


@kernel
def dwell_end(arrive, hold, period):
    """When a dwell of ``hold`` s ends (s) that begins as the motion comes to rest at
    ``arrive`` s: ``ceil(hold / period)`` servo periods after the first tick at or after the
    arrival, so that the ticks at rest span at least ``hold`` (LinuxCNC dwells at least P);
    ``arrive + hold`` without a dwell (hold 0)."""
    if not hold > 0.0:
        return arrive + hold
    ticks = math.ceil(arrive / period - 1e-9) + math.ceil(hold / period - 1e-9)
    return ticks * period


@kernel
def _ramp_width(a, b, kind):
    """knot_windows.ramp_widths of one knot: np.minimum(a, b) (s; a NaN wins) but for the kinds
    around an exact corner, knot_windows.window."""
    if kind >= EDGE_IN:
        return window(a, b, kind)
    return a if a < b or a != a else b


def with_stop_ramps(ramps, centre_stop, width_stop, x_stop, w_stop):
    """The start ramps ``ramps`` (centre s, width s, position mm, velocities before and after
    mm/s, in order of time) with the ramps to rest at the stops added (their centre and width
    s, position mm and the velocity before mm/s), sorted by centre time."""
    centre, width, x_c, v0, v1 = ramps
    centre = np.concatenate([centre, centre_stop])
    width = np.concatenate([width, width_stop])
    x_c = np.concatenate([x_c, x_stop])
    v0 = np.concatenate([v0, w_stop])
    v1 = np.concatenate([v1, np.zeros_like(w_stop)])
    order = np.argsort(centre, kind="stable")
    return centre[order], width[order], x_c[order], v0[order], v1[order]


@kernel
def ramp_positions(tau, r, centre, r_start, width, x_c, v0, v1):
    """Positions (m, d) mm at the tick times ``tau`` (s), tick i on the ramp ``r[i]`` (the
    last starting at or before it): inside the ramp x_c + v0 h + (v1 - v0) hr^2 / (2 W),
    after it x_c + v1 h, with h the time from the ramp's centre and hr from its start (s).
    Before the first ramp (-1) the motion has the first ramp's incoming velocity: the
    previous chunk stops one tick short of that ramp's start, which rounding can put just
    after the tick."""
    m, d = len(tau), x_c.shape[1]
    pos = np.empty((m, d))
    for i in range(m):
        k = r[i]
        if k < 0:
            for j in range(d):
                pos[i, j] = x_c[0, j] + v0[0, j] * (tau[i] - centre[0])
            continue
        h = tau[i] - centre[k]
        hr = tau[i] - r_start[k]
        if tau[i] < centre[k] + 0.5 * width[k]:
            for j in range(d):
                pos[i, j] = x_c[k, j] + v0[k, j] * h + (v1[k, j] - v0[k, j]) * hr * hr / \
                    (2.0 * width[k])
        else:
            for j in range(d):
                pos[i, j] = x_c[k, j] + v1[k, j] * h
    return pos
