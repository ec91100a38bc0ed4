"""Ranks of increasing keys among edges that never decrease, by a merge rather than a
bisection per key (np.searchsorted's counts): the time law's nodes at sample times and the
fixed knots' path positions (timelaw.py, speed_law.py), the ramps and the increments' ends
at tick times (resample.py). Keys are times (s) or path positions (mm).
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel


def rank(edges, keys, side="right"):
    """np.searchsorted(edges, keys, side) for increasing ``keys`` (sample times, s, or path
    positions, mm): a merge when ``edges`` never decrease, as the time law's nodes, the
    ramps' and knots' times and the increments' ends do."""
    out = np.empty(len(keys), np.int64)
    if merge_rank(edges, keys, out, side == "right"):
        return out
    return np.searchsorted(edges, keys, side=side)


@kernel
def merge_rank(edges, keys, out, at_too):
    """Into ``out``: how many ``edges`` are before each key (``at_too``: or at it), walking
    both in order. Returns False (``out`` unusable) when ``edges`` or ``keys`` decrease
    somewhere (or hold a NaN)."""
    for a in (edges, keys):
        for i in range(len(a) - 1):
            if not a[i] <= a[i + 1]:
                return False
    k = 0
    for i in range(len(keys)):
        while k < len(edges) and (edges[k] < keys[i] or at_too and edges[k] == keys[i]):
            k += 1
        out[i] = k
    return True
