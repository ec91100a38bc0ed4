"""From variable sample times to the constant servo period (thesis 4.1), in two steps.

1. ``TimeLaw``: the chapter-4 result on the nominal increments is a time law: the path speed
   u_i = l_i / dt_i of each increment. Its nodes sit at fixed path positions (the middle of
   each increment) and between nodes the speed changes linearly in time, i.e. speed squared
   linearly in path length, the form of the continuous time optimum; the law passes exactly
   through the planned positions, so it cannot drift over a long block. Sampling it every
   servo period re-interpolates the path at the modulated feed: increments of one servo
   period each, which the optimizer then checks again with the ramp window (guarding the
   limits at the servo rate; it only slows down, and only where the two differ).

2. ``ServoResampler``: the guarded increments become positions at t = j * T. Between knots the
   motion has the constant velocity w_i = dX_i / dt_i; around knot i the velocity changes
   linearly from w_i to w_{i+1} over a ramp of width W_i = min(dt_i, dt_{i+1}) centred on
   the knot (W = dt for a start from or a stop at rest; around an exact corner the windows
   of motion_types' EDGE_IN ... WIDE kinds, which do not overlap either). The ramp is
   symmetric, so every position after it is exactly the polyline's: no drift, and rest
   points are reached exactly.
   Its acceleration is (w_{i+1} - w_i) / W_i, the quantity the optimizer bounds; a servo-rate
   second difference is a weighted mean of that acceleration and a first difference a mean
   of the velocity, so the sampled trajectory keeps every limit. Inside the ramp the path
   leaves the polyline by at most |w_{i+1} - w_i| W_i / 8.
"""

from __future__ import annotations

import math

import numpy as np

from . import interpolate
from .geometry import Line, closed_parabola, parabola_points, segment_rows
from .jit import kernel
from .knot_windows import ramp_widths, window
from .motion_types import CURVED, EDGE, EDGE_IN, EDGE_OUT, MEAN, RAMP, WIDE
from .records import ServoIncrements, Ticks, Timed, row_norms


#: Samples before a fixed knot are spaced gradually so that they land on it; over this many
#: intervals the spacing changes by at most T / K^2 per step.
GRADE = 64


class _Law:
    """A piece of the time law: nodes at times ``c`` (s) with path speeds ``un`` (mm/s) and
    path positions ``s`` (mm); the speed is linear in time between nodes."""

    def __init__(self, c, un, s_nodes, width, slope):
        self.c, self.un, self.s = c, un, s_nodes
        self.width, self.slope = width, slope      # (s) of each window, (mm/s^2) in it

    def s_at(self, tau):
        """Path positions (mm) at times ``tau`` (s)."""
        out = np.empty(len(tau))
        args = (self.c, self.width, self.s, self.un, self.slope, tau, out)
        if not _law_positions(*args):
            _law_positions_numpy(*args)
        return out

    def t_at(self, s):
        """Times (s) at path positions ``s`` (mm)."""
        c, width, un, slope = self.c, self.width, self.un, self.slope
        if not len(s):
            return np.empty(0)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(width) - 1)
        ds = np.maximum(s - self.s[i], 0.0)
        disc = np.sqrt(np.maximum(un[i] * un[i] + 2.0 * slope[i] * ds, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(un[i] + disc > 0, 2.0 * ds / (un[i] + disc), 0.0)
        return c[i] + np.minimum(h, width[i])


def _law_positions_numpy(c, width, s, un, slope, tau, out):
    """``_law_positions`` in numpy (the same numbers, for any ``c`` and ``tau``) for the
    kernels' Python phase (jit.py) and where the kernel declines."""
    i = np.clip(np.searchsorted(c, tau, side="right") - 1, 0, len(width) - 1)
    h = np.minimum(tau - c[i], width[i])
    out[:] = s[i] + un[i] * h + 0.5 * slope[i] * h * h
    return True


@kernel(python=_law_positions_numpy)
def _law_positions(c, width, s, un, slope, tau, out):
    """Into ``out``: the path positions (mm) of the law with nodes at times ``c`` (s),
    positions ``s`` (mm), speeds ``un`` (mm/s) and each window's ``width`` (s) and
    ``slope`` (mm/s^2), at the times ``tau`` (s), walking both in order. Returns False
    (``out`` unusable) when ``c`` or ``tau`` decrease somewhere (or hold a NaN) or the law
    has no window."""
    n = len(width)
    rank = np.empty(len(tau), np.int64)
    if n == 0 or not _merge_rank(c, tau, rank, True):
        return False
    for t in range(len(tau)):
        i = min(max(rank[t] - 1, 0), n - 1)
        h = tau[t] - c[i]
        if not (h <= width[i] or h != h):     # as np.minimum (a NaN wins)
            h = width[i]
        out[t] = s[i] + un[i] * h + 0.5 * slope[i] * h * h
    return True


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
        left = _half_ramps(np.where(ex > 0, dt[ex - 1], dt_prev), dt[ex], self._kind_before_ex)
        right = _half_ramps(dt[ex], np.append(dt, np.inf)[ex + 1], kind[ex])
        c, un, s_nodes, node_inc, width, slope = _law_nodes(
            dt, inc.dx, exact, left, right, inc.s_start, inc.s_end,
            float(c0), float(u0), float(s0), bool(closes))
        self._node_inc = node_inc
        # An exact last increment waits for its right node: it is not complete yet.
        self._open_inc = n - 1 if not closes and exact[n - 1] else -1
        self._node_state = (dt, kind)
        return _Law(c, un, s_nodes, width, slope)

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
        k_all = np.minimum(_rank(inc.s_end, s_all, side="left"), n - 1)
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


def _half_ramps(a, b, kind):
    """Half the ramp (s) of each knot whose ramp is centred on it (0 for the others), between
    sample times ``a`` and ``b`` (s)."""
    if not len(kind):
        return np.empty(0)
    return np.where((kind == RAMP) | (kind >= EDGE_IN), 0.5 * ramp_widths(a, b, kind), 0.0)


def _law_nodes_numpy(dt, dx, exact, left, right, s_start, s_end, c0, u0, s0, closes):
    """``_law_nodes`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    u = row_norms(dx) / dt
    n = len(dt)
    ex = np.flatnonzero(exact)
    first = 0.5 * (s_start + s_end)
    first[ex] = s_start[ex] + left * u[ex]
    second = np.full(n, np.nan)
    second[ex] = s_end[ex] - right * u[ex]
    second[n if closes else n - 1:] = np.nan     # the last increment's right node waits
    flat = np.stack([first, second], axis=1).ravel()
    ok = ~np.isnan(flat)                         # each increment's nodes in order
    s_nodes = np.concatenate([[s0], flat[ok], s_end[-1:] if closes else []])
    un = np.concatenate([[u0], np.repeat(u, 2)[ok], [0.0] if closes else []])
    node_inc = np.concatenate([[-1], np.repeat(np.arange(n), 2)[ok], [n] if closes else []])
    ds = np.maximum(np.diff(s_nodes), 0.0)
    both = un[:-1] + un[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        width = np.where(both > 0, 2.0 * ds / both, 0.0)
        c = c0 + np.concatenate([[0.0], np.cumsum(width)])
        width = np.diff(c)
        slope = np.where(width > 0, (un[1:] - un[:-1]) / width, 0.0)
    return c, un, s_nodes, node_inc.astype(np.int64), width, slope


@kernel(python=_law_nodes_numpy)
def _law_nodes(dt, dx, exact, left, right, s_start, s_end, c0, u0, s0, closes):
    """The time law's nodes (TimeLaw._nodes) of increments ``dx`` (m, d) mm with sample times
    ``dt`` (s), so path speeds u = |dx| / dt (mm/s; |dx| as records.row_norms sums each
    row, in order), path positions ``s_start``, ``s_end``
    (mm), flags ``exact`` and the half ramps (s) at the ``left`` and ``right`` end of each
    exact one, after the carried node (time c0 s, speed u0 mm/s, position s0 mm);
    ``closes``: the last ends at rest. Returns node times c (s), speeds un (mm/s), positions
    (mm), the increment of each node (-1: the carried one, n: the stop), and each window's
    width (s) and speed slope (mm/s^2)."""
    n = len(dt)
    u = np.empty(n)
    for i in range(n):
        acc = dx[i, 0] * dx[i, 0]
        for j in range(1, dx.shape[1]):
            acc += dx[i, j] * dx[i, j]
        u[i] = math.sqrt(acc) / dt[i]
    last = n if closes else n - 1        # increments whose right node is known
    s_nodes, un = np.empty(2 * n + 2), np.empty(2 * n + 2)
    node_inc = np.empty(2 * n + 2, np.int64)
    s_nodes[0], un[0], node_inc[0] = s0, u0, -1
    m, e = 1, 0
    for i in range(n):
        x = 0.5 * (s_start[i] + s_end[i])
        y = np.nan                       # the right node: exact increments only
        if exact[i]:
            x = s_start[i] + left[e] * u[i]
            if i < last:
                y = s_end[i] - right[e] * u[i]
            e += 1
        for v in (x, y):
            if v == v:                   # a NaN is no node
                s_nodes[m], un[m], node_inc[m] = v, u[i], i
                m += 1
    if closes:
        s_nodes[m], un[m], node_inc[m] = s_end[n - 1], 0.0, n
        m += 1
    c = np.empty(m)
    c[0] = c0 + 0.0
    acc = 0.0
    for i in range(m - 1):
        d = s_nodes[i + 1] - s_nodes[i]
        ds = 0.0 if d < 0.0 else d       # as np.maximum(d, 0.0)
        both = un[i] + un[i + 1]
        w = 2.0 * ds / both if both > 0 else 0.0
        acc = w if i == 0 else acc + w   # as np.cumsum
        c[i + 1] = c0 + acc
    width, slope = np.empty(m - 1), np.empty(m - 1)
    for i in range(m - 1):
        width[i] = c[i + 1] - c[i]
        slope[i] = (un[i + 1] - un[i]) / width[i] if width[i] > 0 else 0.0
    return c, un[:m], s_nodes[:m], node_inc[:m], width, slope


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
    """Into rows ``rows`` (m,) of ``out`` (., d) mm: the points of several geometry.Line at
    once, ``count`` arc lengths ``s`` (mm) on each in turn: what ``Line.points`` gives, value
    for value."""
    first = np.zeros(len(lines), np.int64)
    np.cumsum(count[:-1], out=first[1:])
    ends = np.array([(g.start, g.end, g.delta) for g in lines])     # (k, 3, d)
    segment_rows(s, s, first, count, np.array([g.length for g in lines]), ends, out, rows)


class ServoResampler:
    """Guarded servo increments in, positions at t = j * T out (module docstring).

    ``push(timed)`` takes a records.Timed of records.ServoIncrements from the servo-rate
    guard and returns the records.Ticks it can now compute, or None; ``finish()`` returns
    the last ticks, up to the first at or after the end. ``start_pos`` (d,) mm is the
    position before the first increment; ``lead_hold`` seconds of rest come first (a G4
    before any motion). Where a push or the finish knows more than
    ``interpolate.LONG_SEGMENT`` ticks (a long dwell, a [times] rest, the lead hold) it
    returns the first ``interpolate.CHUNK`` of them and ``more()`` the next piece each, then
    None: call it until None before the next push, as the stages do.
    """

    def __init__(self, period, start_pos, lead_hold=0.0):
        self.period = float(period)
        self._next_j = 0
        self._pending: Timed | None = None  # last increment: its end ramp needs the next one
        self._x_prev = np.asarray(start_pos, float)
        self._w_prev = np.zeros_like(self._x_prev)
        self._dt_prev = 0.0
        self._kind_prev = RAMP
        self._at_rest = True
        self._t_free = dwell_end(0.0, float(lead_hold), self.period)  # at rest: time when the
        #                                                               next start ramp may begin
        self._t_knot = 0.0               # moving: time of the knot before the next increment
        self._line = 0
        self._rest: _TickRows | None = None  # the ticks known but not returned yet

    @property
    def ticks(self) -> int:
        """Servo ticks returned so far."""
        return self._next_j

    def push(self, timed: Timed | None) -> Ticks | None:
        self._drained()
        items = Timed.concat([self._pending, timed])
        self._pending = None
        if items is None or len(items) == 0:
            return None
        n = len(items)
        if not items.inc.rest_after[-1]:
            self._pending = items[n - 1:]
            items = items[:n - 1]
            if n == 1:
                return None
        return self._ramps(items, final=False)

    def more(self) -> Ticks | None:
        """The next piece of the ticks the last push or finish knew (at most
        ``interpolate.CHUNK``), or None when all are out."""
        if self._rest is None:
            return None
        ticks = self._rest.piece()
        if self._rest.done:
            self._rest = None
        return ticks

    def _drained(self):
        if self._rest is not None:
            raise RuntimeError("ServoResampler: call more() until None before the next push")

    def finish(self) -> Ticks | None:
        self._drained()
        items, self._pending = self._pending, None
        if items is not None and len(items):
            return self._ramps(items, final=True)
        if not self._at_rest:
            return None
        # the first tick at or after the end
        js = np.arange(self._next_j, int(np.ceil(self._t_free / self.period - 1e-9)) + 1)
        self._next_j += len(js)
        return Ticks(np.repeat(self._x_prev[None, :], len(js), axis=0),
                     np.full(len(js), self._line))

    def _ramp_table(self, it: Timed):
        """Knot times and the velocity ramps of the increments ``it``: one at the start of
        every increment, one more at every stop, sorted by centre time (s)."""
        dt, inc = it.dt, it.inc
        n = len(dt)
        rest = inc.rest_after
        start_rest = np.empty(n, bool)
        start_rest[0] = self._at_rest
        start_rest[1:] = rest[:-1]
        dt_last = self._pending.dt[0] if self._pending is not None else dt[-1]
        base = self._t_free + 0.5 * dt[0] if self._at_rest else self._t_knot
        w, w_in, x_start, t_start, width_start, width_end = _ramp_rows(
            inc.dx, inc.pos, dt, float(dt_last), inc.kind, rest, inc.hold, start_rest,
            self._x_prev, self._w_prev, float(self._dt_prev), int(self._kind_prev), float(base),
            self.period)
        t_end = t_start + dt
        ramps = (t_start, width_start, x_start, w_in, w)    # t_start never decreases: in order
        if rest.any():
            ramps = _with_stop_ramps(ramps, t_end[rest], width_end[rest], inc.pos[rest],
                                     w[rest])
        return ramps, t_start, t_end, width_start, width_end, x_start, w

    def _ramps(self, it: Timed, final):
        period = self.period
        dt, inc = it.dt, it.inc
        rest, hold = inc.rest_after, inc.hold
        ramps, t_start, t_end, width_start, width_end, x_start, w = self._ramp_table(it)
        centre, width, x_c, v0, v1 = ramps
        r_start = centre - 0.5 * width
        # Ticks that are known now: before the ramp at the end of the last increment, or, at a
        # stop, up to the end of the dwell (and at the program end, the first tick after it).
        if rest[-1]:
            t_free = dwell_end(t_end[-1] + 0.5 * dt[-1], float(hold[-1]), period)
            j_end = int(np.ceil(t_free / period - 1e-9)) - (0 if final else 1)
        else:
            t_free = None
            j_end = int(np.ceil((t_end[-1] - 0.5 * width_end[-1]) / period)) - 1
        # The line of the increment being traversed at each tick (before the first one
        # starts, the line of the motion that came before); after a stop, that of the
        # increment that stopped, until the next start ramp begins: its ramp to rest and the
        # dwell are on its line.
        edges = t_end
        stops = np.flatnonzero(rest[:-1])
        if len(stops):
            edges = t_end.copy()
            edges[stops] = t_start[stops + 1] - 0.5 * width_start[stops + 1]
        before = (t_start[0] - 0.5 * width_start[0], self._line if self._next_j else None)
        rows = _TickRows((centre, r_start, width, x_c, v0, v1), edges, inc.line, before,
                         self._next_j, j_end, period)
        # State for the next chunk.
        self._next_j = max(self._next_j, j_end + 1)
        self._x_prev = inc.pos[-1].copy()
        self._w_prev = w[-1].copy()
        self._dt_prev = dt[-1]
        self._kind_prev = int(inc.kind[-1])
        self._at_rest = bool(rest[-1])
        self._t_knot = t_end[-1]
        if t_free is not None:
            self._t_free = t_free
        self._line = int(inc.line[-1])
        ticks = rows.piece()
        self._rest = None if rows.done else rows
        return ticks


class _TickRows:
    """The ticks ``j0`` .. ``j_end`` of one ServoResampler._ramps call (at t = j * ``period``
    s), in pieces: all at once up to ``interpolate.LONG_SEGMENT`` of them, else
    ``interpolate.CHUNK`` per ``piece()``, each tick's values the same either way. ``ramps``
    is the call's ramp table (centre s, start s, width s, position mm, velocities before and
    after mm/s); tick j is on increment ``rank(edges, t)`` (its ``line``), but before
    ``before`` = (time s, line) that of the motion before (line None: the increment's)."""

    def __init__(self, ramps, edges, line, before, j0, j_end, period):
        self.ramps, self.edges, self.line, self.before = ramps, edges, line, before
        self.j, self.j_end, self.period = j0, j_end, period
        self.whole = j_end + 1 - j0 <= interpolate.LONG_SEGMENT

    @property
    def done(self) -> bool:
        return self.j > self.j_end

    def piece(self) -> Ticks:
        """The next ticks: all of them if few (merged ranks, ``_rank``), else a chunk."""
        last = self.j_end if self.whole else min(self.j_end, self.j + interpolate.CHUNK - 1)
        tau = np.arange(self.j, last + 1) * self.period
        self.j = max(self.j, last + 1)
        rank = _rank if self.whole else _searched_rank      # the same counts
        centre, r_start, width, x_c, v0, v1 = self.ramps
        r = rank(r_start, tau) - 1
        pos = _ramp_positions(tau, r, centre, r_start, width, x_c, v0, v1)
        lines = self.line[np.minimum(rank(self.edges, tau), len(self.line) - 1)]
        t_before, line_before = self.before
        before = r < 0
        if line_before is not None and before.any():
            lines[before & (tau < t_before)] = line_before
        return Ticks(pos, lines)


def _searched_rank(edges, keys):
    """``_rank(edges, keys)`` by bisection, for a few keys among many edges: how many of
    ``edges`` are at or before each key (np.searchsorted, as _rank where edges decrease)."""
    return np.searchsorted(edges, keys, side="right")


def _ramp_rows_numpy(dx, pos, dt, dt_last, kind, rest, hold, start_rest, x_prev, w_prev,
                     dt_prev, kind_prev, base, period):
    """``_ramp_rows`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    w = dx / dt[:, None]
    width_end = np.where(rest, dt, ramp_widths(dt, np.append(dt[1:], dt_last), kind))
    width_start = np.concatenate([[ramp_widths(dt_prev, dt[0], kind_prev)], width_end[:-1]])
    width_start[start_rest] = dt[start_rest]
    w_in = np.vstack([w_prev[None, :], w[:-1]])
    w_in[start_rest] = 0.0
    extra = np.zeros(len(dt))
    sr = np.flatnonzero(start_rest[1:]) + 1
    extra[sr] = 0.5 * dt[sr - 1] + hold[sr - 1] + 0.5 * dt[sr]
    t_start = np.empty(len(dt))
    first = 0                        # the clock restarts after each dwell, on a tick
    for end in np.append(sr[hold[sr - 1] > 0.0], len(dt)).tolist():
        t_start[first:end] = base + np.concatenate([[0.0], np.cumsum(dt[first:end - 1] +
                                                                     extra[first + 1:end])])
        if end < len(dt):
            arrive = (t_start[end - 1] + dt[end - 1]) + 0.5 * dt[end - 1]
            base = dwell_end(arrive, hold[end - 1], period) + 0.5 * dt[end]
        first = end
    return w, w_in, np.vstack([x_prev[None, :], pos[:-1]]), t_start, width_start, width_end


@kernel(python=_ramp_rows_numpy)
def _ramp_rows(dx, pos, dt, dt_last, kind, rest, hold, start_rest, x_prev, w_prev, dt_prev,
               kind_prev, base, period):
    """Per increment (m of them: ``dx``, ``pos`` (m, d) mm, sample times ``dt`` (s), window
    ``kind``, ``rest`` after it with a dwell of ``hold`` s, a ``start_rest`` before it;
    ``dt_last`` s: the time of the one after the last): its velocity w = dx / dt (mm/s),
    the velocity before it (``w_prev`` first, 0 after a rest), the position before it
    (``x_prev`` first), the time of its start (``base`` s first; after a stop the next start
    ramp, dt wide, begins when the end ramp, dt wide, and the dwell are over: ``dwell_end``
    on the servo ``period`` s), and the
    widths (s) of the ramps at its start (``dt_prev``, ``kind_prev``: the increment before
    the first) and at its end (dt at a stop)."""
    m, d = dx.shape
    w, w_in, x_start = np.empty((m, d)), np.empty((m, d)), np.empty((m, d))
    t_start, width_start, width_end = np.empty(m), np.empty(m), np.empty(m)
    acc = 0.0
    first = 0                            # the increment the clock last restarted at
    for i in range(m):
        nxt = dt[i + 1] if i + 1 < m else dt_last
        width_end[i] = dt[i] if rest[i] else _ramp_width(dt[i], nxt, kind[i])
        if start_rest[i]:
            width_start[i] = dt[i]
        elif i == 0:
            width_start[i] = _ramp_width(dt_prev, dt[0], kind_prev)
        else:
            width_start[i] = width_end[i - 1]
        for j in range(d):
            w[i, j] = dx[i, j] / dt[i]
            x_start[i, j] = x_prev[j] if i == 0 else pos[i - 1, j]
            w_in[i, j] = 0.0 if start_rest[i] else (w_prev[j] if i == 0 else w[i - 1, j])
        if i == 0:
            t_start[i] = base + 0.0
        elif start_rest[i] and hold[i - 1] > 0.0:   # after a dwell: from its last tick
            arrive = (t_start[i - 1] + dt[i - 1]) + 0.5 * dt[i - 1]
            base = dwell_end(arrive, hold[i - 1], period) + 0.5 * dt[i]
            first = i
            t_start[i] = base + 0.0
        else:                            # base + np.cumsum, the stops' extra time added
            extra = 0.5 * dt[i - 1] + hold[i - 1] + 0.5 * dt[i] if start_rest[i] else 0.0
            acc = dt[i - 1] + extra if i == first + 1 else acc + (dt[i - 1] + extra)
            t_start[i] = base + acc
    return w, w_in, x_start, t_start, width_start, width_end


@kernel
def dwell_end(arrive, hold, period):
    """When a dwell of ``hold`` s ends (s) that begins as the motion comes to rest at
    ``arrive`` s: ``ceil(hold / period)`` servo periods after the first tick at or after the
    arrival, so that the ticks at rest span at least ``hold`` (LinuxCNC dwells at least P);
    ``arrive + hold`` without a dwell (hold 0)."""
    if not hold > 0.0:
        return arrive + hold
    ticks = math.ceil(arrive / period - 1e-9) + math.ceil(hold / period - 1e-9)
    return ticks * period


@kernel
def _ramp_width(a, b, kind):
    """knot_windows.ramp_widths of one knot: np.minimum(a, b) (s; a NaN wins) but for the
    kinds around an exact corner, knot_windows.window."""
    if kind >= EDGE_IN:
        return window(a, b, kind)
    return a if a < b or a != a else b


def _with_stop_ramps(ramps, centre_stop, width_stop, x_stop, w_stop):
    """The start ramps ``ramps`` (centre s, width s, position mm, velocities before and after
    mm/s, in order of time) with the ramps to rest at the stops added (their centre and width
    s, position mm and the velocity before mm/s), sorted by centre time."""
    centre, width, x_c, v0, v1 = ramps
    centre = np.concatenate([centre, centre_stop])
    width = np.concatenate([width, width_stop])
    x_c = np.concatenate([x_c, x_stop])
    v0 = np.concatenate([v0, w_stop])
    v1 = np.concatenate([v1, np.zeros_like(w_stop)])
    order = np.argsort(centre, kind="stable")
    return centre[order], width[order], x_c[order], v0[order], v1[order]


def _rank(edges, keys, side="right"):
    """np.searchsorted(edges, keys, side) for increasing ``keys`` (sample times, s, or path
    positions, mm): a merge when ``edges`` never decrease, as the time law's nodes, the
    ramps' and knots' times and the increments' ends do."""
    out = np.empty(len(keys), np.int64)
    if _merge_rank(edges, keys, out, side == "right"):
        return out
    return np.searchsorted(edges, keys, side=side)


@kernel
def _merge_rank(edges, keys, out, at_too):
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


@kernel
def _ramp_positions(tau, r, centre, r_start, width, x_c, v0, v1):
    """Positions (m, d) mm at the tick times ``tau`` (s), tick i on the ramp ``r[i]`` (the
    last starting at or before it): inside the ramp x_c + v0 h + (v1 - v0) hr^2 / (2 W),
    after it x_c + v1 h, with h the time from the ramp's centre and hr from its start (s).
    Before the first ramp (-1) the motion has the first ramp's incoming velocity: the
    previous chunk stops one tick short of that ramp's start, which rounding can put just
    after the tick."""
    m, d = len(tau), x_c.shape[1]
    pos = np.empty((m, d))
    for i in range(m):
        k = r[i]
        if k < 0:
            for j in range(d):
                pos[i, j] = x_c[0, j] + v0[0, j] * (tau[i] - centre[0])
            continue
        h = tau[i] - centre[k]
        hr = tau[i] - r_start[k]
        if tau[i] < centre[k] + 0.5 * width[k]:
            for j in range(d):
                pos[i, j] = x_c[k, j] + v0[k, j] * h + (v1[k, j] - v0[k, j]) * hr * hr / \
                    (2.0 * width[k])
        else:
            for j in range(d):
                pos[i, j] = x_c[k, j] + v1[k, j] * h
    return pos
