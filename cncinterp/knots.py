"""Knots along one segment (the nominal interpolator's, interpolate.py): the grids next to its
slow ends, and a long segment's knots piece by piece.

    piece = LongSegment.start(length, step, first, flank_start, start_end, reach)
    while (knots := piece.head()) is not None:     # (s mm, exact) farther than ``reach``
        ...                                        # mm from the end
    s, exact, carry = piece.tail(flank_end, end_end)   # the rest, once the end is known

A long segment's knots depend on what follows it only within a bounded distance of its end
(a corner's flank, a grid next to a slow end): ``LongSegment`` hands out the knots before
that distance as they are needed, so that a move of any length or feed is planned in pieces
of about ``interpolate.CHUNK`` knots; together the pieces are interpolate._knots' values,
knot for knot. Distances are arc lengths along the segment (mm).
"""

from __future__ import annotations

import math

import numpy as np

#: A join is slow, and gets a knot grid, where its speed covers less than this share of the
#: regular step in a grid period (a grid next to a join passed near the feed buys nothing and
#: adds knots whose short windows the optimizer's greedy passes handle worse).
SLOW_JOIN = 0.1


def slow(lead, step) -> bool:
    """Whether an end whose speed covers ``lead`` mm in a servo period gets a knot grid
    against the regular ``step`` (mm): at a stop (lead 0), or under ``SLOW_JOIN`` of it."""
    return lead < SLOW_JOIN * step


def end_grid(scale, lead, step):
    """Distances (mm) from a slow end of the knots next to it: the knots of a start at
    constant acceleration from the end's speed, sampled every servo period,
    d_i = lead * i + scale * i^2 / 2 (``lead`` = speed * T, ``scale`` = acceleration * T^2),
    while their spacing stays below ``step``; empty when the end is not slow."""
    if scale <= 0 or not slow(lead, step):
        return np.empty(0)
    n = int(np.ceil((step - lead) / scale))
    i = np.arange(1, n + 1)
    return lead * i + 0.5 * scale * i**2


def end_grids(s, ex, lo, hi, step, ends):
    """Replace the regular knots next to the slow ends of [lo, hi] (a stop, or a corner or
    join the path passes slowly) by grids spaced like a start at constant acceleration from
    that end's speed (``end_grid``), so the time per increment stays near the servo period
    there as well; ``ends`` holds (scale, lead) in mm for the start and the end. Where both
    grids meet they end at the point where their speeds are equal. Returns (s, exact)."""
    length = hi - lo
    grids = [end_grid(sc, lead, step) for sc, lead in ends]
    if not len(grids[0]) and not len(grids[1]):
        return s, ex
    cut = [length, length]
    meet = len(grids[0]) and len(grids[1]) and grids[0][-1] + grids[1][-1] >= length
    if meet and ends[0][1] == 0.0 and ends[1][1] == 0.0:
        # Rest to rest: one grid mirrored, meeting exactly at the middle.
        k = max(1, int(round(math.sqrt(length / min(ends[0][0], ends[1][0])))))
        d = 0.5 * (length / k**2) * np.arange(1, k + 1) ** 2     # d_k = length / 2
        grids, cut = [d, d[:-1]], [length, length]
    elif meet:
        # Speeds v^2 = (lead/T)^2 + 2 (scale/T^2) x from each end are equal at x from the start.
        (sc0, l0), (sc1, l1) = ends
        x = (l1 * l1 - l0 * l0 + 2.0 * sc1 * length) / (2.0 * (sc0 + sc1))
        x = min(max(x, 0.0), length)
        cut = [x, length - x]
        # No sliver before the meeting knot: each grid stops half its next spacing short.
        grids = [g[g + 0.5 * (lead + sc * (np.arange(1, len(g) + 1) + 0.5)) < c]
                 for g, c, (sc, lead) in zip(grids, cut, ends)]
        grids[0] = np.append(grids[0], x)
    drop = np.zeros(len(s), bool)
    added = []
    for end, d in enumerate(grids):
        d = d[(d > 0) & (d < length)]
        if not len(d):
            continue
        margin = min(cut[end] if meet else d[-1] + 0.5 * step, length)
        if end == 0:
            drop |= (s > lo) & (s < lo + margin) & ~ex
            added.append(lo + d)
        else:
            drop |= (s < hi) & (s > hi - margin) & ~ex
            added.append(hi - d)
    if added:
        s, ex = s[~drop], ex[~drop]
        grid = np.concatenate(added)
        s = np.concatenate([s, grid])
        ex = np.concatenate([ex, np.zeros(len(grid), bool)])
        order = np.argsort(s, kind="stable")
        s, ex = s[order], ex[order]
    return s, ex




class LongSegment:
    """The knots of one long segment, head first (module docstring): the regular knots
    ``first + i * delta`` every ``step`` mm (np.arange's values), a corner's flank of
    ``flank_start`` mm and the grid of a slow start (``start_end``: its (scale, lead), mm)
    at the start, those within ``tiny`` of the knot before dropped, as interpolate._knots
    lays them. ``head()`` gives (s, exact) of the next ``chunk`` regular knots or so while
    they lie more than ``reach`` mm before the end, else None; ``tail(flank_end, end_end)``
    the rest and the carry (mm) into the next segment."""

    def __init__(self, length, step, first, flank_start, start_end, reach, chunk):
        self.length, self.step, self.first = float(length), float(step), float(first)
        self.lo = float(flank_start)
        self.start_end = start_end
        self.delta = (self.first + self.step) - self.first
        self.tiny = 1e-6 * self.step
        self.chunk = int(chunk)
        self.i = 0                    # the next regular knot's index
        self.prev = 0.0               # the last knot handed out, before the filter of twins
        self.last_regular = None      # mm: the last regular knot handed out
        self.limit = int(math.floor((self.length - reach - self.first) / self.step))
        grid = end_grid(start_end[0], start_end[1], step)
        start_reach = self.lo + (grid[-1] if len(grid) else 0.0) + 2.0 * self.step
        self.first_piece = max(int(math.ceil((start_reach - self.first) / self.step)) + 2,
                               self.chunk)

    @classmethod
    def start(cls, length, step, first, flank_start, start_end, reach, chunk, least):
        """A LongSegment where the segment has over ``least`` regular knots and its start's
        and end's reaches leave ``chunk`` knots between them, else None."""
        if not (step > 0 and length / step > least):
            return None
        piece = cls(length, step, first, flank_start, start_end, reach, chunk)
        return piece if piece.limit > piece.first_piece + piece.chunk else None

    def regular(self, i0, i1):
        """The regular knots i0 <= i < i1 (mm): np.arange(first, ., step)'s values."""
        r = self.first + np.arange(i0, i1) * self.delta
        if i0 <= 1 < i1:
            r[1 - i0] = self.first + self.step         # np.arange's second value
        return r

    def head(self):
        """(s, exact) of the next knots that nothing after the segment can move, or None."""
        i0 = self.i
        if i0 >= self.limit:
            return None
        i1 = min(i0 + (self.first_piece if i0 == 0 else self.chunk), self.limit)
        r = self.regular(i0, i1)
        r = r[r > self.lo + self.tiny]
        s, ex = r, np.zeros(len(r), bool)
        if i0 == 0:
            if self.lo > 0:
                s, ex = np.append(self.lo, r), np.append(True, ex)
            s, ex = end_grids(s, ex, self.lo, self.length, self.step,
                              (self.start_end, (0.0, 0.0)))
        self.i = i1
        if len(r):
            self.last_regular = r[-1]
        return self._untwinned(s, ex, last=False)

    def tail(self, flank_end, end_end):
        """(s, exact, carry): the knots after the head, with a corner's flank of
        ``flank_end`` mm and the grid of a slow end (``end_end``: (scale, lead), mm) at the
        end, and the carry (mm of the next nominal increment travelled at the end)."""
        step, lo, length = self.step, self.lo, self.length
        hi = length - flank_end
        n = int(math.ceil((hi - self.first) / step)) if self.first < hi else 0
        gap = 0.5 * step if flank_end > 0 else self.tiny
        r = self.regular(self.i, max(n, self.i))
        r = r[(r > lo + self.tiny) & (r < hi - gap)]
        s = np.concatenate([r, [hi] if flank_end > 0 else [], [length]])
        ex = np.zeros(len(s), bool)
        ex[-1] = flank_end > 0
        s, ex = end_grids(s, ex, lo, hi, step, ((0.0, 0.0), end_end))
        if len(r):
            self.last_regular = r[-1]
        slow_end = end_end[0] > 0 and slow(end_end[1], step)
        last = self.last_regular if flank_end == 0 and not slow_end else None
        s, ex = self._untwinned(s, ex, last=True)
        return s, ex, (length - last) if last is not None else 0.0

    def _untwinned(self, s, ex, last):
        """``s``, ``ex`` without knots within ``tiny`` of the one before (the segment's
        ``last`` knot stays)."""
        keep = np.diff(s, prepend=self.prev) > self.tiny
        if last:
            keep[-1] = True
        if len(s):
            self.prev = s[-1]
        return s[keep], ex[keep]
