"""Jerk limits (``jmax`` under ``[axes.NAME]``, mm/s^3): a moving average of the servo positions.

    shape = JerkShape.of(machine)          # None: no axis has a jmax (the plan is unchanged)
    items = shape.items(items, default_tol) # after the smoother: rests, curve speed caps
    filt = JerkFilter(shape, start)        # after the resampler, on the servo ticks
    pos, line = filt.push(pos, line)       # ...for each block of ticks
    pos, line = filt.finish()

The plan without jerk limits keeps every axis within ``amax``: the second difference of its
servo positions is at most amax T^2. Its moving average over N ticks, y[k] = (x[k-N+1] + ...
+ x[k]) / N, has the third difference (x[k] - 2 x[k-1] + x[k-2] - (the same N ticks earlier))
/ N, at most 2 amax T^2 / N. With N T >= 2 amax_j / jmax_j on every axis j, the filtered
positions keep |x[k+3] - 3 x[k+2] + 3 x[k+1] - x[k]| / T^3 <= jmax_j exactly, whatever the plan
underneath did: at joins, stops, dwells, chunk boundaries, in rapids. A mean of points within
the velocity, acceleration and feed limits is within them too (each is a convex bound).

What the average costs, and how the stages pay it:
- it lags the plan by (N - 1) T / 2 and adds (N - 1) T to the cycle time, at the end;
- it rounds what it averages: where the path turns, the mean of N positions leaves the path.
  So every join where the path turns by more than the deviation allows (a corner the smoother
  left, an exact corner, a G61 stop) becomes a rest of N + 1 ticks, which the average crosses
  exactly; so does a join where the programmed feed or the rapid mode changes (a mean mixes the
  speeds of both lines) or G64 R's mode. Programmed stops and dwells get the same N + 1 ticks
  more, so the written rest still lasts the dwell.
- on a curve the mean of N points leaves it by a bound that grows with the curvature and the
  window's span of path (``JerkShape._curve_speed``); the speed on every curved segment is
  capped to keep that within the deviation share ``DEVIATION_SHARE`` of the tolerance in
  force (within ``EXACT_DEVIATION`` without one). The rest of the tolerance goes to the band
  and the blends.

The average is computed exactly: positions are counted in units of 2^-40 mm from the start and
summed as integers modulo 2^64 (numpy's unsigned arithmetic wraps), the window's sum taken
relative to its newest tick so that it fits; the only rounding is the final division. The
same input gives the same doubles on any CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import portable_math as pm
from .geometry import Segment, turn_angle
from .motion_types import Stop

#: Share of a tolerance given to the moving average's deviation on curves; the band and the
#: blends get the rest.
DEVIATION_SHARE = 0.5
#: The deviation (mm) the average may add where no tolerance is in force (exact mode, whose
#: allowance is 1 um; its corners become rests, so only curves use it).
EXACT_DEVIATION = 5e-4
#: Rest samples written before the first and after the last tick (not in the cycle time), so
#: the stream starts and ends at zero acceleration for a check of its third differences.
PAD = 3
#: Resolution (mm) of the exact sums.
UNIT = 1.0 / 1099511627776.0     # 2^-40
#: Relative room left between the plan's acceleration and the amax that sets N.
MARGIN = 1e-9


@dataclass(frozen=True)
class JerkShape:
    """The moving average's length ``window`` (ticks) for a machine with jerk limits, and the
    servo ``period`` (s)."""

    window: int
    period: float
    accel: float = math.inf          # bound (mm/s^2) on the path acceleration, |amax|

    @classmethod
    def of(cls, machine):
        """The shape for ``machine``, or None where no axis has a ``jmax``."""
        if not machine.jerk_limited:
            return None
        T = float(machine.servo_period)
        need = 2.0 * machine.amax * (1.0 + MARGIN) / machine.jmax     # s, inf-safe: 0 without
        # the quantisation of the sums moves a second difference by 4 UNIT at most
        need = need + 4.0 * UNIT / (machine.jmax * T * T)
        return cls(max(int(math.ceil(float(np.max(need)) / T)), 1), T,
                   float(np.sqrt(np.sum(machine.amax * machine.amax))))

    @property
    def span(self) -> float:
        """Time (s) the average spans, N T."""
        return self.window * self.period

    @property
    def rest(self) -> float:
        """Hold (s) that lets the average cross a rest exactly: N + 1 ticks."""
        return (self.window + 1) * self.period

    def base_tolerance(self, tolerance):
        """The share of a tolerance (mm; None stays None) left to the band and the blends."""
        return None if tolerance is None else tolerance * (1.0 - DEVIATION_SHARE)

    def shrink(self, items):
        """``items`` with each segment's G64 P tolerance (``blend``) cut to its base share."""
        for item in items:
            if isinstance(item, Segment) and item.blend:
                item.blend = self.base_tolerance(item.blend)
            yield item

    def deviation(self, seg, default_tol) -> float:
        """Deviation (mm) the average may add on ``seg`` (its base tolerance or the default,
        both after ``shrink``)."""
        tol = default_tol if seg.blend is None else seg.blend
        if not tol:
            return EXACT_DEVIATION
        return tol * DEVIATION_SHARE / (1.0 - DEVIATION_SHARE)

    def items(self, items, default_tol):
        """The segments and stops of ``items`` (after the smoother) with the rests and caps
        above: a ``Stop(reason="jerk")`` of ``rest`` s at each join the average must not
        cross moving, ``rest`` more at every programmed stop but the last, and the feed of
        every curved segment capped."""
        last, last_feed, rest_before = None, 0.0, True
        queue, waiting = [], []        # the last segment and what followed it; after a stop

        def release(rest_after):
            self._cap(last, default_tol, isolated=rest_before and rest_after)
            yield from queue
            queue.clear()

        for item in items:
            if isinstance(item, Stop) or (waiting and not isinstance(item, Segment)):
                if last is not None:
                    yield from release(True)
                    last = None
                waiting.append(item)
                continue
            if waiting:                        # motion follows: the last stop rests longer
                next(x for x in reversed(waiting) if isinstance(x, Stop)).hold += self.rest
                yield from waiting
                waiting = []
            if not isinstance(item, Segment):
                queue.append(item) if last is not None else (yield item)
                continue
            rest = True
            if last is not None:
                rest = self._must_rest(last, last_feed, item, default_tol)
                yield from release(rest)
                if rest:
                    yield Stop(last.line, self.rest, reason="jerk")
            last, last_feed, rest_before = item, item.feed, rest    # the feed before its cap
            queue.append(item)
        if last is not None:
            yield from release(True)
        yield from waiting

    def _cap(self, seg, default_tol, isolated=False):
        """Cap the feed of a curved ``seg`` so the average's deviation stays within its share:
        the larger of two speeds that each keep it there (``_curve_speed``; ``isolated``: a
        rest at both ends, so no faster neighbour shares a window with it)."""
        if seg.curvature > 0.0 and not seg.rapid:
            seg.feed = min(seg.feed, self._curve_speed(seg.curvature,
                                                       self.deviation(seg, default_tol),
                                                       isolated))

    def _curve_speed(self, kappa, e, isolated=False) -> float:
        """Path speed (mm/s) on a curve of curvature ``kappa`` (1/mm) at which the average of
        a window leaves it by ``e`` (mm) at most, by the better of two bounds:
        - the window's points lie within a path length S = v N T, at most k S^2 / 2 from the
          curve wherever they sit (a line's points with a curve's: the hull of both);
        - about the mean path position s of the window, p(s') = p(s) + t (s' - s) + r with
          |r| <= k (s' - s)^2 / 2, so the mean leaves the curve by k Var(s') / 2 at most, and
          N points whose steps are at most D apart have Var <= D^2 (N^2 - 1) / 12. A step next
          to the curve, within the window's time of it, is at most (v + A N T) T: the speed
          falls to v within that time at the path acceleration A <= |amax|; between two rests
          (``isolated``) every step of a window on the curve is at most v T."""
        span, n = self.span, self.window
        hull = math.sqrt(2.0 * e / kappa) / span
        spread = math.sqrt(24.0 * e / kappa) / (self.period * math.sqrt(max(n * n - 1, 1)))
        return max(hull, spread - (0.0 if isolated else self.accel * span))

    def _must_rest(self, a, a_feed, b, default_tol) -> bool:
        """Whether the join from ``a`` (programmed feed ``a_feed`` mm/s, before its cap) into
        ``b`` needs a rest: the feed, the rapid mode or
        G64 R's mode changes, or the path turns by more than the average may round at the
        faster leg's speed (a window of span S over a turn theta leaves it by (S/2) sin(theta/2)
        at most; a quarter of the deviation share goes to it)."""
        if a.rapid != b.rapid or a.jerk != b.jerk or (not a.rapid and a_feed != b.feed):
            return True
        theta = turn_angle(a.tangent(a.length), b.tangent(0.0))
        if theta <= 0.0:
            return False
        e = 0.25 * min(self.deviation(a, default_tol), self.deviation(b, default_tol))
        speed = max(a_feed, b.feed) if not a.rapid else 1e300
        return 0.5 * speed * self.span * pm.sin(0.5 * theta) > e


class JerkFilter:
    """The moving average over ``shape.window`` servo ticks, streamed: ``push(pos, line)``
    takes consecutive ticks (m, d) mm and their source lines and returns as many filtered
    ticks; ``finish()`` returns the N - 1 ticks that finish the average. Each filtered tick
    carries the line of the newest tick in its window. (The writer adds the ``PAD`` rest
    ticks at both ends: planner.plan_chunks.)"""

    def __init__(self, shape: JerkShape):
        self.n = shape.window
        self.origin = None                 # the first tick (mm): counts are relative to it
        self.hist = None                   # (n, d) int64 counts of the last n ticks
        self.line = 0

    def _counts(self, pos):
        return np.rint((np.asarray(pos, float) - self.origin) / UNIT).astype(np.int64)

    def push(self, pos, line):
        pos = np.asarray(pos, float)
        if len(pos) == 0:
            return pos, np.asarray(line, np.int64)
        if self.origin is None:
            self.origin = pos[0].copy()
            self.hist = np.zeros((self.n, pos.shape[1]), np.int64)
        out = self._average(self._counts(pos))
        line = np.asarray(line, np.int64)
        self.line = int(line[-1])
        return out, line

    def finish(self):
        """The ticks after the last one pushed, up to the first with the average at rest."""
        if self.origin is None or self.n == 1:
            return np.zeros((0, 0)), np.zeros(0, np.int64)
        tail = np.repeat(self.hist[-1:], self.n - 1, axis=0)
        out = self._average(tail)
        return out, np.full(len(out), self.line, np.int64)

    def _average(self, counts):
        """Mean (mm) of each tick's window of n counts, the history before them included."""
        n, m = self.n, len(counts)
        full = np.concatenate([self.hist, counts])
        prefix = np.cumsum(full.view(np.uint64), axis=0, dtype=np.uint64)
        window = prefix[n:n + m] - prefix[:m]             # ticks i+1..n+i of ``full``
        offset = (window - counts.view(np.uint64) * np.uint64(n)).view(np.int64)
        self.hist = full[-n:]
        return self.origin + (counts + offset / n) * UNIT
