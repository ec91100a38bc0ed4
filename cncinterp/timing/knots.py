"""A long segment's knots piece by piece, for the nominal interpolator (interpolate.py).

    piece = LongSegment.start(length, step, first, flank_start, ends, reach, chunk, least)
    while (knots := piece.head()) is not None:     # (s mm, exact) farther than ``reach``
        ...                                        # mm from the end
    s, exact, carry = piece.tail(flank_end, end_end, slow_end)   # the rest, once known

A long segment's knots depend on what follows it only within a bounded distance of its end
(a corner's flank, a grid next to a slow end): ``LongSegment`` hands out the knots before
that distance as they are needed, so that a move of any length or feed is planned in pieces
of about ``interpolate.CHUNK`` knots; together the pieces are interpolate._knots' values,
knot for knot. Distances are arc lengths along the segment (mm).
"""

from __future__ import annotations

import math

import numpy as np

class LongSegment:
    """The knots of one long segment, head first (module docstring): the regular knots
    ``first + i * delta`` every ``step`` mm (np.arange's values), a corner's flank of
    ``flank_start`` mm and the grid of a slow start at the start, those within ``tiny`` of
    the knot before dropped, as interpolate._knots lays them. ``ends`` = (grids,
    start_end, start_reach): the interpolator's function that lays the grids next to slow
    ends (interpolate._end_grids, passed in: it is that module's), the start's (scale,
    lead) in mm, and how far (mm) its grid reaches. ``head()`` gives (s, exact) of the next
    ``chunk`` regular knots or so while they lie more than ``reach`` mm before the end, else
    None; ``tail(...)`` the rest and the carry (mm) into the next segment."""

    def __init__(self, length, step, first, flank_start, ends, reach, chunk):
        self.length, self.step, self.first = float(length), float(step), float(first)
        self.lo = float(flank_start)
        self.grids, self.start_end, start_reach = ends
        self.delta = (self.first + self.step) - self.first
        self.tiny = 1e-6 * self.step
        self.chunk = int(chunk)
        self.i = 0                    # the next regular knot's index
        self.prev = 0.0               # the last knot handed out, before the filter of twins
        self.last_regular = None      # mm: the last regular knot handed out
        self.limit = int(math.floor((self.length - reach - self.first) / self.step))
        start_reach = self.lo + start_reach + 2.0 * self.step
        self.first_piece = max(int(math.ceil((start_reach - self.first) / self.step)) + 2,
                               self.chunk)

    @classmethod
    def start(cls, length, step, first, flank_start, ends, reach, chunk, least):
        """A LongSegment where the segment has over ``least`` regular knots and its start's
        and end's reaches leave ``chunk`` knots between them, else None."""
        if not (step > 0 and length / step > least):
            return None
        piece = cls(length, step, first, flank_start, ends, reach, chunk)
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
            s, ex = self.grids(s, ex, self.lo, self.length, self.step,
                               (self.start_end, (0.0, 0.0)))
        self.i = i1
        if len(r):
            self.last_regular = r[-1]
        return self._untwinned(s, ex, last=False)

    def tail(self, flank_end, end_end, slow_end):
        """(s, exact, carry): the knots after the head, with a corner's flank of
        ``flank_end`` mm and the grid of a slow end (``end_end``: (scale, lead), mm; laid
        where ``slow_end``) at the end, and the carry (mm of the next nominal increment
        travelled at the end)."""
        step, lo, length = self.step, self.lo, self.length
        hi = length - flank_end
        n = int(math.ceil((hi - self.first) / step)) if self.first < hi else 0
        gap = 0.5 * step if flank_end > 0 else self.tiny
        r = self.regular(self.i, max(n, self.i))
        r = r[(r > lo + self.tiny) & (r < hi - gap)]
        s = np.concatenate([r, [hi] if flank_end > 0 else [], [length]])
        ex = np.zeros(len(s), bool)
        ex[-1] = flank_end > 0
        s, ex = self.grids(s, ex, lo, hi, step, ((0.0, 0.0), end_end))
        if len(r):
            self.last_regular = r[-1]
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
