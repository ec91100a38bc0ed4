"""Convex regions of the corner oracle (benchmarks/corner_oracle.py), inscribed in the true
ones so that a motion inside them is inside the band: capsules around segments, discs and
balls, boxes; points in mm (or mm/s for the feed polytope).

    from benchmarks.corner_geometry import capsule
    band = capsule([0, 0], [2.5, 0], 0.1, sides=128)   # band.normals @ x <= band.offsets
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull


@dataclass(frozen=True)
class Polytope:
    """{x : normals @ x <= offsets}; normals (f, d) unit, offsets (f,) in the units of x."""

    normals: np.ndarray
    offsets: np.ndarray


def hull(points) -> Polytope:
    """The convex hull of ``points`` (n, d) as unique facets."""
    eq = ConvexHull(np.asarray(points, float)).equations
    eq = np.unique(np.round(eq, 12), axis=0)
    return Polytope(eq[:, :-1], -eq[:, -1])


def _frame(axis):
    """An orthonormal basis (d, d) whose first row is ``axis``."""
    t = np.asarray(axis, float) / np.linalg.norm(axis)
    if t.size == 2:
        return np.array([t, [-t[1], t[0]]])
    e = np.eye(3)[np.argmin(np.abs(t))]
    e1 = np.cross(t, e)
    e1 /= np.linalg.norm(e1)
    return np.array([t, e1, np.cross(t, e1)])


def sphere_points(center, radius, sides, axis):
    """Points on the circle (2-D) or sphere (3-D) of ``radius`` around ``center``: a regular
    ``sides``-gon with vertices at +-axis and +-its normal (2-D), or rings of ``sides`` points
    at the latitudes of sides // 2 steps with the poles on ``axis`` (3-D)."""
    center = np.asarray(center, float)
    f = _frame(axis)
    sides = 4 * max(1, sides // 4)
    phi = 2 * math.pi * np.arange(sides) / sides
    if center.size == 2:
        return center + radius * (np.outer(np.cos(phi), f[0]) + np.outer(np.sin(phi), f[1]))
    theta = math.pi * np.arange(1, sides // 2) / (sides // 2)
    th, ph = np.meshgrid(theta, phi)
    ring = (np.outer(np.cos(th).ravel(), f[0]) + np.outer((np.sin(th) * np.cos(ph)).ravel(), f[1])
            + np.outer((np.sin(th) * np.sin(ph)).ravel(), f[2]))
    return center + radius * np.vstack([ring, f[0], -f[0]])


def capsule(p, q, tol, sides) -> Polytope:
    """The points within ``tol`` (mm) of segment p-q, inscribed: hull of the end polygons."""
    axis = np.asarray(q, float) - np.asarray(p, float)
    return hull(np.vstack([sphere_points(p, tol, sides, axis), sphere_points(q, tol, sides, axis)]))


def ball(center, tol, sides, axis) -> Polytope:
    """The disc or ball of radius ``tol`` (mm) around ``center``, inscribed."""
    return hull(sphere_points(center, tol, sides, axis))


def box(lo, hi) -> Polytope:
    """The axis-aligned box lo <= x <= hi (mm)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    d = lo.size
    return Polytope(np.vstack([np.eye(d), -np.eye(d)]), np.concatenate([hi, -lo]))


def side_mask(poly, axis):
    """Facets of a capsule parallel to its ``axis``: the strip's sides, active from the start."""
    t = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.abs(poly.normals @ t) < 1e-9


def segment_distance(x, p, q):
    """Distances (n,) mm of points x (d, n) from segment p-q."""
    t = q - p
    s = np.clip(((x - p[:, None]).T @ t) / (t @ t), 0.0, 1.0)
    return np.linalg.norm(x - (p[:, None] + np.outer(t, s)), axis=0)
