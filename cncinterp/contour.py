"""Contour error: the signed shortest distance from actual points to the reference path.

    d = contour_errors(points, path)

The reference path is the polyline through the servo-rate reference samples (at 25 kHz its
chords are a few micrometres long and sag from the programmed curve by far less than a
nanometre). For each actual point the nearest point of that polyline is found exactly: the
nearest vertices come from a k-d tree (scipy.spatial.cKDTree), and the point is projected onto
the segments around each candidate. The sign is + when the actual point is on the left of the
direction of travel (the side G41 would offset to), - on the right. The tangential error is
the along-path distance from that nearest point to the reference point of the same tick,
positive when the actual point lags behind.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

#: Nearest vertices examined per point; the segments on either side of each are projected on.
CANDIDATES = 4


def compact_path(path):
    """Drop consecutive repeated vertices (the reference at rest)."""
    keep = np.ones(len(path), bool)
    keep[1:] = np.any(path[1:] != path[:-1], axis=1)
    return path[keep]


def contour_errors(points, path):
    """Signed shortest distances of ``points`` (m, 2) from the polyline ``path`` (w, 2),
    same length unit: + left of the direction of travel, - right."""
    path = compact_path(path)
    m = len(points)
    if len(path) == 1:
        diff = points - path[0]
        return np.hypot(diff[:, 0], diff[:, 1])
    tree = cKDTree(path)
    k = min(CANDIDATES, len(path))
    _, idx = tree.query(points, k=k)
    idx = idx.reshape(m, k)
    # segments j -> j+1 for j in {i - 1, i} of every candidate vertex i
    seg = np.concatenate([idx - 1, idx], axis=1)
    np.clip(seg, 0, len(path) - 2, out=seg)
    a = path[seg]                                  # (m, 2k, 2)
    ab = path[seg + 1] - a
    ap = points[:, None, :] - a
    length2 = np.einsum("mkd,mkd->mk", ab, ab)
    u = np.clip(np.einsum("mkd,mkd->mk", ap, ab) / np.maximum(length2, 1e-300), 0.0, 1.0)
    foot = a + u[..., None] * ab
    off = points[:, None, :] - foot
    dist2 = np.einsum("mkd,mkd->mk", off, off)
    best = np.argmin(dist2, axis=1)
    rows = np.arange(m)
    d = np.sqrt(dist2[rows, best])
    ab_b, off_b = ab[rows, best], off[rows, best]
    side = np.where(ab_b[:, 0] * off_b[:, 1] - ab_b[:, 1] * off_b[:, 0] < 0.0, -1.0, 1.0)
    return side * d
