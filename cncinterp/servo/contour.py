"""Contour error: the signed shortest distance from actual points to the reference path.

    d = contour_errors(points, path)                       # against the whole polyline
    d = contour_errors(points, path, ref_index, horizon)   # within +-horizon vertices of each
                                                           # point's own reference vertex

The reference path is the polyline through the servo-rate reference samples (at 25 kHz its
chords are a few micrometres long and sag from the programmed curve by far less than a
nanometre). The nearest point of that polyline is found exactly, by a compiled search: a walk
from the previous point's nearest segment to a local minimum, then every group of
``GROUP`` segments whose bounding circle (and that of its super-group) could hold a nearer
point is scanned, so no part of
the path inside the horizon is missed (the corner an actual point cuts, a pass it strays
towards). The sign is + when the point is on the left of the direction of travel (the side
G41 would offset to), - on the right.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Segments per bounding circle of the exhaustive check, and groups per super-group.
GROUP = 64
SUPER = 16


@njit(cache=True)
def _segment_distance2(px, py, path, j):
    ax, ay = path[j, 0], path[j, 1]
    bx, by = path[j + 1, 0] - ax, path[j + 1, 1] - ay
    qx, qy = px - ax, py - ay
    length2 = bx * bx + by * by
    u = 0.0
    if length2 > 0.0:
        u = min(1.0, max(0.0, (qx * bx + qy * by) / length2))
    dx, dy = qx - u * bx, qy - u * by
    return dx * dx + dy * dy, bx * dy - by * dx


@njit(cache=True)
def _could_be_nearer(px, py, centers, radii, g, d):
    """Whether the bounding circle g can hold a point nearer than d (ties don't count)."""
    dx, dy = px - centers[g, 0], py - centers[g, 1]
    reach = d * (1.0 - 1e-12) + radii[g]
    return dx * dx + dy * dy < reach * reach


@njit(cache=True)
def _nearest(points, path, ref_index, horizon, centers, radii, super_c, super_r, out):
    n_seg = path.shape[0] - 1
    best_j = max(0, min(n_seg - 1, ref_index[0]))
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        lo = max(0, ref_index[i] - horizon)
        hi = min(n_seg, ref_index[i] + horizon)          # segments lo .. hi - 1
        j = min(max(best_j, lo), hi - 1)
        d2, cross = _segment_distance2(px, py, path, j)
        for step in (1, -1):                             # walk downhill both ways
            k = j + step
            while lo <= k < hi:
                e2, c = _segment_distance2(px, py, path, k)
                if e2 >= d2:
                    break                                # the scan below covers plateaus
                j, d2, cross = k, e2, c
                k += step
        d = math.sqrt(d2)
        span = GROUP * SUPER
        for sg in range(lo // span, (hi - 1) // span + 1):
            if d2 == 0.0:
                break                                    # on the path: nothing is nearer
            if not _could_be_nearer(px, py, super_c, super_r, sg, d):
                continue
            for g in range(max(lo // GROUP, sg * SUPER),
                           min((hi - 1) // GROUP + 1, (sg + 1) * SUPER)):
                if not _could_be_nearer(px, py, centers, radii, g, d):
                    continue
                for k in range(max(lo, g * GROUP), min(hi, (g + 1) * GROUP)):
                    e2, c = _segment_distance2(px, py, path, k)
                    if e2 < d2:
                        j, d2, cross = k, e2, c
                d = math.sqrt(d2)
        best_j = j
        out[i] = -d if cross < 0.0 else d


def _bounding_circles(v):
    """Centre and radius of a circle around each row of points v (g, n, 2)."""
    centers = 0.5 * (v.min(axis=1) + v.max(axis=1))
    radii = np.sqrt(np.max(np.sum((v - centers[:, None, :]) ** 2, axis=2), axis=1))
    return centers, radii * (1 + 1e-12) + 1e-300


def _groups(path, size):
    """Bounding circles of the vertices of each run of ``size`` segments."""
    n_seg = len(path) - 1
    n_g = (n_seg + size - 1) // size
    padded = np.concatenate([path, np.repeat(path[-1:], n_g * size + 1 - len(path), axis=0)])
    return _bounding_circles(
        np.lib.stride_tricks.sliding_window_view(padded, (size + 1, 2))[::size, 0])


def contour_errors(points, path, ref_index=None, horizon=None):
    """Signed shortest distances of ``points`` (m, 2) from the polyline ``path`` (w, 2), same
    length unit: + left of the direction of travel, - right. With ``ref_index`` (m,) and
    ``horizon``, point i is measured against the segments within ``horizon`` of vertex
    ref_index[i] only (the streaming window)."""
    points = np.ascontiguousarray(points, float)
    path = np.ascontiguousarray(path, float)
    m = len(points)
    if len(path) < 2:
        diff = points - path[0]
        return np.hypot(diff[:, 0], diff[:, 1])
    if ref_index is None:
        ref_index = np.zeros(m, np.int64)
        horizon = len(path)
    centers, radii = _groups(path, GROUP)
    super_c, super_r = _groups(path, GROUP * SUPER)
    out = np.empty(m)
    _nearest(points, path, np.ascontiguousarray(ref_index, np.int64), int(horizon), centers,
             radii, super_c, super_r, out)
    return out
