"""Path segments: straight lines, circular and helical arcs, cubic and quadratic Bezier splines.

Every segment is parametrised by its own arc length ``s`` in mm, from 0 to ``length``:

    seg.points(s)        # np.ndarray (m, n_axes) of positions in mm for s of shape (m,)
    seg.tangent(0.0)     # unit tangent at the start, shape (n_axes,)

Positions are absolute machine coordinates in mm. ``start`` and ``end`` are returned exactly by
``points`` at s = 0 and s = length, so consecutive segments join without a gap.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..portable_math import row_norms


def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (ascending, in [-1, 1]) and weights of the n-point Gauss-Legendre rule, by
    Newton's method on the Legendre recurrence in plain IEEE arithmetic: the same bits on
    every CPU (numpy's leggauss takes LAPACK's eigenvalues, whose last bits depend on the
    BLAS kernel)."""
    nodes, weights = [], []
    for i in range(1, n + 1):
        x = pm.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            step = p1 / dp
            x -= step
            if abs(step) <= 1e-17:
                break
        nodes.append(x)
        weights.append(2.0 / ((1.0 - x * x) * dp * dp))
    order = np.argsort(nodes)
    return np.array(nodes)[order], np.array(weights)[order]


GAUSS_NODES, GAUSS_WEIGHTS = gauss_legendre(8)


def weighted_rows(values, weights) -> np.ndarray:
    """values (m, k) @ weights (k,), the columns added in order (no BLAS)."""
    acc = values[:, 0] * weights[0]
    for j in range(1, values.shape[1]):
        acc += values[:, j] * weights[j]
    return acc


class Segment:
    """Base class: ``start``, ``end`` (mm), ``length`` (mm), ``feed`` (mm/s), source ``line``.

    ``rapid`` is True for G0 moves (planned at the axis rapid limits instead of a feed).
    ``curvature`` is an upper bound on the path curvature (1/mm), used to size increments.
    """

    start: np.ndarray
    end: np.ndarray
    length: float
    feed: float
    line: int
    rapid: bool = False
    curvature: float = 0.0
    blend: float | None = None      # corner tolerance in force (mm); None: the default
    merge: float | None = None      # G64 Q (mm): how far the band may move it; None: a share
    jerk: bool = True               # plan within the axes' jmax (False after G64 R0 or less)
    machine_axes: str | None = None  # the axis letters ("XYZA") on a machine with axes beyond
                                    # X Y Z: a tolerance then bounds the XYZ path (axes.py)

    def points(self, s: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def tangent(self, s: float) -> np.ndarray:
        """Unit tangent at arc length ``s`` (finite difference of ``points``). A segment may
        keep the array it returns and return it again: callers must not modify it."""
        h = min(1e-6, self.length * 1e-3)
        a, b = max(0.0, s - h), min(self.length, s + h)
        p = self.points(np.array([a, b]))
        d = p[1] - p[0]
        n = pm.norm(d)
        return d / n if n > 0 else d

    def curvature_between(self, s0, s1) -> np.ndarray:
        """Largest curvature (1/mm) over each span [s0, s1] of arc length (mm; arrays): the
        segment's bound ``curvature`` unless a subclass knows better."""
        return np.full(np.shape(s0), self.curvature)

    def _exact_ends(self, s: np.ndarray, out: np.ndarray) -> np.ndarray:
        out[s <= 0.0] = self.start
        out[s >= self.length] = self.end
        return out


class Line(Segment):
    """Straight line from ``start`` to ``end`` (mm)."""

    def __init__(self, start, end, feed, line, rapid=False):
        self.start = np.asarray(start, float)
        self.end = np.asarray(end, float)
        self.delta = self.end - self.start
        self.length = pm.norm(self.delta)
        self.feed, self.line, self.rapid = feed, line, rapid
        self.curvature = 0.0

    def points(self, s):
        s = np.asarray(s, float)
        u = s / self.length if self.length > 0 else np.zeros_like(s)
        out = self.start + u[:, None] * self.delta
        return self._exact_ends(s, out)

    def point(self, s: float) -> np.ndarray:
        """``points`` at the one arc length ``s`` (mm): the same value, without the arrays."""
        if s >= self.length:
            return self.end.copy()
        if s <= 0.0:
            return self.start.copy()
        return self.start + (s / self.length) * self.delta

    def tangent(self, s):
        """The unit direction (the same at every ``s``), computed once and kept."""
        if self.length <= 0:
            return self.delta
        t = self.__dict__.get("_unit")
        if t is None:
            t = self._unit = self.delta / self.length
        return t


class Arc(Segment):
    """Circular arc in the plane of axes ``plane = (i, j)``, optionally helical along axis ``k``.

    ``center`` holds the in-plane centre (mm), ``radius`` (mm), ``theta0`` the start angle and
    ``sweep`` the signed swept angle (rad, positive counter-clockwise seen from +k). All other
    axes move linearly from start to end (the helix).
    """

    def __init__(self, start, end, plane, center, sweep, feed, line):
        self.start = np.asarray(start, float)
        self.end = np.asarray(end, float)
        self.plane = plane
        i, j = plane
        self.center = np.asarray(center, float)
        self.radius = pm.hypot(float(self.start[i] - center[0]), float(self.start[j] - center[1]))
        self.theta0 = pm.atan2(float(self.start[j] - center[1]), float(self.start[i] - center[0]))
        self.sweep = float(sweep)
        # The end radius may differ slightly (within the parser's tolerance): blend linearly.
        self.radius_end = pm.hypot(float(self.end[i] - center[0]), float(self.end[j] - center[1]))
        self.linear = self.end - self.start
        self.linear[[i, j]] = 0.0
        planar = abs(self.sweep) * 0.5 * (self.radius + self.radius_end)
        self.length = pm.hypot(planar, pm.norm(self.linear))
        self.feed, self.line = feed, line
        self.curvature = 1.0 / max(min(self.radius, self.radius_end), 1e-12)

    def points(self, s):
        s = np.asarray(s, float)
        u = s / self.length if self.length > 0 else np.zeros_like(s)
        theta = self.theta0 + self.sweep * u
        r = self.radius + (self.radius_end - self.radius) * u
        out = self.start + u[:, None] * self.linear
        i, j = self.plane
        sin, cos = pm.sin_cos_array(theta)
        out[:, i] = self.center[0] + r * cos
        out[:, j] = self.center[1] + r * sin
        return self._exact_ends(s, out)

    def tangent(self, s):
        u = s / self.length if self.length > 0 else 0.0
        theta = self.theta0 + self.sweep * u
        r = self.radius + (self.radius_end - self.radius) * u
        t = self.linear.copy()
        i, j = self.plane
        sin, cos = pm.sin_cos(theta)
        t[i] = -r * self.sweep * sin + (self.radius_end - self.radius) * cos
        t[j] = r * self.sweep * cos + (self.radius_end - self.radius) * sin
        return t / pm.norm(t)


class Bezier(Segment):
    """Bezier curve (cubic for G5, quadratic for G5.1) in the plane ``plane``; control points
    ``ctrl`` of shape (order + 1, 2) in mm. Other axes stay at their start values.

    Arc length is tabulated with 8-point Gauss-Legendre quadrature on ``n_table`` sub-intervals
    and inverted by a cubic Hermite spline: points always lie exactly on the curve, only the
    spacing in ``s`` carries the (tiny) table error.
    """

    def __init__(self, start, end, plane, ctrl, feed, line, n_table=256):
        # scipy.interpolate costs 0.4 s to import: only programs with splines pay for it
        from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

        self.start = np.asarray(start, float)
        self.end = np.asarray(end, float)
        self.plane = plane
        self.ctrl = np.asarray(ctrl, float)
        self.feed, self.line = feed, line
        order = len(self.ctrl) - 1
        self._d1 = order * np.diff(self.ctrl, axis=0)          # derivative control points
        self._d2 = (order - 1) * np.diff(self._d1, axis=0) if order > 1 else np.zeros((1, 2))
        edges = np.linspace(0.0, 1.0, n_table + 1)
        half = 0.5 * (edges[1:] - edges[:-1])
        mid = 0.5 * (edges[1:] + edges[:-1])
        u = (mid[:, None] + half[:, None] * GAUSS_NODES[None, :]).ravel()
        speed = row_norms(self._bernstein(self._d1, u)).reshape(n_table, -1)
        seg_len = half * weighted_rows(speed, GAUSS_WEIGHTS)
        self._u_table = edges
        self._s_table = np.concatenate([[0.0], np.cumsum(seg_len)])
        self.length = float(self._s_table[-1])
        # u(s) as a cubic Hermite spline with du/ds = 1/|B'(u)| at the nodes: |dB/ds| stays
        # within ~1e-9 of 1 and continuous, so the spacing in s is even.
        # Where the curve stops (a control point on an end point, a cusp) du/ds is infinite:
        # there a monotone PCHIP of the table is used instead.
        speed_nodes = row_norms(self._bernstein(self._d1, edges))
        keep = np.concatenate([[True], np.diff(self._s_table) > 0])
        if speed_nodes.min() > 1e-3 * speed_nodes.max():
            self._u_of_s = CubicHermiteSpline(self._s_table[keep], edges[keep],
                                              1.0 / speed_nodes[keep])
        else:
            self._u_of_s = PchipInterpolator(self._s_table[keep], edges[keep])
        dense = np.linspace(0.0, 1.0, 4 * n_table + 1)
        d1 = self._bernstein(self._d1, dense)
        d2 = self._bernstein(self._d2, dense)
        cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
        sp = row_norms(d1)
        moving = sp > 1e-9 * max(float(sp.max()), 1e-300)   # a cusp has no finite curvature
        self.curvature = float(np.max(cross[moving] / (sp[moving] * sp[moving] * sp[moving]))) if moving.any() else 0.0

    @staticmethod
    def _bernstein(ctrl: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Evaluate the Bezier curve with control points ``ctrl`` (k, 2) at ``u`` (m,)."""
        n = len(ctrl) - 1
        u = np.asarray(u, float)[:, None]
        v = 1.0 - u
        u_pow, v_pow = [np.ones_like(u)], [np.ones_like(u)]       # u^k, (1 - u)^k in turn
        for _ in range(n):
            u_pow.append(u_pow[-1] * u)
            v_pow.append(v_pow[-1] * v)
        out = np.zeros((u.shape[0], 2))
        for k in range(n + 1):
            out += math.comb(n, k) * u_pow[k] * v_pow[n - k] * ctrl[k]
        return out

    def points(self, s):
        s = np.asarray(s, float)
        u = np.clip(self._u_of_s(np.clip(s, 0.0, self.length)), 0.0, 1.0)
        out = np.repeat(self.start[None, :], len(s), axis=0)
        xy = self._bernstein(self.ctrl, u)
        i, j = self.plane
        out[:, i] = xy[:, 0]
        out[:, j] = xy[:, 1]
        return self._exact_ends(s, out)

    def tangent(self, s):
        u = float(np.clip(self._u_of_s(min(max(s, 0.0), self.length)), 0.0, 1.0))
        d = self._bernstein(self._d1, np.array([u]))[0]
        if pm.norm(d) == 0:  # degenerate end control point: use the chord direction
            return super().tangent(s)
        t = np.zeros_like(self.start)
        t[self.plane[0]], t[self.plane[1]] = d
        return t / pm.norm(t)


def turn_angle(t_in: np.ndarray, t_out: np.ndarray) -> float:
    """Angle (rad) between the unit tangents at a junction: 0 for a smooth join, pi for a
    reversal."""
    return pm.acos(min(max(pm.dot(t_in, t_out), -1.0), 1.0))
