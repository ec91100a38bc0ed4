"""NURBS segments (G5.2/G5.3): a rational B-spline in a plane, planned as a native curve.

    seg = Nurbs(start, end, (0, 1), points_mm, weights, order, feed_mm_s, line)
    seg.points(s)           # exactly on the curve, s = arc length in mm

As LinuxCNC master reads a NURBS block: the control points are the current point and the
plane's two axis words (X Y in G17, X Z in G18, Y Z in G19) of each line from G5.2 to G5.3,
with the weights P (default 1) and the order L (default 3, a quadratic) of the G5.2 line; the knot vector is clamped and uniform, so the curve starts at
the current point and ends at the last control point.

The arc-length table and its inversion are :class:`segments.Bezier`'s: this class only
replaces the curve and its derivatives (homogeneous B-spline evaluation with scipy), so a
sample is always a point of the curve and only its spacing in s carries the table error.
"""

from __future__ import annotations

import numpy as np

from ..stream.segments import Bezier


def clamped_knots(n_points: int, order: int) -> np.ndarray:
    """Clamped uniform knot vector on [0, 1] for ``n_points`` control points, shape
    (n_points + order,)."""
    inner = n_points - order
    knots = np.concatenate([np.zeros(order), np.arange(1, inner + 1), np.full(order, inner + 1)])
    return knots / (inner + 1)


class Nurbs(Bezier):
    """Rational B-spline of ``order`` (degree + 1) through ``points`` (n, 2) mm with
    ``weights`` (n,), in the plane ``plane`` (axis indices); other axes stay at their start
    values."""

    def __init__(self, start, end, plane, points, weights, order, feed, line, n_table=256):
        from scipy.interpolate import BSpline     # lazy: 0.4 s of import, splines only

        points = np.asarray(points, float)
        weights = np.asarray(weights, float)
        homogeneous = np.column_stack([points * weights[:, None], weights])
        self._spline = BSpline(clamped_knots(len(points), order), homogeneous, order - 1)
        self.order, self.weights = order, weights
        super().__init__(start, end, plane, points, feed, line, n_table=n_table)

    def _bernstein(self, ctrl, u):
        """The curve (ctrl is the control points), its first derivative (ctrl is
        ``_d1``) or its second (``_d2``) at parameters ``u`` (m,): shape (m, 2) mm."""
        nu = 1 if ctrl is self._d1 else 2 if ctrl is self._d2 else 0
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        h = self._spline(u)
        w = h[:, 2:3]
        c = h[:, :2] / w
        if nu == 0:
            return c
        h1 = self._spline(u, 1)
        c1 = (h1[:, :2] - h1[:, 2:3] * c) / w
        if nu == 1:
            return c1
        h2 = self._spline(u, 2) if self.order > 2 else np.zeros_like(h)
        return (h2[:, :2] - 2.0 * h1[:, 2:3] * c1 - h2[:, 2:3] * c) / w


class NurbsBlock:
    """The control points (program coordinates and units, in the ``plane``'s two axes) and
    weights collected from a G5.2 line to its G5.3."""

    def __init__(self, line, first_point, first_weight, order, plane=(0, 1, 2)):
        self.line, self.plane = line, plane
        self.points = [first_point]
        self.weights = [first_weight]
        self.order = order

    def add(self, point, weight):
        self.points.append(point)
        self.weights.append(weight)
