"""Nominal interpolation: segments -> position increments at the programmed feed.

    interp = NominalInterpolator(machine)
    for item in items:                  # segments.Segment and items.Stop, in order
        rec = interp.push(item)         # records.Increments, items.LeadHold or None
    rec = interp.finish()

One increment per servo period at the programmed feed (length feed * servo_period), with the
arc length carried across segment boundaries (the increments that meet at a boundary add up
to one nominal increment) and every segment end a knot, so segment ends are hit exactly and
the knots never drift. Increments are shortened where the chord of a curved segment would
leave the path by more than the tolerance budget's ``chord`` (path/budget.py).

At a junction where the path turns (a G1 discontinuity), the knot at the corner is flanked by
two knots at distance ``l_c`` on each leg. The output blends the corner with a parabola: the
velocity ramp centred on the corner (window kind WIDE) spans both flanks but the share s / 2
of each left to the ramps at their outer ends (EDGE_IN, EDGE_OUT; s is knot_windows.EDGE_SHARE,
or CURVED_EDGE_SHARE next to a curve), so little of a flank is crossed at a constant speed.
The blend's distance from the corner is at most (2 - s) sin(theta/2) l_c / 4 (theta the turn
angle), so l_c = 4 CORNER_TOL / ((2 - s) sin(theta/2)) keeps every programmed corner within
``CORNER_TOL`` (the budget's ``corner``; timing/caps.py computes l_c and the speed caps); l_c is shortened further to what the corner speed needs, and to half of each
leg. Those flanking increments are marked ``exact``: later stages keep them as they are.

The fields of the increments (units and shapes) are those of records.Increments; each
increment carries its segment, so the stage that samples the geometry (timelaw.TimeLaw)
holds a segment exactly as long as it holds increments on it.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from ..path.budget import ToleranceBudget
from ..path.parabola import Parabola
from ..stream.axes import AxisLayout
from ..stream.items import LeadHold, Stop
from ..stream.segments import Segment
from .caps import SpeedCaps, accel_along
from .kinds import CURVED, EDGE, HALF_NEXT, HALF_PREV, MEAN, WIDE
from .knots import LongSegment
from .records import Increments

CHUNK = 8192
#: A segment with more regular knots than this is handed on in pieces of about CHUNK knots
#: as they are asked for (knots.LongSegment), not all at once: memory stays bounded
#: inside one move whatever its length or feed.
LONG_SEGMENT = 4 * CHUNK
#: A join is slow, and gets a knot grid, where its speed covers less than this share of the
#: regular step in a grid period (a grid next to a join passed near the feed buys nothing and
#: adds knots whose short windows the optimizer's greedy passes handle worse: grids at every
#: join took hsm_pocket exact from 21.749 to 21.987 s, 21.751 s with SLOW_JOIN, d854263).
SLOW_JOIN = 0.1
#: Where the feed drops at a join, the increments within this many servo periods' travel at
#: the lower feed before it are capped to that feed (``NominalInterpolator._cap_run_in``).
#: The servo step that crosses into the slower line spans up to a period of the motion before
#: the join, and the ramp into the capped stretch reaches half a step into it: 2.5 periods
#: leave more than one at the lower feed (docs/pending-feed.md gives the bound).
RUN_IN = 2.5


def _slow(lead, step) -> bool:
    """Whether an end whose speed covers ``lead`` mm in a servo period gets a knot grid
    against the regular ``step`` (mm): at a stop (lead 0), or under ``SLOW_JOIN`` of it."""
    return lead < SLOW_JOIN * step


def _end_grid(scale, lead, step):
    """Distances (mm) from a slow end of the knots next to it: the knots of a start at
    constant acceleration from the end's speed, sampled every servo period,
    d_i = lead * i + scale * i^2 / 2 (``lead`` = speed * T, ``scale`` = acceleration * T^2),
    while their spacing stays below ``step``; empty when the end is not slow."""
    if scale <= 0 or not _slow(lead, step):
        return np.empty(0)
    n = int(np.ceil((step - lead) / scale))
    i = np.arange(1, n + 1)
    return lead * i + 0.5 * scale * (i * i)


def _end_grids(s, ex, lo, hi, step, ends):
    """Replace the regular knots next to the slow ends of [lo, hi] (a stop, or a corner or
    join the path passes slowly) by grids spaced like a start at constant acceleration from
    that end's speed (``_end_grid``), so the time per increment stays near the servo period
    there as well; ``ends`` holds (scale, lead) in mm for the start and the end. Where both
    grids meet they end at the point where their speeds are equal. Returns (s, exact)."""
    length = hi - lo
    grids = [_end_grid(sc, lead, step) for sc, lead in ends]
    if not len(grids[0]) and not len(grids[1]):
        return s, ex
    cut = [length, length]
    meet = len(grids[0]) and len(grids[1]) and grids[0][-1] + grids[1][-1] >= length
    if meet and ends[0][1] == 0.0 and ends[1][1] == 0.0:
        # Rest to rest: one grid mirrored, meeting exactly at the middle.
        k = max(1, int(round(math.sqrt(length / min(ends[0][0], ends[1][0])))))
        d = 0.5 * (length / (k * k)) * np.arange(1, k + 1) ** 2  # exact     # d_k = length / 2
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


def _knots(seg: Segment, step, carry, flank_start, flank_end, ends=((0.0, 0.0), (0.0, 0.0))):
    """Arc lengths of the knots in ``seg`` (ending with its length) and the flags of the
    increments that end there; returns (s, exact, carry_out)."""
    length = seg.length
    (sc0, lead0), (sc1, lead1) = ends
    if flank_start <= 0 and flank_end <= 0 and not (sc0 > 0 and _slow(lead0, step)) and \
            not (sc1 > 0 and _slow(lead1, step)):
        return _plain_knots(step - carry, length, step)    # no flank, no end grid
    first = flank_start + step if flank_start > 0 else step - carry
    lo = flank_start
    hi = length - flank_end
    regular = np.arange(first, hi, step) if first < hi else np.empty(0)
    # No slivers next to the knots that must be there: the increment before a flank gets at
    # least half a step, as the speed change into the flank happens inside it.
    tiny = 1e-6 * step
    gap = 0.5 * step if flank_end > 0 else tiny
    regular = regular[(regular > lo + tiny) & (regular < hi - gap)]
    parts = [regular]
    exact = [np.zeros(len(regular), bool)]
    if flank_start > 0:
        parts.insert(0, np.array([flank_start]))
        exact.insert(0, np.array([True]))
    if flank_end > 0:
        parts.append(np.array([hi]))
        exact.append(np.array([False]))
    parts.append(np.array([length]))
    exact.append(np.array([flank_end > 0]))
    s = np.concatenate(parts)
    ex = np.concatenate(exact)
    s, ex = _end_grids(s, ex, lo, hi, step, ends)
    keep = np.diff(np.concatenate([[0.0], s])) > tiny
    keep[-1] = True
    s, ex = s[keep], ex[keep]
    slow_end = ends[1][0] > 0 and _slow(ends[1][1], step)     # an end grid was laid there
    last_regular = regular[-1] if len(regular) and flank_end == 0 and not slow_end else None
    carry_out = (length - last_regular) if last_regular is not None else 0.0
    return s, ex, carry_out


def _plain_knots_numpy(first, length, step):
    """``_plain_knots`` by numpy (its Python phase): the same values."""
    tiny = 1e-6 * step
    regular = np.arange(first, length, step) if first < length else np.empty(0)
    regular = regular[(regular > tiny) & (regular < length - tiny)]
    s = np.append(regular, length)
    keep = np.diff(s, prepend=0.0) > tiny
    keep[-1] = True
    carry = length - regular[-1] if len(regular) else 0.0
    return s[keep], np.zeros(int(np.count_nonzero(keep)), np.bool_), carry


@kernel(python=_plain_knots_numpy)
def _plain_knots(first, length, step):
    """``_knots`` of a segment of ``length`` mm without flanks or end grids: the regular
    knots from ``first`` every ``step`` mm (np.arange's values, start + i ((start + step) -
    start)) strictly inside it, those within 1e-6 step of the knot before (or of 0) dropped,
    then the end. Returns (s, exact, carry_out)."""
    tiny = 1e-6 * step
    n = int(math.ceil((length - first) / step)) if first < length else 0
    delta = (first + step) - first
    out = np.empty(n + 1)
    k = 0
    prev = 0.0
    last = -1.0
    for i in range(n):
        v = first + i * delta
        if v > tiny and v < length - tiny:
            if v - prev > tiny:
                out[k] = v
                k += 1
            prev = last = v
    out[k] = length
    carry = length - last if last >= 0.0 else 0.0
    return out[:k + 1], np.zeros(k + 1, np.bool_), carry


class NominalInterpolator:
    """Stage 0: ``push(item)`` takes a Segment or a Stop, in program order, and returns a
    records.Increments of at least ``CHUNK`` increments when that many are ready, a
    items.LeadHold for a dwell before any motion, or None. ``finish()`` returns the
    rest, ending at rest. A segment is held back until the next one is known (its end knot
    depends on the corner with it). After each ``push``, ``more()`` returns the further
    records of a long segment (over ``LONG_SEGMENT`` knots: knots.LongSegment), those that
    no corner or slow end after it can change, one at a time until None."""

    def __init__(self, machine, budget: ToleranceBudget | None = None):
        self.machine = machine
        self.period = machine.servo_period
        self.budget = ToleranceBudget.of(machine) if budget is None else budget
        self.caps = SpeedCaps(machine, self.budget)
        self._layout = AxisLayout(machine)           # the feed rule's axes (axes.py)
        self._amin = float(np.min(machine.amax))     # mm/s^2: the smallest axis limit
        self._vpath = math.sqrt(sum(v * v for v in machine.vmax.tolist()))  # mm/s: fastest
        self._s_total = 0.0          # mm of path before the next segment
        self._carry = 0.0            # mm of the current nominal increment already travelled
        self._pending_flank = 0.0    # mm: flank that starts the next segment
        self._pending_speed = np.inf  # mm/s: corner speed of that flank
        self._pending_join = np.inf   # mm/s: estimated speed at the start of the next segment
        self._prev: Segment | None = None
        self._buf: list[_Piece] = []  # the segments' increments not yet handed on
        self._n_buf = 0
        self._seg_id = 0
        self._start_at_rest = True
        self._prev_speed = np.inf    # mm/s: path speed of the segment before, inf after a stop
        self._long: LongSegment | None = None   # ``_prev`` when it is long: its knots so far
        self._head = (0.0, None)     # (s mm, pos (d,) mm): its last knot handed out

    def push(self, item):
        if isinstance(item, Stop):
            return self._stop(item)
        if item.length <= 0.0:
            return None
        if self._prev is not None:
            flank, corner_speed = self.caps.flank(self._prev, item)
            join = self.caps.join_speed(self._prev, item, flank, corner_speed, self._amin)
            self._emit(self._prev, flank, False, 0.0, self.caps.ends(item)[0],
                       corner_speed, join, item.curvature > 0,
                       np.inf if item.rapid else     # a rapid's line has no feed
                       self._layout.run_in_feed(self._prev, item))
            self._pending_flank = flank
            self._pending_join = join
        self._prev = item
        self._open(item)
        return self._flush(final=False) if self._n_buf >= CHUNK else None

    def more(self) -> Increments | None:
        """The next record of the long segment held back (``_prev``), or None."""
        while self._long is not None and self._n_buf < CHUNK and self._head_piece():
            pass
        return self._flush(final=False) if self._n_buf >= CHUNK else None

    def _head_piece(self) -> bool:
        """Append the long segment's next piece to the buffer; False if it waits for the
        end."""
        knots = self._long.head()
        if knots is None:
            return False
        first = self._head[1] is None
        self._append(self._prev, *knots)
        if first:                        # the start's caps are on the first piece
            self._prev_speed, self._pending_flank = np.inf, 0.0
        return True

    def _open(self, seg):
        """Start handing out a long ``seg``'s knots piece by piece (``more``), or not."""
        self._long, self._head = None, (0.0, None)
        if isinstance(seg, Parabola) or not seg.length > LONG_SEGMENT * self._step(seg):
            return
        step, ends = self._grid(seg, True, np.inf)
        flank = self._pending_flank
        first = flank + step if flank > 0 else step - self._carry
        grid = _end_grid(*ends[0], step)
        start = (_end_grids, ends[0], grid[-1] if len(grid) else 0.0)
        self._long = LongSegment.start(seg.length, step, first, flank, start,
                                       self._end_reach(seg, step), CHUNK, LONG_SEGMENT)

    def _end_reach(self, seg, step) -> float:
        """How far (mm) from the end of ``seg`` its knots may depend on what follows: twice
        the longest flank of a corner there (``SpeedCaps.flank``: the speed change over the
        corner, v^2 |t_out - t_in| / (span amax) with |t_out - t_in| <= 2 per axis and span
        >= 1.5, or a servo period at the feed) and the widest grid of a slow end
        (``_end_grid``: lead < SLOW_JOIN step), and some steps more."""
        v = self.caps.path_speed(seg)
        flank = max(2.0 * v * v / (1.5 * self._amin), v * self.period, 1e-9)
        scale = accel_along(seg.tangent(seg.length), self.machine.amax) * \
            (self.period * self.period)
        n = math.ceil(step / scale) + 1 if scale > 0 else 0
        grid = 0.1 * step * n + 0.5 * scale * n * n
        return 2.0 * (flank + grid) + 16.0 * step

    def finish(self) -> Increments | None:
        if self._prev is not None:
            self._emit(self._prev, 0.0, True, 0.0)
            self._prev = None
        elif self._buf:
            self._buf[-1].rest = True
        return self._flush(final=True)

    def _stop(self, item: Stop):
        if self._prev is not None:
            self._emit(self._prev, 0.0, True, item.hold)
            self._prev = None
            self._carry = 0.0
        elif self._buf:
            self._buf[-1].rest = True
            self._buf[-1].hold += item.hold
        else:
            return LeadHold(item.hold)
        return None

    def _flush(self, final) -> Increments | None:
        """The buffered increments as one record, but for those a feed drop at the end of
        the held segment could still cap (``_reachable``), unless ``final``."""
        keep = len(self._buf) if final else self._reachable()
        out = _increments_of(self._buf[:keep])
        self._buf = self._buf[keep:]
        self._n_buf = sum(len(p.s) for p in self._buf)
        return out

    def _cap_run_in(self, feed, reach):
        """Cap to ``feed`` (mm/s, the next line's) the buffered increments that end within
        ``reach`` mm of path (``RUN_IN`` servo periods at that feed) before the join just
        emitted, back to the last stop: so the path speed is at most ``feed`` for more than
        a servo period before the slower line begins (``_split_at`` put a knot at the start
        of the reach where it lies on the last segment)."""
        after = 0.0                    # mm of path from the end of the piece to the join
        for k in range(len(self._buf) - 1, -1, -1):
            piece = self._buf[k]
            if after >= reach or (piece.rest and k < len(self._buf) - 1):
                break
            length = piece.seg.length
            np.minimum(piece.feed, feed, out=piece.feed, where=piece.s > length - (reach - after))
            after += length

    def _reachable(self) -> int:
        """Index of the first buffered piece that ``_cap_run_in`` at the end of the held
        segment could still reach: one within ``RUN_IN`` periods of travel at its own speed
        (at most the machine's largest path speed) from that end, with no stop between."""
        if self._prev is None:
            return len(self._buf)
        span = RUN_IN * self.period
        after = self._prev.length
        first = len(self._buf)
        for k in range(len(self._buf) - 1, -1, -1):
            piece = self._buf[k]
            if piece.rest or after >= span * self._vpath:
                break
            if after < span * min(float(piece.feed.max()), self._vpath):
                first = k
            after += piece.seg.length
        return first

    def _grid(self, seg, rest_after, join_speed):
        """Step (mm) of the regular knots and the end grids' (scale, lead) in mm at both
        ends: the distance covered in a servo period per unit acceleration the axes allow
        along the segment, and at the end's (estimated) speed, ``join_speed`` mm/s at the
        end; 0 at a stop."""
        step = self._step(seg)
        ends = []
        for rest, v, at in ((self._start_at_rest, self._pending_join, 0.0),
                            (rest_after, join_speed, seg.length)):
            lead = 0.0 if rest else (v * self.period if seg.curvature == 0 else np.inf)
            # only straight moves get a grid next to a slow join; none where it is not slow
            scale = accel_along(seg.tangent(at), self.machine.amax) * (self.period * self.period) \
                if _slow(lead, step) else 0.0
            ends.append((scale, lead))
        return step, tuple(ends)

    def _step(self, seg) -> float:
        """Step (mm) of the regular knots of ``seg``: a servo period at its path speed, or
        shorter where a chord of the curve would leave it by more than the budget's chord."""
        step = self.caps.path_speed(seg) * self.period
        if seg.curvature > 0:
            step = min(step, math.sqrt(8.0 * self.budget.chord / seg.curvature))
        return step

    def _emit(self, seg, flank_end, rest_after, hold, next_speed=np.inf, corner_speed=np.inf,
              join_speed=np.inf, next_curved=False, next_feed=np.inf):
        """Append the increments of ``seg`` to the buffer (``next_curved``: the segment after
        it, across the corner at its end, is curved; ``next_feed``: its line's feed, mm/s,
        which ``_cap_run_in`` keeps before the join where it is lower)."""
        step, ends = self._grid(seg, rest_after, join_speed)
        if self._long is not None:       # the rest of a long segment
            while self._head_piece():    # (what ``more`` was not asked for)
                pass
            slow_end = ends[1][0] > 0 and _slow(ends[1][1], step)
            s, exact, self._carry = self._long.tail(flank_end, ends[1], slow_end)
            self._long = None
        else:
            s, exact, self._carry = _knots(seg, step, self._carry, self._pending_flank,
                                           flank_end, ends)
        run_in = RUN_IN * next_feed * self.period if next_feed < self._vpath else 0.0
        cap = self.caps.base_speed(seg) if isinstance(seg, Parabola) else \
            self.caps.path_speed(seg)             # the most any increment of seg is allowed
        if run_in > 0.0 and next_feed < cap:      # a knot where the run-in starts
            s, exact = _split_at(s, exact, seg.length - run_in, 1e-6 * step, self._head[0])
        caps = self._append(seg, s, exact, (flank_end, next_speed, corner_speed),
                            (rest_after, hold, next_curved))
        if run_in > 0.0:
            self._cap_run_in(next_feed, run_in)
        self._s_total += seg.length
        self._seg_id += 1
        self._pending_flank = 0.0
        self._pending_speed = corner_speed
        self._start_at_rest = rest_after
        self._pending_join = np.inf
        self._prev_speed = np.inf if rest_after else float(caps[-1])

    def _append(self, seg, s, exact, caps_at_end=(0.0, np.inf, np.inf), end=None):
        """Append a piece of ``seg``'s increments, ending at the knots ``s`` (mm) with the
        flags ``exact``, to the buffer, after its last knot so far (``_head``): the
        segment's last piece if ``end`` = (rest_after, hold, next_curved) is given, with the
        caps of its end (``caps_at_end``: ``_feeds``' flank_end mm, next_speed and
        corner_speed mm/s). Returns the piece's caps (mm/s)."""
        s_prev, start = self._head
        last = end is not None
        s, exact, pos, dx = _drop_twins(seg, s, exact, start, last)
        caps = self.caps.at_knots(seg, s, s_prev)
        feed = self._feeds(caps, *caps_at_end)
        rest_after, hold, next_curved = end if last else (False, 0.0, False)
        flank_end, next_speed = caps_at_end[0], caps_at_end[1]
        # Where the feed changes the join is a fixed knot: no ramp may straddle it.
        fixed = not rest_after and math.isfinite(next_speed) and next_speed != caps[-1]
        curved = seg.curvature > 0
        self._buf.append(_Piece(dx, pos, feed, s, exact, seg, self._seg_id, self._s_total,
                                rest_after, hold, fixed, flank_end > 0, curved,
                                curved or next_curved, s_prev))
        self._n_buf += len(s)
        self._head = (0.0, None) if last else (float(s[-1]), pos[-1].copy())
        return caps

    def _feeds(self, caps, flank_end, next_speed, corner_speed):
        """Path-speed caps (m,) mm/s from the segment's own ``caps``. The velocity changes
        over a ramp around each knot, so the increments on both sides of a join run at no
        more than the lower of the two feeds (for a corner: its flanks)."""
        feed = caps.copy()
        feed[0] = min(feed[0], self._prev_speed)
        feed[-1] = min(feed[-1], next_speed)
        if self._pending_flank > 0:
            feed[0] = min(feed[0], self._pending_speed)
        if flank_end > 0:
            feed[-1] = min(feed[-1], corner_speed)
        return feed


def _split_at(s, exact, x, tiny, s_prev=0.0):
    """The knots (s, exact) of a segment (or of its last piece, after ``s_prev`` mm) with one
    more at ``x`` mm (its increment not exact) where ``x`` falls inside an increment that is
    not exact, more than ``tiny`` mm from both of its ends."""
    i = int(np.searchsorted(s, x))           # the increment ending at s[i] holds x
    if x <= s_prev + tiny or i >= len(s) or exact[i] or s[i] - x <= tiny or \
            (i > 0 and x - s[i - 1] <= tiny):
        return s, exact
    return np.insert(s, i, x), np.insert(exact, i, False)


class _Piece:
    """One segment's increments in the interpolator's buffer: the arrays (records.Increments'
    ``dx``, ``pos``, ``feed``, and ``s`` / ``exact``: knots' arc lengths in the segment, mm,
    and flags), the segment, its ordinal and path position (mm), and what holds for its last
    knot: a stop (``rest``; ``rest_kind`` as its window kind was set), ``hold`` s, ``fixed``,
    a corner's flank after it (``flank_end``); ``curved``, ``curved_end``: the segment, and
    one side of its end corner, is curved; ``s_prev``: the arc length (mm) of the knot
    before its first (0 unless it continues a long segment's earlier pieces)."""

    __slots__ = ("dx", "pos", "feed", "s", "exact", "seg", "ordinal", "s0", "rest",
                 "rest_kind", "hold", "fixed", "flank_end", "curved", "curved_end", "s_prev")

    def __init__(self, dx, pos, feed, s, exact, seg, ordinal, s0, rest, hold, fixed,
                 flank_end, curved, curved_end, s_prev=0.0):
        self.dx, self.pos, self.feed, self.s, self.exact = dx, pos, feed, s, exact
        self.seg, self.ordinal, self.s0, self.s_prev = seg, ordinal, s0, s_prev
        self.rest = self.rest_kind = rest
        self.hold, self.fixed, self.flank_end = hold, fixed, flank_end
        self.curved, self.curved_end = curved, curved_end


def _increments_of(pieces) -> Increments | None:
    """The records.Increments of the buffered ``pieces`` (None if there are none): the
    arrays joined, the per-segment fields spread over each segment's increments."""
    if not pieces:
        return None
    counts = np.array([len(p.s) for p in pieces])
    ends = np.cumsum(counts) - 1
    total = int(ends[-1]) + 1

    def joined(name):
        return np.concatenate([getattr(p, name) for p in pieces])

    def spread(name, dtype):
        return np.repeat(np.array([getattr(p, name) for p in pieces], dtype), counts)

    def at_ends(name, dtype):
        out = np.zeros(total, dtype)
        out[ends] = [getattr(p, name) for p in pieces]
        return out
    s, exact = joined("s"), joined("exact")
    seg_s0 = spread("s0", float)
    starts = np.empty(total)
    starts[1:] = s[:-1]
    starts[ends[:-1] + 1] = [p.s_prev for p in pieces[1:]]
    starts[0] = pieces[0].s_prev
    segments = np.empty(len(pieces), object)
    segments[:] = [p.seg for p in pieces]
    flank_end = np.array([p.flank_end for p in pieces], bool)
    kind = _window_kinds(exact, ends, flank_end, at_ends("rest_kind", bool),
                         spread("curved", bool),
                         np.array([p.curved_end for p in pieces], bool))
    return Increments(
        dx=joined("dx"), pos=joined("pos"), rest_after=at_ends("rest", bool),
        hold=at_ends("hold", float), line=np.repeat(np.array([p.seg.line for p in pieces],
                                                             np.int64), counts),
        feed=joined("feed"), kind=kind, s_start=seg_s0 + starts, s_end=seg_s0 + s,
        exact=exact, fixed=at_ends("fixed", bool), seg=spread("ordinal", np.int64),
        segment=np.repeat(segments, counts), seg_s0=seg_s0)


def _drop_twins(seg, s, exact, start=None, last=True):
    """Knots (s, exact), positions (m, d) mm and increments (m, d) mm of ``seg`` from
    ``start`` (d,) mm (default its start), without knots that coincide (a degenerate curve);
    the segment end stays (where ``last``: the knots end there)."""
    start = seg.start if start is None else start
    pos = seg.points(s)
    dx, still = _increments(start, pos)
    if still:
        moving = np.any(dx != 0.0, axis=1)
        if last and not moving[-1]:      # keep the segment end, drop its twin before it
            twin = np.flatnonzero(moving[:-1])
            if len(twin):
                moving[twin[-1]] = False
            moving[-1] = True
        s, exact, pos = s[moving], exact[moving], pos[moving]
        dx, _ = _increments(start, pos)
    return s, exact, pos, dx


@kernel
def _increments(start, pos):
    """The increments (m, d) mm from ``start`` (d,) through the knots ``pos`` (m, d) mm, each
    the difference of its end and its start (``np.diff``'s values), and whether one of them
    is zero in every axis."""
    m, d = pos.shape
    dx = np.empty((m, d))
    still = False
    for i in range(m):
        moved = False
        for j in range(d):
            v = pos[i, j] - (start[j] if i == 0 else pos[i - 1, j])
            dx[i, j] = v
            moved = moved or v != 0.0
        still = still or not moved
    return dx, still


def _window_kinds(exact, ends, flank_end, rest, curved, curved_end):
    """Window kind (m,) of the knot at the end of each increment, from the exact flags, for
    the segments whose last increments are at ``ends``: ``flank_end`` (per segment) a
    corner's flank follows, ``rest`` (m,) a stop, ``curved`` (m,) the segment is curved,
    ``curved_end`` (per segment) so is one side of its end corner."""
    nxt = np.empty(len(exact), bool)
    nxt[:-1] = exact[1:]
    nxt[ends] = flank_end
    kind = np.full(len(exact), MEAN)
    both = exact & nxt
    kind[both] = EDGE + CURVED * curved[both]    # two flanks of neighbouring corners meet
    kind[~exact & nxt] = HALF_PREV
    kind[exact & ~nxt] = HALF_NEXT
    wide = flank_end & exact[ends]
    kind[ends[wide]] = WIDE + CURVED * curved_end[wide]   # the corner, between its flanks
    kind[rest] = MEAN
    return kind
