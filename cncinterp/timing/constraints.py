"""The limits a feedrate stage enforces, one class per limit (as toppra has one per constraint).

Velocity constraints (thesis rule 1xy) give each increment a least sample time; the stage
takes the largest over its constraints:

    least_times(rec, length) -> (m,) s      rec: a records.* record, length (m,) mm

The knot constraint (rules 2x-3x) bounds what happens at a knot between two increments; the
chapter-4 kernels in feedrate.py solve it, from ``inv_amax`` (1/(mm/s^2), per axis).

Path-speed caps that depend on the geometry (the sag of a servo period's chord on a curve,
interpolate.sag_speed; the speed at which a corner's blend stays within its tolerance) are folded into
each increment's ``feed`` by interpolate.py, where the geometry is known; ``PathSpeed`` then
bounds the time of every increment by it. docs/pipeline.md, "where to add", says how a new
limit fits in.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel


class AxisVelocity:
    """|dX_ij| / dt_i <= vmax_j on every axis j (mm/s)."""

    def __init__(self, vmax):
        self.vmax = np.asarray(vmax, float)

    def least_times(self, rec, length):
        return _axis_times(np.ascontiguousarray(rec.dx, float), self.vmax)


@kernel
def _axis_times(dx, vmax):
    """max_j |dx_ij| / vmax_j (s) of each increment of ``dx`` (m, d) mm, as
    np.max(np.abs(dx) / vmax, axis=1) (NaN propagates), in one pass."""
    m, d = dx.shape
    out = np.empty(m)
    for i in range(m):
        t = abs(dx[i, 0]) / vmax[0]
        for j in range(1, d):
            x = abs(dx[i, j]) / vmax[j]
            if x > t or x != x:
                t = x
        out[i] = t
    return out


class PathSpeed:
    """|dX_i| / dt_i <= feed_i, the feed less a rounding ``slack`` (mm/s) of the output."""

    def __init__(self, slack: float = 0.0):
        self.slack = float(slack)

    def least_times(self, rec, length):
        feed = rec.feed
        return length / np.maximum(feed * (1.0 - 1e-7) - self.slack, 0.01 * feed)


class GridTime:
    """dt_i >= the time law's grid time of the increment (records.ServoIncrements.dt_grid)."""

    def least_times(self, rec, length):
        return rec.dt_grid


class AxisAcceleration:
    """|acceleration of axis j at a knot| <= amax_j (mm/s^2), over the knot's window."""

    def __init__(self, amax):
        self.inv_amax = 1.0 / np.asarray(amax, float)


def least_times(constraints, rec, length):
    """Largest least sample time (m,) s of ``constraints`` for the increments of ``rec``."""
    dt = None
    for c in constraints:
        t = c.least_times(rec, length)
        dt = np.array(t, float) if dt is None else np.maximum(dt, t, out=dt)
    return dt
