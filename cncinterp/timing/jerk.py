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

from .. import portable_math as pm
from ..path.parabola import Parabola
from ..stream.items import Stop
from ..stream.segments import Line, Segment, turn_angle
from .jerk_legs import (BlendLog, along_limit, corner_lines, line_like, polyline_motion,
                        ramp_time, straight_motion)
from .scurve import SCurve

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
    tight: int = 1                   # amax / (jmax T) ticks: the window where it may do
    amax: tuple = ()                 # per axis, mm/s^2
    jmax: tuple = ()                 # per axis, mm/s^3 (inf: none)
    vmax: tuple = ()                 # per axis, mm/s

    @classmethod
    def of(cls, machine):
        """The shape for ``machine``, or None where no axis has a ``jmax``."""
        if not machine.jerk_limited:
            return None
        T = float(machine.servo_period)
        need = 2.0 * machine.amax * (1.0 + MARGIN) / machine.jmax     # s, inf-safe: 0 without
        # the quantisation of the sums moves a second difference by 4 UNIT at most
        need = need + 4.0 * UNIT / (machine.jmax * T * T)
        tight = int(math.ceil(float(np.max(machine.amax / machine.jmax)) / T - 1e-9))
        return cls(max(int(math.ceil(float(np.max(need)) / T)), 1), T,
                   float(np.sqrt(np.sum(machine.amax * machine.amax))), max(tight, 1),
                   tuple(float(a) for a in machine.amax), tuple(float(j) for j in machine.jmax),
                   tuple(float(v) for v in machine.vmax))

    def fits(self, start, counts) -> bool:
        """Whether the moving average over ``tight`` ticks keeps jmax on the stretch of
        ``counts`` (int64, UNIT) from and back to rest at ``start`` and ``counts[-1]``: no
        axis's second difference changes by more than jmax ``tight`` T^3 over ``tight``
        ticks (exactly, on the integers)."""
        n, T = self.tight, self.period
        second = np.diff(_from_rest(start, counts, n + 2), 2, axis=0)
        change = np.abs(second[n:] - second[:-n])
        limit = np.asarray(self.jmax) * (n * T * T * T / UNIT)
        return bool(np.all(change <= limit))

    def keeps_limits(self, start, pos) -> bool:
        """Whether ticks ``pos`` (m, d) mm from and to rest (at ``start`` and ``pos[-1]``)
        keep every axis within amax and jmax (their second and third differences)."""
        T = self.period
        full = _from_rest(start, pos, 3)
        acc = np.abs(np.diff(full, 2, axis=0)).max(axis=0) / (T * T)
        jerk = np.abs(np.diff(full, 3, axis=0)).max(axis=0) / (T * T * T)
        return bool(np.all(acc <= np.asarray(self.amax)) and np.all(jerk <= np.asarray(self.jmax)))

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
        """``items`` with each segment's G64 P tolerance (``blend``) cut to its base share,
        and none on a move followed by one of the other G64 R mode, so that no blend joins
        the two modes (a corner takes the smaller tolerance of its legs): each segment is
        held until the next arrives."""
        queue = []                         # the last segment and the items after it
        for item in items:
            if isinstance(item, Segment):
                if item.blend:
                    item.blend = self.base_tolerance(item.blend)
                if queue and queue[0].jerk != item.jerk:
                    queue[0].blend = 0.0
                yield from queue
                queue = [item]
            elif queue:
                queue.append(item)
            else:
                yield item
        yield from queue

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
        every curved segment capped; a blend between two straight moves where a rest is
        faster becomes that corner (``_stop_corners``), and every blend carries the deviation
        the shaping may add on it (``jerk_room``, mm: jerk_legs.polyline_motion's bound)."""
        last, last_feed, rest_before = None, 0.0, True
        queue, waiting = [], []        # the last segment and what followed it; after a stop
        items = self._stop_corners(items, default_tol)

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
            if isinstance(item, Parabola):     # the deviation a polyline may add there
                item.jerk_room = self.deviation(item, default_tol)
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

    def _stop_corners(self, items, default_tol):
        """``items`` with each blend between two straight moves that ``_stop_is_faster``
        replaced by the corner it rounds: the two moves extended to its control point (the
        band holds it within the tolerance, as it holds an exact corner), where ``items``
        then rests (``_must_rest``), so that the stretches on both sides are shaped apart (a
        straight one as an S-curve). Not in a stretch of straight moves and blends alone
        that would rest at every corner (``_polyline_runs``): jerk_legs.polyline_motion
        rests at each of its corners without a rest's two ticks. The items are looked at ``LOOKAHEAD`` at a time, or up to the
        next stop."""
        held, window, fresh = [], [], True
        for item in items:
            window.append(item)
            if isinstance(item, Stop) or len(window) >= LOOKAHEAD:
                keep = self._polyline_runs(window, fresh, isinstance(item, Stop), default_tol)
                yield from self._corners_in(window, keep, held, default_tol)
                window, fresh = [], isinstance(item, Stop)
        keep = self._polyline_runs(window, fresh, True, default_tol)
        yield from self._corners_in(window, keep, held, default_tol)
        yield from held

    def _corners_in(self, window, keep, held, default_tol):
        """The items of ``window`` with the corners ``_stop_corners`` rests at (not where
        ``keep`` is true for the move after the blend); ``held`` (the last straight move and
        a blend after it) carries over from one window to the next."""
        for item, kept in zip(window, keep, strict=True):
            if not kept and len(held) == 2 and corner_lines(held[0], held[1], item) and \
                    self._stop_is_faster(held[0], held[1], item, default_tol):
                ctrl = held[1].ctrl
                yield line_like(held[0], held[0].start, ctrl)
                held[:] = [line_like(item, ctrl, item.end)]
                continue
            if len(held) == 1 and isinstance(item, Parabola):
                held.append(item)
                continue
            yield from held
            held[:] = [item] if isinstance(item, Line) else []
            if not held:
                yield item

    def _polyline_runs(self, window, fresh, closed, default_tol) -> list:
        """For each item of ``window``, whether it is in a run of straight feed moves and
        blends alone between two rests ``items`` makes (a stop, a change of feed, rapid or
        G64 R mode: ``_must_rest``), short enough at their feeds that its stretch is held
        whole (``SECTION``), where a rest is faster at every corner (jerk_legs then rests at
        all of them, without a rest's ticks; at some of them only, ``_stop_corners`` does);
        ``fresh``: the window follows a stop, ``closed``: it ends one."""
        runs, run, last = [], [], None
        for item in window:
            if isinstance(item, Segment):
                if last is not None and (last.rapid != item.rapid or last.jerk != item.jerk
                                         or last.feed != item.feed):
                    runs.append(run)
                    run = []
                last = item
            run.append(item)
        runs.append(run)
        keep = []
        for k, run in enumerate(runs):
            time, plain = 0.0, (fresh or k > 0) and (closed or k < len(runs) - 1)
            for item in run:
                if isinstance(item, Segment):
                    plain = plain and not item.rapid and item.feed > 0.0 and \
                        isinstance(item, (Line, Parabola))
                    time += item.length / item.feed if plain else 0.0
            plain = plain and time < 0.5 * SECTION * self.period
            keep += [plain and self._all_stop(run, default_tol)] * len(run)
        return keep

    def _all_stop(self, run, default_tol) -> bool:
        """Whether every blend of ``run`` is between two straight moves (``corner_lines``)
        and ``_stop_is_faster`` there."""
        return all(0 < k < len(run) - 1 and corner_lines(run[k - 1], blend, run[k + 1]) and
                   self._stop_is_faster(run[k - 1], blend, run[k + 1], default_tol)
                   for k, blend in enumerate(run) if isinstance(blend, Parabola))

    def _stop_is_faster(self, a, blend, b, default_tol) -> bool:
        """Whether resting at the corner ``blend`` rounds between the straight moves ``a`` and
        ``b`` (each shared with its other corner: half of it counts) is estimated faster
        than passing the blend: the blend at the speed the average's deviation allows on it
        (``_curve_speed``) and amax across it, left and reached again at amax along each
        leg, against the least-time S-curve from rest over each half and the rest's two
        ticks (the shaped stretch's own check then keeps the faster of its plans)."""
        room = self.deviation(blend, default_tol)
        speed = min(blend.feed, self._curve_speed(blend.curvature, room),
                    math.sqrt(min(self.amax) / max(blend.curvature, 1e-300)))
        if not (speed > 0.0 and a.feed > 0.0 and b.feed > 0.0):
            return speed <= 0.0
        passing, resting = blend.length / speed, 2.0 * self.period
        for leg, corner_side in ((a, blend.ctrl - blend.start), (b, blend.end - blend.ctrl)):
            u = leg.delta / leg.length
            vmax, amax, jmax = (along_limit(u, lim) for lim in (self.vmax, self.amax, self.jmax))
            top, half = min(leg.feed, vmax), 0.5 * leg.length
            passing += ramp_time(half, min(speed, top), top, amax)
            side = half + float(np.sqrt(np.sum(corner_side * corner_side)))
            if math.isfinite(jmax):
                resting += 0.5 * SCurve.rest_to_rest(2.0 * side, top, amax, jmax).duration
            else:
                resting += ramp_time(side, 0.0, top, amax)
        return resting < passing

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


#: How many of the latest blends JerkFilter keeps for ``jerk_legs.polyline_motion``.
CORNERS = 4096
#: Items ``JerkShape._stop_corners`` looks at together for a stretch of straight moves alone.
LOOKAHEAD = 256
#: Longest stretch between two rests (ticks) that ``JerkFilter`` holds to choose how to shape
#: it; a longer one streams through the moving average of ``JerkShape.window``.
SECTION = 1 << 17


class MovingAverage:
    """Mean (mm) over ``n`` ticks of position counts (int64, units of UNIT from ``origin``),
    streamed; ``hist`` (d,) counts of the rest it starts from."""

    def __init__(self, n, origin, hist):
        self.n, self.origin = n, origin
        self.hist = np.repeat(np.asarray(hist, np.int64)[None, :], n, axis=0)

    def push(self, counts):
        n, m = self.n, len(counts)
        full = np.concatenate([self.hist, counts])
        prefix = np.cumsum(full.view(np.uint64), axis=0, dtype=np.uint64)
        window = prefix[n:n + m] - prefix[:m]             # ticks i+1..n+i of ``full``
        offset = (window - counts.view(np.uint64) * np.uint64(n)).view(np.int64)
        self.hist = full[-n:]
        return self.origin + (counts + offset / n) * UNIT


class JerkFilter:
    """Shapes the servo ticks to the jerk limits, streamed: ``push(pos, line)`` takes
    consecutive ticks (m, d) mm and their source lines and returns filtered ticks (not as
    many: a stretch between two rests comes out when it ends); ``finish()`` returns the rest.

    Each stretch of motion between two rests (every rest lasts N + 1 ticks or more:
    ``JerkShape.items``), up to ``SECTION`` ticks, is shaped by the first of these that
    applies, each checked exactly before it is used:
    - a straight stretch becomes the least-time rest-to-rest motion along its line
      (scurve.SCurve) within the stretch's own peak speed and the axes' amax and jmax;
    - where no axis's acceleration changes by more than jmax N' T over N' ticks (checked on
      the integer counts), the moving average over N' = amax / (jmax T) ticks;
    - else the moving average over N = ``shape.window`` ticks, which needs no check;
    and where the stretch runs straight between blends (blended corners), the straight legs
    through their corners as S-curves from rest to rest instead when that is faster
    (jerk_legs.polyline_motion: what exact mode plans on the band's path, so a tolerance
    does not make such a stretch slower than exact).
    A longer stretch streams through the last. The N - 1 rest ticks the last would spend on
    finishing its average are left out after a stretch shaped otherwise, so a rest keeps the
    length it has after the moving average. A stretch whose lines all come from moves planned
    without jmax (G64 R0: ``free`` and not ``bound``, which servo_ticks fills from the
    segments: note_lines) is left as the plan made it. A shaped tick carries the line of the
    newest tick of the plan in its window, or on an S-curve the line of the plan's tick at
    its position.
    (The writer adds the ``PAD`` rest ticks at both ends: planner.plan_chunks.)"""

    def __init__(self, shape: JerkShape):
        self.shape, self.n = shape, shape.window
        self.free = set()                  # source lines planned without jmax (G64 R0)
        self.bound = set()                 # and with it
        self.corners = BlendLog(CORNERS)   # the latest blends (start, control point, end; mm)
        self.identity = False              # the stretch streaming is one of them
        self.origin = None                 # the first tick (mm): counts are relative to it
        self.prev = self.prev_pos = None   # the last tick's counts and position (mm)
        self.section = None                # [(counts, pos, line)] of the stretch held
        self.size = 0
        self.stream = None                 # the MovingAverage a long stretch streams through
        self.drop = 0                      # rest ticks still to leave out
        self.line = 0

    def _counts(self, pos):
        return np.rint((np.asarray(pos, float) - self.origin) / UNIT).astype(np.int64)

    def push(self, pos, line):
        pos = np.asarray(pos, float)
        line = np.asarray(line, np.int64)
        if len(pos) == 0:
            return pos, line
        if self.origin is None:
            self.origin = pos[0].copy()
            self.prev, self.prev_pos = np.zeros(pos.shape[1], np.int64), pos[0].copy()
        counts = self._counts(pos)
        before = np.vstack([self.prev[None, :], counts[:-1]])
        still = np.all(counts == before, axis=1)
        edges = np.flatnonzero(still[1:] != still[:-1]) + 1
        out = []
        for a, b in zip([0, *edges.tolist()], [*edges.tolist(), len(pos)], strict=True):
            if a:                              # the tick before the run
                self.prev, self.prev_pos = counts[a - 1], pos[a - 1]
            run = (counts[a:b], pos[a:b], line[a:b])
            out.extend(self._rest(*run) if still[a] else self._moving(*run))
        self.prev, self.prev_pos, self.line = counts[-1].copy(), pos[-1].copy(), int(line[-1])
        return _joined(out, pos.shape[1])

    def finish(self):
        """What is held, and the end of the moving average."""
        if self.origin is None:
            return np.zeros((0, 0)), np.zeros(0, np.int64)
        d = len(self.prev)
        if self.section is not None and self.stream is None:
            return _joined(self._shaped(), d)
        if self.stream is not None and self.n > 1 and not self.identity:
            tail = np.repeat(self.prev[None, :], self.n - 1, axis=0)
            return self.stream.push(tail), np.full(self.n - 1, self.line, np.int64)
        return np.zeros((0, d)), np.zeros(0, np.int64)

    def _moving(self, counts, pos, line):
        if self.section is None:           # a stretch begins at the rest before it
            self.section, self.size, self.stream, self.drop = [], 0, None, 0
            self.start, self.start_pos = self.prev.copy(), self.prev_pos.copy()
        if self.stream is not None:
            return [(pos, line) if self.identity else (self.stream.push(counts), line)]
        self.section.append((counts, pos, line))
        self.size += len(counts)
        if self.size <= SECTION:
            return []
        held, self.section = self.section, []
        self.stream = MovingAverage(self.n, self.origin, self.start)
        self.identity = all(self._free(ln) for _, _, ln in held)
        if self.identity:
            return [(p, ln) for _, p, ln in held]
        return [(self.stream.push(c), ln) for c, _, ln in held]

    def _free(self, line) -> bool:
        """Whether every tick of ``line`` (source lines) is on a line planned without jmax."""
        return bool(self.free) and all(int(n) in self.free and int(n) not in self.bound
                                       for n in np.unique(line))

    def _rest(self, counts, pos, line):
        out = []
        if self.section is not None:
            if self.stream is not None:    # a long stretch: its average ends in the rest
                self.section = None
                if self.identity:          # as after a shaped one
                    self.stream, self.drop = None, self.n - 1
            else:
                out = self._shaped()
                self.drop = self.n - 1
        if self.stream is not None:
            return out + [(self.stream.push(counts), line)]
        skip = min(self.drop, len(counts))
        self.drop -= skip
        if skip < len(counts):
            here = self.origin + counts[skip:] * UNIT
            out.append((here, line[skip:]))
        return out

    def _shaped(self):
        """The held stretch, shaped (see the class), with the end of its average."""
        counts = np.vstack([c for c, _, _ in self.section])
        pos = np.vstack([p for _, p, _ in self.section])
        line = np.concatenate([ln for _, _, ln in self.section])
        self.section = None
        if self._free(line):               # G64 R0: the plan as it is
            return [(pos, line)]
        curve = straight_motion(self.shape, self.start_pos, pos, line)
        if curve is not None:
            return [curve]
        n = self.shape.tight if self.shape.fits(self.start, counts) else self.n
        avg = MovingAverage(n, self.origin, self.start)
        shaped = avg.push(np.vstack([counts, np.repeat(counts[-1:], n - 1, axis=0)]))
        legs = polyline_motion(self.shape, self.start_pos, pos, line, self.corners)
        if legs is not None and len(legs[0]) < len(shaped):     # the faster of the two
            return [legs]
        return [(shaped, np.concatenate([line, np.full(n - 1, line[-1])]))]


def note_lines(rec, free: set, bound: set, corners=None):
    """Add to ``free`` the source lines of the segments a stage-1 output (records.Timed)
    carries that are planned without jmax (``Segment.jerk`` False, G64 R0), and to ``bound``
    those of the others: a line in both (a blend between the two modes carries the line of
    the move after it) counts as bound. ``corners`` (a jerk_legs.BlendLog) gets the start,
    control point and end (mm) of each blend (parabola.Parabola: the corner it rounds), and
    the deviation ``JerkShape.items`` left to the shaping there (``jerk_room``, mm)."""
    inc = getattr(rec, "inc", None)
    segments = getattr(inc, "segment", None)
    if segments is None or not len(segments):
        return
    starts = np.flatnonzero(np.diff(inc.seg, prepend=inc.seg[0] - 1) != 0)   # one per segment
    for k in starts.tolist():
        seg = segments[k]
        if seg is not None:
            n = int(inc.line[k])
            if not getattr(seg, "jerk", True):
                free.add(n)
            elif n in free:                # only lines in both matter: the sets stay small
                bound.add(n)
            if corners is not None and isinstance(seg, Parabola):
                corners.append(seg.start, seg.ctrl, seg.end, getattr(seg, "jerk_room", 0.0))


def _from_rest(start, rows, k):
    """``rows`` (m, d) with ``k`` copies of ``start`` (d,) before them and of their last row
    after: a stretch from rest and back to rest, for its finite differences."""
    return np.vstack([np.repeat(np.asarray(start)[None, :], k, axis=0), rows,
                      np.repeat(rows[-1:], k, axis=0)])


def _joined(parts, d):
    """The (pos, line) pairs ``parts`` as one pair."""
    if not parts:
        return np.zeros((0, d)), np.zeros(0, np.int64)
    return np.vstack([p for p, _ in parts]), np.concatenate([ln for _, ln in parts])
