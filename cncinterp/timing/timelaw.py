"""From variable sample times to the servo period, the first step (thesis 4.1): ``TimeLaw``.

The chapter-4 result on the nominal increments is a time law (speed_law.py): the path speed
u_i = l_i / dt_i of each increment, at nodes with fixed path positions, linear in time between
them. Sampling it every servo period re-interpolates the path at the modulated feed:
increments of one servo period each, which the optimizer then checks again with the ramp
window (guarding the limits at the servo rate; it only slows down, and only where the two
differ), before resample.ServoResampler turns them into positions at the servo ticks.
"""

from __future__ import annotations

import numpy as np

from ..stream.segments import Line
from ..path.parabola import closed_parabola, parabola_points, segment_rows
from ..jit import kernel
from .kinds import CURVED, EDGE, EDGE_IN, EDGE_OUT, MEAN, RAMP, WIDE
from .ranks import rank
from .records import ServoIncrements, Timed
from .speed_law import SpeedLaw, half_ramps, law_nodes

#: Samples before a fixed knot are spaced gradually so that they land on it; over this many
#: intervals the spacing changes by at most T / K^2 per step.
GRADE = 64


class TimeLaw:
    """Stage-1 increments with their sample times in, knots at the servo period out.

    ``push(timed)`` takes a records.Timed of records.Increments from feedrate stage 1 and
    returns the records.ServoIncrements it can now compute (or None); ``finish()`` returns
    None, as the last increment pushed ends at rest and closes its block. ``start_pos`` (d,)
    mm is the position before the first increment. The geometry is sampled from the segments
    that the buffered increments carry, so a segment is freed with its last increment.

    The time law has nodes (time, path speed) that mirror the stage-1 windows: the middle of a
    regular increment; both ends of an ``exact`` increment (constant speed along it), pulled
    in by half a ramp at a corner between two exact increments; speed zero at a stop. Fixed
    knots (the ends of exact increments, stops) keep their place; their times come from
    inverting the time law, and the samples before each are spaced to land on it.
    """

    def __init__(self, period, start_pos):
        self.period = float(period)
        self._buf: Timed | None = None
        self._carried = None     # state after the last increment converted, within a block
        self._grid_last = 0.0    # time of the last knot emitted (block-local, s)
        self._last_s = -np.inf   # path position of the last knot emitted (mm)
        self._last_pos = np.asarray(start_pos, float)
        self._span_exact = False  # the knots emitted last opened an exact increment
        self._keep_from = 0       # first buffered increment still needed after a piece
        self._feed_after = np.inf  # mm/s: cap of the next servo increment (a feed change)

    @property
    def buffered(self) -> int:
        """Increments held (waiting for the rest of their block)."""
        return 0 if self._buf is None else len(self._buf)

    def push(self, timed: Timed | None) -> ServoIncrements | None:
        if timed is not None and len(timed):
            self._buf = Timed.concat([self._buf, timed])
        out = []
        while self._buf is not None:
            stops = np.flatnonzero(self._buf.inc.rest_after)
            n = len(self._buf)
            if len(stops):
                end = int(stops[0]) + 1
                out.append(self._convert(self._buf[:end], closes=True))
                self._buf = self._buf[end:] if end < n else None
            else:
                if n >= 2:
                    out.append(self._convert(self._buf, closes=False))
                    self._buf = self._buf[self._keep_from:]
                break
        return ServoIncrements.concat([o for o in out if len(o)])

    def finish(self) -> ServoIncrements | None:
        """Nothing is left: the last block closed at its stop."""
        return None

    def _nodes(self, p: Timed, closes):
        """Time-law nodes (c time, u speed, S path position) for a piece.

        Each node sits at a fixed path position: the middle of a regular increment, the ends
        of an exact one (pulled in by half a corner ramp), the stop. Between nodes the speed
        changes linearly in time, which with fixed positions gives the duration
        2 dS / (u_a + u_b) of each window (speed squared linear in path length): the law
        passes exactly through the planned positions, with no drift however long the block.
        """
        dt, inc = p.dt, p.inc
        n = len(dt)
        exact, kind = inc.exact, inc.kind
        if self._carried is None:            # block start: at rest
            c0, u0, s0, dt_prev, kind_prev = 0.0, 0.0, inc.s_start[0], 0.0, MEAN
        else:
            c0, u0, s0, dt_prev, kind_prev = self._carried
        ex = np.flatnonzero(exact)           # the ramps at the ends of exact increments
        self._kind_before_ex = np.where(ex > 0, kind[ex - 1], kind_prev)
        left = half_ramps(np.where(ex > 0, dt[ex - 1], dt_prev), dt[ex], self._kind_before_ex)
        right = half_ramps(dt[ex], np.append(dt, np.inf)[ex + 1], kind[ex])
        c, un, s_nodes, node_inc, width, slope = law_nodes(
            dt, inc.dx, exact, left, right, inc.s_start, inc.s_end,
            float(c0), float(u0), float(s0), bool(closes))
        self._node_inc = node_inc
        # An exact last increment waits for its right node: it is not complete yet.
        self._open_inc = n - 1 if not closes and exact[n - 1] else -1
        self._node_state = (dt, kind)
        return SpeedLaw(c, un, s_nodes, width, slope)

    def _carry(self, law, t_done):
        """After a piece that does not close its block: carry the last complete node at or
        before ``t_done`` (the last knot emitted) and keep the increments after it."""
        dt, kind = self._node_state
        inc = self._node_inc
        j = int(np.searchsorted(law.c, t_done, side="right")) - 1
        p = inc[max(j, 0)]
        if j >= 0 and j + 1 < len(inc) and inc[j + 1] == p or p == self._open_inc:
            p -= 1                           # node j is not its increment's last: step back
        if p < 0:
            self._keep_from = 0              # nothing complete yet: keep the carried state
            return
        last = np.flatnonzero(inc == p)[-1]
        self._carried = (law.c[last], law.un[last], law.s[last], dt[p], kind[p])
        self._keep_from = p + 1

    def _fixed_knots(self, inc, closes, s_limit):
        """Fixed knots after the last one emitted, up to ``s_limit`` (mm): both ends of exact
        increments, feed changes and the stop. Returns their path positions (mm), increment
        indices, whether each is the start of its increment, whether an exact increment
        starts there (no samples until the next fixed knot), and whether it is an exact
        corner (its stage-1 window kind WIDE)."""
        exact = inc.exact
        n = len(exact)
        ex = np.flatnonzero(exact)
        fx = np.flatnonzero(inc.fixed & ~exact)
        if not (len(ex) or len(fx) or closes):
            return (np.empty(0), np.empty(0, np.int64)) + (np.empty(0, bool),) * 3
        fs = np.concatenate([inc.s_start[ex], inc.s_end[ex], inc.s_end[fx],
                             inc.s_end[-1:] if closes else []])
        fk = np.concatenate([ex, ex, fx, [n - 1] if closes else []]).astype(np.int64)
        f_start = np.concatenate([np.ones(len(ex), bool),
                                  np.zeros(len(ex) + len(fx) + closes, bool)])
        f_opens = np.concatenate([np.ones(len(ex), bool), _exact_after(exact, ex),
                                  _exact_after(exact, fx), np.zeros(int(closes), bool)])
        kind = inc.kind
        f_kind = np.concatenate([self._kind_before_ex, kind[ex], kind[fx],
                                 kind[-1:] if closes else []])
        f_wide = (f_kind == WIDE) | (f_kind == WIDE + CURVED)
        order = np.lexsort((~f_opens, fs))
        knots = [a[order] for a in (fs, fk, f_start, f_opens, f_wide)]
        if len(fs):   # the corner is the end of one exact increment and the start of the next
            dup = np.concatenate([[False], np.diff(knots[0]) <= 1e-12])
            knots = [a[~dup] for a in knots]
        sel = (knots[0] > self._last_s + 1e-12) & (knots[0] <= s_limit + 1e-12)
        return tuple(a[sel] for a in knots)

    def _samples(self, law, knots, closes):
        """Sample path positions (mm) and times (s), span by span between the fixed knots,
        with per sample: fixed, start flag, and the increment index of the fixed ones."""
        fs, fk, f_start, f_opens, _ = knots
        ft = law.t_at(fs)
        if closes and len(fs):
            ft[-1] = law.c[-1]
        s_parts, t_parts, fixed_parts, start_parts = [], [], [], []

        def free(tau):
            s_parts.append(law.s_at(tau))
            t_parts.append(tau)
            fixed_parts.append(np.zeros(len(tau), bool))
            start_parts.append(np.zeros(len(tau), bool))
        t_last = self._grid_last
        for i in range(len(fs)):
            t_b = ft[i]
            if not self._span_exact:
                free(self._span_samples(t_last, t_b))
            s_parts.append(fs[i:i + 1])
            t_parts.append(np.array([max(t_b, t_last)]))
            fixed_parts.append(np.ones(1, bool))
            start_parts.append(f_start[i:i + 1])
            t_last = max(t_b, t_last)
            self._span_exact = bool(f_opens[i])
        if not self._span_exact and not closes:
            free(self._open_samples(t_last, law.c[-1]))
        return (np.concatenate(s_parts), np.concatenate(t_parts),
                np.concatenate(fixed_parts), np.concatenate(start_parts), fk)

    def _positions(self, inc, s_all, k_all, fixed, start_flag):
        """Positions (m, d) mm of the samples: the fixed knots exactly as planned, the others
        on their segment's geometry."""
        pos = np.empty((len(s_all), self._last_pos.shape[0]))
        spec = np.flatnonzero(fixed)
        kk = k_all[spec]
        pos[spec] = np.where(start_flag[spec][:, None], inc.pos[kk] - inc.dx[kk], inc.pos[kk])
        samp, local, run_k, count = _sample_runs(k_all, fixed, s_all, inc.seg, inc.seg_s0)
        if len(samp):
            first = np.cumsum(count) - count
            segs = inc.segment[run_k]
            line = np.array([type(g) is Line and g.length > 0 for g in segs], bool)
            par = np.array([closed_parabola(g) for g in segs], bool)
            other = ~(line | par)
            for a, c, g in zip(first[other].tolist(), count[other].tolist(), segs[other]):
                lo, hi = samp[a], samp[a + c - 1] + 1
                rows = slice(lo, hi) if hi - lo == c else samp[a:a + c]   # a slice: no gather
                pos[rows] = g.points(local[a:a + c])
            for sel, points in ((line, _line_points), (par, parabola_points)):
                if sel.any():
                    on = np.repeat(sel, count)
                    points(segs[sel], count[sel], local[on], pos, samp[on])
        return pos

    def _convert(self, p: Timed, closes):
        inc = p.inc
        n = len(p)
        law = self._nodes(p, closes)
        knots = self._fixed_knots(inc, closes, law.s[-1])   # reads _nodes' _kind_before_ex
        span_exact = self._span_exact                       # before _samples moves it on
        s_all, t_all, fixed, start_flag, fk = self._samples(law, knots, closes)
        k_all = np.minimum(rank(inc.s_end, s_all, side="left"), n - 1)
        k_all[fixed] = fk
        opens, wide = np.zeros(len(s_all), bool), np.zeros(len(s_all), bool)
        opens[fixed], wide[fixed] = knots[3], knots[4]
        keep = np.empty(len(s_all), bool)    # the path position keeps increasing
        if not _increasing(s_all, fixed, float(self._last_s), keep):
            s_all, t_all, k_all = s_all[keep], t_all[keep], k_all[keep]
            fixed, start_flag, opens, wide = fixed[keep], start_flag[keep], opens[keep], \
                wide[keep]
        pos = self._positions(inc, s_all, k_all, fixed, start_flag)
        owner = k_all.copy()
        owner[start_flag] = np.maximum(k_all[start_flag] - 1, 0)
        rest = np.zeros(len(s_all), bool)
        hold = np.zeros(len(s_all))
        if closes and len(s_all):
            rest[-1] = True
            hold[-1] = inc.hold[-1]
        exact = np.concatenate([[span_exact], opens[:-1]])   # the servo increment is a flank
        curved = _curved_flanks(inc, k_all, start_flag, owner, exact, opens)
        change = fixed & ~start_flag & inc.fixed[k_all] & ~inc.exact[k_all]
        feed, self._feed_after = _feeds_after_changes(inc.feed[owner], change,
                                                      self._feed_after)
        result = ServoIncrements(dx=_steps(pos, self._last_pos), pos=pos, rest_after=rest,
                                 hold=hold, line=inc.line[owner], feed=feed,
                                 dt_grid=_steps(t_all, self._grid_last),
                                 kind=_servo_kinds(exact, opens, wide, rest, curved))
        self._advance(law, s_all, t_all, pos, closes)
        return result

    def _advance(self, law, s_all, t_all, pos, closes):
        """State after a piece: the last knot emitted, and the block's carried node."""
        if len(s_all):
            self._last_s = s_all[-1]
            self._last_pos = pos[-1].copy()
            self._grid_last = t_all[-1]
        if closes:
            self._carried = None
            self._grid_last = 0.0
            self._span_exact = False
        else:
            self._carry(law, self._grid_last)

    def _span_samples(self, t_a, t_b):
        """Sample times in (t_a, t_b): the servo period, graded over the last GRADE intervals
        so that the last interval ends exactly at t_b."""
        period = self.period
        m = int(round((t_b - t_a) / period))
        if m <= 1:
            return np.empty(0)
        free = max(m - GRADE, 0)
        regular = t_a + period * np.arange(1, free + 1)
        t0 = t_a + period * free
        k = m - free
        d = t_b - t0
        h_end = period + 2.0 * (d - k * period) / (k + 1)
        h = period + (h_end - period) * np.arange(1, k + 1) / k
        graded = t0 + np.cumsum(h)[:-1]
        return np.concatenate([regular, graded])

    def _open_samples(self, t_a, t_limit):
        """Sample times at the servo period after t_a that cannot need grading any more."""
        period = self.period
        m = int(np.floor((t_limit - t_a) / period)) - GRADE - 1
        if m <= 0:
            return np.empty(0)
        return t_a + period * np.arange(1, m + 1)


def _increasing_numpy(s, fixed, last_s, keep):
    """``_increasing`` in numpy (the same flags) for the kernels' Python phase (jit.py)."""
    prev_s = np.concatenate([[last_s], s[:-1]])
    keep[:] = fixed | (s > prev_s + 1e-12)
    nxt_fixed_s = np.minimum.accumulate(np.where(fixed, s, np.inf)[::-1])[::-1]
    keep &= fixed | (s < nxt_fixed_s - 1e-12)
    return bool(keep.all())


@kernel(python=_increasing_numpy)
def _increasing(s, fixed, last_s, keep):
    """Into ``keep``: the samples at path positions ``s`` (mm) that keep the path position
    increasing, after ``last_s`` (mm) and before the next ``fixed`` sample (a drifted sample
    never passes a fixed knot; fixed ones are kept). Returns whether all are kept."""
    nxt = np.inf                         # np.minimum.accumulate from the end: a NaN stays
    for t in range(len(s) - 1, -1, -1):
        if fixed[t] and (s[t] != s[t] or s[t] < nxt):
            nxt = s[t]
        keep[t] = fixed[t] or s[t] < nxt - 1e-12
    every = True
    for t in range(len(s)):
        prev = last_s if t == 0 else s[t - 1]
        keep[t] = fixed[t] or keep[t] and s[t] > prev + 1e-12
        every = every and keep[t]
    return every


def _feeds_after_changes(feed, change, carried):
    """The servo increments' path-speed caps ``feed`` (m,) mm/s, where the one after each
    feed change (``change``: its knot is one, at the end of that increment) runs at no more
    than the one before, as the nominal increments around it do: the velocity ramp at the
    knot reaches half an increment into the slower line, and the servo increment after the
    knot may end past the short nominal increment that starts the faster one. ``carried``
    (mm/s) caps the first; returns the caps and what caps the next piece's first."""
    if not len(feed):
        return feed, carried
    out = feed.copy()
    at = np.flatnonzero(change[:-1]) + 1
    out[at] = np.minimum(out[at], feed[at - 1])
    out[0] = min(out[0], carried)
    return out, (float(feed[-1]) if change[-1] else np.inf)


def _steps(x, before):
    """Differences (m, ...) of consecutive rows of ``x``, the first from ``before``."""
    out = np.empty_like(x)
    if len(x):
        np.subtract(x[:1], before, out=out[:1])
        np.subtract(x[1:], x[:-1], out=out[1:])
    return out


def _exact_after(exact, idx):
    """Whether the increment after each of ``idx`` is exact (False after the last)."""
    nxt = idx + 1
    return exact[np.minimum(nxt, len(exact) - 1)] & (nxt < len(exact))


def _curved_flanks(inc, k_all, start_flag, owner, exact, opens):
    """Per servo sample: whether an exact increment (a flank) that ends (``exact``) or starts
    (``opens``) there lies on a curved segment (its knot's kind then gets CURVED). At a corner
    this is the stage-1 rule (either leg curved); at a flank's outer end only that flank
    counts, so a straight flank next to a curved corner keeps EDGE_SHARE there (its ramps
    still do not overlap)."""
    curved = np.zeros(len(opens), bool)
    for j in np.flatnonzero(exact | opens).tolist():
        after = k_all[j] if start_flag[j] else min(k_all[j] + 1, len(inc) - 1)
        flanks = ([owner[j]] if exact[j] else []) + ([after] if opens[j] else [])
        curved[j] = any(inc.segment[k].curvature > 0 for k in flanks)
    return curved


def _servo_kinds(exact, opens, wide, rest, curved):
    """Window kind (m,) of the knot at the end of each servo increment: WIDE at an exact
    corner, EDGE_IN / EDGE_OUT / EDGE where an exact increment (a flank, kept whole) starts,
    ends, or both (+ CURVED where such a flank is on a curve), RAMP elsewhere and at rest.
    ``exact``: the increment is exact; ``opens``: an exact one starts at its end."""
    kind = np.full(len(exact), RAMP, np.int64)     # EDGE over EDGE_IN over EDGE_OUT
    kind[exact] = EDGE_OUT
    kind[opens] = EDGE_IN
    kind[exact & opens] = EDGE
    kind[wide] = WIDE
    kind[(kind != RAMP) & curved] += CURVED
    kind[rest] = RAMP
    return kind


def _sample_runs_numpy(k_all, fixed, s_all, seg, seg_s0):
    """``_sample_runs`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    samp = np.flatnonzero(~fixed)
    ks = k_all[samp]
    first = np.concatenate([[0], np.flatnonzero(np.diff(seg[ks])) + 1])[:len(samp)]
    count = np.diff(np.append(first, len(samp)))
    return samp, s_all[samp] - np.repeat(seg_s0[ks[first]], count), ks[first], count


@kernel(python=_sample_runs_numpy)
def _sample_runs(k_all, fixed, s_all, seg, seg_s0):
    """The samples that are not ``fixed`` (m,), on their segments: those on one segment are
    a run, as they go along the path (sample t in increment ``k_all[t]``, at path position
    ``s_all[t]`` mm; increment k on segment ``seg[k]``, which starts at ``seg_s0[k]`` mm).
    Returns the samples' indices, their arc lengths on their segments (mm), and of each run
    an increment on its segment and its number of samples."""
    m = len(k_all)
    samp, local = np.empty(m, np.int64), np.empty(m)
    run_k, count = np.empty(m, np.int64), np.zeros(m, np.int64)
    n, r = 0, 0
    for t in range(m):
        if fixed[t]:
            continue
        k = k_all[t]
        if r == 0 or seg[k] != seg[run_k[r - 1]]:
            run_k[r] = k
            r += 1
        samp[n] = t
        local[n] = s_all[t] - seg_s0[run_k[r - 1]]
        count[r - 1] += 1
        n += 1
    return samp[:n], local[:n], run_k[:r], count[:r]


def _line_points(lines, count, s, out, rows):
    """Into rows ``rows`` (m,) of ``out`` (., d) mm: the points of several segments.Line at
    once, ``count`` arc lengths ``s`` (mm) on each in turn: what ``Line.points`` gives, value
    for value."""
    first = np.zeros(len(lines), np.int64)
    np.cumsum(count[:-1], out=first[1:])
    ends = np.array([(g.start, g.end, g.delta) for g in lines])     # (k, 3, d)
    segment_rows(s, s, first, count, np.array([g.length for g in lines]), ends, out, rows)
