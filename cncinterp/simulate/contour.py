"""Contour error: the signed shortest distance from actual points to the reference path.

    d = contour_errors(points, path)                       # against the whole polyline
    d = contour_errors(points, path, ref_index, horizon)   # within +-horizon vertices of each
                                                           # point's own reference vertex

The reference path is the polyline through the servo-rate reference samples (at 25 kHz its
chords are a few micrometres long and sag from the programmed curve by far less than a
nanometre). Each point's distance is that of the nearest segment (of equally near ones, one
where the reference rests, else the lowest index: ``_before``), found exactly: a compiled
search walks from the previous point's nearest segment to a local minimum, then scans every
group of ``GROUP`` segments whose bounding circle (and that of its super-group) could hold
one as near, so no part of the path
inside the horizon is missed (the corner an actual point cuts, a pass it strays towards).
Its numpy twin for the kernels' Python phase (jit.py) finds the same segment for all points
at once, from the circles that can hold one: the same bits. The sign is + when the point is
on the left of the direction of travel (the side G41 would offset to), - on the right.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel

#: Segments per bounding circle of the exhaustive check, and groups per super-group.
GROUP = 64
SUPER = 16
#: Relative slack on a distance where a bounding circle is tested against it: a circle is
#: skipped only when it is farther than that, so rounding never skips the nearest segment.
SLACK = 1e-9


@kernel
def _segment_distance2(px, py, path, j):
    """Squared distance from (px, py) to segment j of ``path``, and the cross product that
    gives its side."""
    ax, ay = path[j, 0], path[j, 1]
    bx, by = path[j + 1, 0] - ax, path[j + 1, 1] - ay
    qx, qy = px - ax, py - ay
    length2 = bx * bx + by * by
    u = 0.0
    if length2 > 0.0:
        u = min(1.0, max(0.0, (qx * bx + qy * by) / length2))
    dx, dy = qx - u * bx, qy - u * by
    return dx * dx + dy * dy, bx * dy - by * dx


@kernel
def _before(e2, c, k, d2, cross, j):
    """Whether segment k (squared distance e2, cross product c) comes before segment j (d2,
    cross) in the order of ``_nearest``: nearer; as near and in line with the point (c = 0: a
    stretch where the reference rests, which has no side, so the distance counts as +) where
    j is not; else the lower index."""
    if e2 != d2:
        return e2 < d2
    if (c == 0.0) != (cross == 0.0):
        return c == 0.0
    return k < j


@kernel
def _could_be_nearer(px, py, centers, radii, g, d):
    """Whether the bounding circle g can hold a point as near as d (with ``SLACK``)."""
    dx, dy = px - centers[g, 0], py - centers[g, 1]
    reach = d * (1.0 + SLACK) + radii[g]
    return dx * dx + dy * dy <= reach * reach


def _nearest_numpy(points, path, ref_index, horizon, centers, radii, super_c, super_r, out):
    """``_nearest`` in numpy (the same bits), for the kernels' Python phase: in chunks of
    points, the circles that can hold the nearest segment, level by level (super-groups,
    groups, runs of ``FINE`` segments), then their segments."""
    n_seg = path.shape[0] - 1
    lo = np.maximum(0, ref_index - horizon)
    hi = np.minimum(n_seg, ref_index + horizon)
    levels = [((super_c, super_r), GROUP * SUPER), ((centers, radii), GROUP),
              (_groups(path, FINE), FINE)]
    for s in range(0, len(points), CHUNK):
        c = slice(s, s + CHUNK)
        out[c] = _nearest_chunk(points[c], path, lo[c], hi[c], levels)


#: Points per chunk of the numpy twin (bounds its memory), and segments per circle of its
#: finest level.
CHUNK = 2048
FINE = 8


def _nearest_chunk(points, path, lo, hi, levels):
    """Signed distances of ``points`` to their nearest segment in [lo, hi) (see
    ``_nearest_numpy``)."""
    d2, _ = _distances2(points, path, lo)
    bound = np.sqrt(d2)                         # the window's first segment's: a bound
    (circles, size), finer = levels[0], levels[1:]
    pt, idx = _ranges(lo // size, (hi - 1) // size + 1)
    pt, idx = _near_circles(points, pt, idx, circles, bound, lo, hi, size)
    for circles, child in finer:
        rows, idx = _ranges(np.maximum(lo[pt] // child, idx * (size // child)),
                            np.minimum((hi[pt] - 1) // child + 1, (idx + 1) * (size // child)))
        size = child
        pt, idx = _near_circles(points, pt[rows], idx, circles, bound, lo, hi, size)
    rows, k = _ranges(np.maximum(lo[pt], idx * size), np.minimum(hi[pt], (idx + 1) * size))
    pt, k = np.r_[np.arange(len(points)), pt[rows]], np.r_[lo, k]   # each point has one
    e2, cross = _distances2(points[pt], path, k)
    order = np.lexsort((k, cross != 0.0, e2, pt))        # per point, in _before's order
    pt, e2, cross = pt[order], e2[order], cross[order]
    head = np.flatnonzero(np.r_[True, pt[1:] != pt[:-1]])
    d = np.sqrt(e2[head])
    return np.where(cross[head] < 0.0, -d, d)


def _near_circles(points, pt, idx, circles, bound, lo, hi, size):
    """The (point, circle) pairs ``pt``, ``idx`` whose circle can hold a point as near as
    the point's ``bound``, which is first lowered (in place) to the far side of each circle
    whose ``size`` segments all lie in the point's window [lo, hi)."""
    centers, radii = circles
    dist = np.hypot(points[pt, 0] - centers[idx, 0], points[pt, 1] - centers[idx, 1])
    inside = (idx * size >= lo[pt]) & ((idx + 1) * size <= hi[pt])
    np.minimum.at(bound, pt[inside], (dist[inside] + radii[idx[inside]]) * (1.0 + SLACK))
    reach = bound[pt] * (1.0 + SLACK) + radii[idx]
    keep = dist * dist <= reach * reach
    return pt[keep], idx[keep]


def _ranges(start, stop):
    """For rows r with ranges start[r] .. stop[r] - 1: each row's index repeated per value,
    and the values, in row order."""
    counts = np.maximum(stop - start, 0)
    rows = np.repeat(np.arange(len(start)), counts)
    offsets = np.cumsum(counts) - counts
    return rows, start[rows] + np.arange(counts.sum()) - offsets[rows]


def _distances2(points, path, j):
    """``_segment_distance2`` of each point to its segment ``j``, vectorised."""
    ax, ay = path[j, 0], path[j, 1]
    bx, by = path[j + 1, 0] - ax, path[j + 1, 1] - ay
    qx, qy = points[:, 0] - ax, points[:, 1] - ay
    length2 = bx * bx + by * by
    t = np.divide(qx * bx + qy * by, length2, out=np.zeros_like(length2), where=length2 > 0.0)
    u = np.where(length2 > 0.0, np.minimum(1.0, np.maximum(0.0, t)), 0.0)
    dx, dy = qx - u * bx, qy - u * by
    return dx * dx + dy * dy, bx * dy - by * dx


@kernel(python=_nearest_numpy)
def _nearest(points, path, ref_index, horizon, centers, radii, super_c, super_r, out):
    """Signed distances (into ``out``) of ``points`` to their nearest segment of ``path``
    within ``horizon`` segments of ``ref_index``, by the groups' bounding circles."""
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
            if not _could_be_nearer(px, py, super_c, super_r, sg, d):
                continue
            for g in range(max(lo // GROUP, sg * SUPER),
                           min((hi - 1) // GROUP + 1, (sg + 1) * SUPER)):
                if not _could_be_nearer(px, py, centers, radii, g, d):
                    continue
                for k in range(max(lo, g * GROUP), min(hi, (g + 1) * GROUP)):
                    e2, c = _segment_distance2(px, py, path, k)
                    if _before(e2, c, k, d2, cross, j):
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
