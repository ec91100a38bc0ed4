"""The limits a feedrate stage enforces, one class per limit (as toppra has one per constraint).

Velocity constraints (thesis rule 1xy, ``VelocityConstraint``) give each increment a least
sample time; the stage takes the largest over its constraints:

    least_times(rec, length) -> (m,) s      rec: a records.* record, length (m,) mm

The knot constraint (rules 2x-3x, ``KnotConstraint``) bounds what happens at a knot between
two increments; the chapter-4 kernels in feedrate.py and knot_rules.py solve it from the numbers the
constraint gives them, ``kernel_params()``, as toppra's constraints give their solver theirs
(compute_constraint_params): for ``AxisAcceleration``, ``inv_amax`` (1/(mm/s^2), per axis)
and its largest entry.

Path-speed caps that depend on the geometry (the sag of a servo period's chord on a curve,
caps.sag_speed; the speed at which a corner's blend stays within its tolerance) are folded
into each increment's ``feed`` by the nominal interpolator (caps.SpeedCaps), where the
geometry is known; ``PathSpeed`` then bounds the time of every increment by it. The jerk
limit is not a feedrate constraint: jerk.py shapes the servo ticks after these stages. docs/pipeline.md, "where to add", says how a new
limit fits in.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel


class VelocityConstraint:
    """A bound on each increment's speed: ``least_times(rec, length)``, the least sample time
    (m,) s of each increment of ``rec`` (its lengths ``length`` (m,) mm)."""

    def least_times(self, rec, length):  # pragma: no cover - abstract
        raise NotImplementedError


class KnotConstraint:
    """A bound on the change of velocity at each knot, solved by feedrate.py's kernels:
    ``kernel_params()`` gives them its numbers, ``rest_start(dx)`` the least time of an
    increment that starts from rest."""

    def kernel_params(self) -> tuple:  # pragma: no cover - abstract
        raise NotImplementedError


class AxisVelocity(VelocityConstraint):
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


class PathSpeed(VelocityConstraint):
    """|dX_i| / dt_i <= feed_i, the feed less a rounding ``slack`` (mm/s): the most the
    rounding of the written positions can add to a servo step's speed, so that the CSV's
    steps stay within the feed itself. A feed below twice the slack (F0.01 on a 1 kHz
    machine writing 1e-6 mm) would lose most of itself to it, and runs instead at the feed
    less what the slack exceeds the CSV's own rounding ``allowance`` by (mm/s, 2 q / T: the
    feed rule's tolerance of the rounding), at least half the feed."""

    def __init__(self, slack: float = 0.0, allowance: float = 0.0):
        self.slack, self.allowance = float(slack), float(allowance)

    def least_times(self, rec, length):
        feed = rec.feed
        plain = feed * (1.0 - 1e-7)
        fast = feed > 2.0 * self.slack
        if fast.all():                   # every feed of a real program
            return length / (plain - self.slack)
        slow = np.maximum(plain - max(self.slack - self.allowance, 0.0), 0.5 * feed)
        return length / np.where(fast, plain - self.slack, slow)


class GridTime(VelocityConstraint):
    """dt_i >= the time law's grid time of the increment (records.ServoIncrements.dt_grid)."""

    def least_times(self, rec, length):
        return rec.dt_grid


class AxisAcceleration(KnotConstraint):
    """|acceleration of axis j at a knot| <= amax_j (mm/s^2), over the knot's window."""

    def __init__(self, amax):
        self.amax = np.asarray(amax, float)
        self.inv_amax = 1.0 / self.amax

    def kernel_params(self) -> tuple:
        """(inv_amax (d,) 1/(mm/s^2), its largest entry): what feedrate._optimize_window
        takes, the second scaling the stopping distance that bounds the backtracking."""
        return self.inv_amax, float(self.inv_amax.max())

    def rest_start(self, dx, scale):
        """Least time (s) of each increment ``dx`` (m, d) mm that starts from rest, rule 2x
        with a zero increment before: sqrt(scale max_j |dx_j| / amax_j), ``scale`` (m,) 2
        for the thesis's window kinds and 1 for the ramps (feedrate.q_scale)."""
        return np.sqrt(scale * np.max(np.abs(dx) * self.inv_amax, axis=1))


def least_times(constraints, rec, length):
    """Largest least sample time (m,) s of ``constraints`` for the increments of ``rec``."""
    dt = None
    for c in constraints:
        t = c.least_times(rec, length)
        dt = np.array(t, float) if dt is None else np.maximum(dt, t, out=dt)
    return dt
