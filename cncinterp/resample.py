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
   the knot (W = dt for a start from or a stop at rest). The ramp is symmetric, so every
   position after it is exactly the polyline's: no drift, and rest points are reached exactly.
   Its acceleration is (w_{i+1} - w_i) / W_i, the quantity the optimizer bounds; a servo-rate
   second difference is a weighted mean of that acceleration and a first difference a mean
   of the velocity, so the sampled trajectory keeps every limit. Inside the ramp the path
   leaves the polyline by at most |w_{i+1} - w_i| W_i / 8.
"""

from __future__ import annotations

import numpy as np

from .feedrate import MEAN, RAMP


def _concat(a, b):
    if a is None:
        return b
    return {k: np.concatenate([a[k], b[k]]) for k in a}


def _take(d, sl):
    return {k: v[sl] for k, v in d.items()}


#: Samples before a fixed knot are spaced gradually so that they land on it; over this many
#: intervals the spacing changes by at most T / K^2 per step.
GRADE = 64


class TimeLaw:
    """Stage-1 increments (with sample times) in, stage-2 knots at the servo period out.

    ``push(chunk)`` takes a frozen chunk from the stage-1 optimizer (keys dx, dt, rest_after,
    pos, s_start, s_end, seg, line, feed, exact, fixed, hold, kind) and returns stage-2 knots: ``pos`` (m, d)
    knot positions (mm), ``dx`` (m, d), ``dt_nom`` (m,) nominal sample times (s), and per
    increment ``line``, ``feed``, ``rest_after``, ``hold``. Geometry comes from ``registry``
    (segment id -> (segment, path position of its start)).

    The time law has nodes (time, path speed) that mirror the stage-1 windows: the middle of a
    regular increment; both ends of an ``exact`` increment (constant speed along it), pulled
    in by half a ramp at a corner between two exact increments; speed zero at a stop. Fixed
    knots (the ends of exact increments, stops) keep their place; their times come from
    inverting the time law, and the samples before each are spaced to land on it.
    """

    def __init__(self, period, registry, start_pos):
        self.period = float(period)
        self.registry = registry
        self.buf = None
        self.carried = None     # state after the last increment converted, within a block
        self.grid_last = 0.0    # time of the last knot emitted (block-local, s)
        self.last_s = -np.inf   # path position of the last knot emitted (mm)
        self.last_pos = np.asarray(start_pos, float)
        self.span_exact = False  # the knots emitted last opened an exact increment
        self.keep_from = 0       # first buffered increment still needed after a piece

    def push(self, chunk, final=False):
        if chunk is not None and len(chunk["dt"]):
            self.buf = _concat(self.buf, chunk)
        out = []
        while self.buf is not None:
            rest = self.buf["rest_after"]
            stops = np.flatnonzero(rest)
            if len(stops):
                end = int(stops[0]) + 1
                out.append(self._convert(_take(self.buf, slice(0, end)), closes=True))
                self.buf = _take(self.buf, slice(end, None)) if end < len(rest) else None
            else:
                if len(rest) >= 2:
                    out.append(self._convert(self.buf, closes=False))
                    self.buf = _take(self.buf, slice(self.keep_from, None))
                break
        out = [o for o in out if len(o["dt_nom"])]
        if not out:
            return None
        return {k: np.concatenate([o[k] for o in out]) for k in out[0]}

    def _nodes(self, p, closes):
        """Time-law nodes (c time, u speed, S path position) for a piece.

        Each node sits at a fixed path position: the middle of a regular increment, the ends
        of an exact one (pulled in by half a corner ramp), the stop. Between nodes the speed
        changes linearly in time, which with fixed positions gives the duration
        2 dS / (u_a + u_b) of each window (speed squared linear in path length): the law
        passes exactly through the planned positions, with no drift however long the block.
        """
        dt = p["dt"]
        n = len(dt)
        length = np.linalg.norm(p["dx"], axis=1)
        exact = p["exact"]
        kind = p["kind"]
        s_end = p["s_end"]
        s_start = p["s_start"]
        if self.carried is None:            # block start: at rest
            c0, u0, s0, dt_prev, kind_prev = 0.0, 0.0, s_start[0], 0.0, MEAN
        else:
            c0, u0, s0, dt_prev, kind_prev = self.carried
        u = length / dt
        kind_before = np.concatenate([[kind_prev], kind[:-1]])
        dt_before = np.concatenate([[dt_prev], dt[:-1]])
        dt_after = np.concatenate([dt[1:], [np.inf]])
        last = n if closes else n - 1        # increments whose right node is known
        left = np.where(kind_before == RAMP, 0.5 * np.minimum(dt_before, dt), 0.0) * u
        right = np.where(kind == RAMP, 0.5 * np.minimum(dt, dt_after), 0.0) * u
        first = np.where(exact, s_start + left, 0.5 * (s_start + s_end))
        second = np.where(exact, s_end - right, np.nan)
        pos = np.stack([first, second], axis=1)
        pos[last:, 1] = np.nan                   # the last increment's right node waits
        flat = pos.ravel()
        ok = ~np.isnan(flat)
        node_inc = np.repeat(np.arange(n), 2)[ok]
        s_nodes = np.concatenate([[s0], flat[ok]])
        un = np.concatenate([[u0], np.repeat(u, 2)[ok]])
        if closes:
            s_nodes = np.append(s_nodes, s_end[-1])
            un = np.append(un, 0.0)
        ds = np.maximum(np.diff(s_nodes), 0.0)
        both = un[:-1] + un[1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            width = np.where(both > 0, 2.0 * ds / both, 0.0)
        c = c0 + np.concatenate([[0.0], np.cumsum(width)])
        self._node_inc = np.concatenate([[-1], node_inc, [n] if closes else []]).astype(int)
        self._node_state = (dt, kind)
        return c, un, s_nodes

    def _carry(self, c, un, s_nodes, t_done):
        """After a piece that does not close its block: carry the last complete node at or
        before ``t_done`` (the last knot emitted) and keep the increments after it."""
        dt, kind = self._node_state
        inc = self._node_inc
        j = int(np.searchsorted(c, t_done, side="right")) - 1
        p = inc[max(j, 0)]
        if j >= 0 and j + 1 < len(inc) and inc[j + 1] == p:
            p -= 1                           # node j is not its increment's last: step back
        if p < 0:
            self.keep_from = 0               # nothing complete yet: keep the carried state
            return
        last = np.flatnonzero(inc == p)[-1]
        self.carried = (c[last], un[last], s_nodes[last], dt[p], kind[p])
        self.keep_from = p + 1

    def _convert(self, p, closes):
        dt = p["dt"]
        n = len(dt)
        length = np.linalg.norm(p["dx"], axis=1)
        s_end = p["s_end"]
        s_start = p["s_start"]
        exact = p["exact"]
        c, un, s_nodes = self._nodes(p, closes)
        width = np.diff(c)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(width > 0, (un[1:] - un[:-1]) / width, 0.0)
        t_limit = c[-1]
        s_limit = s_nodes[-1]

        def s_at(tau):
            i = np.clip(np.searchsorted(c, tau, side="right") - 1, 0, len(width) - 1)
            h = np.minimum(tau - c[i], width[i])
            return s_nodes[i] + un[i] * h + 0.5 * slope[i] * h * h

        def t_at(s):
            i = np.clip(np.searchsorted(s_nodes, s, side="right") - 1, 0, len(width) - 1)
            ds = np.maximum(s - s_nodes[i], 0.0)
            disc = np.sqrt(np.maximum(un[i] ** 2 + 2.0 * slope[i] * ds, 0.0))
            with np.errstate(divide="ignore", invalid="ignore"):
                h = np.where(un[i] + disc > 0, 2.0 * ds / (un[i] + disc), 0.0)
            return c[i] + np.minimum(h, width[i])

        # Fixed knots: both ends of exact increments, feed changes and the stop, each with a
        # flag telling whether an exact increment starts there (no samples until the next).
        ex = np.flatnonzero(exact)
        fx = np.flatnonzero(p["fixed"] & ~exact)
        nxt_exact = np.append(exact[1:], False)
        fs = np.concatenate([s_start[ex], s_end[ex], s_end[fx], s_end[-1:] if closes else []])
        fk = np.concatenate([ex, ex, fx, [n - 1] if closes else []]).astype(np.int64)
        f_start = np.concatenate([np.ones(len(ex), bool),
                                  np.zeros(len(ex) + len(fx) + closes, bool)])
        f_opens = np.concatenate([np.ones(len(ex), bool), nxt_exact[ex], nxt_exact[fx],
                                  np.zeros(int(closes), bool)])
        order = np.lexsort((~f_opens, fs))
        fs, fk, f_start, f_opens = fs[order], fk[order], f_start[order], f_opens[order]
        if len(fs):   # the corner is the end of one exact increment and the start of the next
            dup = np.concatenate([[False], np.diff(fs) <= 1e-12])
            fs, fk, f_start, f_opens = fs[~dup], fk[~dup], f_start[~dup], f_opens[~dup]
        sel = (fs > self.last_s + 1e-12) & (fs <= s_limit + 1e-12)
        fs, fk, f_start, f_opens = fs[sel], fk[sel], f_start[sel], f_opens[sel]
        ft = t_at(fs)
        if closes and len(fs):
            ft[-1] = c[-1]
        # Samples span by span.
        s_parts, t_parts, k_parts, fixed_parts, start_parts = [], [], [], [], []
        t_last = self.grid_last
        for i in range(len(fs) + 1):
            if i < len(fs):
                t_b = ft[i]
                if not self.span_exact:
                    tau = self._span_samples(t_last, t_b)
                    s_parts.append(s_at(tau))
                    t_parts.append(tau)
                    k_parts.append(None)
                    fixed_parts.append(np.zeros(len(tau), bool))
                    start_parts.append(np.zeros(len(tau), bool))
                s_parts.append(fs[i:i + 1])
                t_parts.append(np.array([max(t_b, t_last)]))
                k_parts.append(fk[i:i + 1])
                fixed_parts.append(np.ones(1, bool))
                start_parts.append(f_start[i:i + 1])
                t_last = max(t_b, t_last)
                self.span_exact = bool(f_opens[i])
            elif not self.span_exact and not closes:
                tau = self._open_samples(t_last, t_limit)
                s_parts.append(s_at(tau))
                t_parts.append(tau)
                k_parts.append(None)
                fixed_parts.append(np.zeros(len(tau), bool))
                start_parts.append(np.zeros(len(tau), bool))
                if len(tau):
                    t_last = tau[-1]
        s_all = np.concatenate(s_parts)
        t_all = np.concatenate(t_parts)
        fixed = np.concatenate(fixed_parts)
        start_flag = np.concatenate(start_parts)
        k_all = np.minimum(np.searchsorted(s_end, s_all, side="left"), n - 1)
        k_fixed = [kp for kp in k_parts if kp is not None]
        if k_fixed:
            k_all[fixed] = np.concatenate(k_fixed)
        # Keep the path position increasing (a drifted sample never passes a fixed knot).
        prev_s = np.concatenate([[self.last_s], s_all[:-1]])
        keep = fixed | (s_all > prev_s + 1e-12)
        nxt_fixed_s = np.minimum.accumulate(np.where(fixed, s_all, np.inf)[::-1])[::-1]
        keep &= fixed | (s_all < nxt_fixed_s - 1e-12)
        s_all, t_all, k_all = s_all[keep], t_all[keep], k_all[keep]
        fixed, start_flag = fixed[keep], start_flag[keep]
        pos = np.empty((len(s_all), self.last_pos.shape[0]))
        spec = np.flatnonzero(fixed)
        kk = k_all[spec]
        pos[spec] = np.where(start_flag[spec][:, None], (p["pos"] - p["dx"])[kk], p["pos"][kk])
        samp = np.flatnonzero(~fixed)
        if len(samp):
            seg_of = p["seg"][k_all[samp]]
            for sid in np.unique(seg_of):
                m = samp[seg_of == sid]
                seg, seg_s0 = self.registry[int(sid)]
                pos[m] = seg.points(s_all[m] - seg_s0)
        owner = np.where(start_flag, np.maximum(k_all - 1, 0), k_all)
        prev = np.vstack([self.last_pos[None, :], pos[:-1]]) if len(pos) else pos
        dt_nom = np.diff(np.concatenate([[self.grid_last], t_all]))
        rest = np.zeros(len(s_all), bool)
        hold = np.zeros(len(s_all))
        if closes and len(s_all):
            rest[-1] = True
            hold[-1] = p["hold"][-1]
        result = dict(dx=pos - prev, pos=pos, dt_nom=dt_nom, line=p["line"][owner],
                      feed=p["feed"][owner], rest_after=rest, hold=hold)
        if len(s_all):
            self.last_s = s_all[-1]
            self.last_pos = pos[-1].copy()
            self.grid_last = t_all[-1]
        if closes:
            self.carried = None
            self.grid_last = 0.0
            self.span_exact = False
        else:
            self._carry(c, un, s_nodes, self.grid_last)
        return result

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


class ServoResampler:
    """Stage-2 increments with sample times in, positions at t = j * T out (module docstring).

    ``push(chunk)`` takes frozen increments (keys dx, pos, dt, rest_after, hold, line) and
    returns ``(pos (m, d) mm, line (m,))`` for the servo ticks it can now compute, or None.
    ``start_pos`` is the position before the first increment; ``lead_hold`` seconds of rest
    come first (a G4 before any motion).
    """

    def __init__(self, period, start_pos, lead_hold=0.0):
        self.period = float(period)
        self.next_j = 0
        self.pending = None            # last increment: its end ramp needs the next one
        self.x_prev = np.asarray(start_pos, float)
        self.w_prev = np.zeros_like(self.x_prev)
        self.dt_prev = 0.0
        self.at_rest = True
        self.t_free = float(lead_hold)  # at rest: time when the next start ramp may begin
        self.t_knot = 0.0               # moving: time of the knot before the next increment
        self.line = 0

    def push(self, chunk, final=False):
        items = chunk
        if self.pending is not None:
            items = _concat(self.pending, chunk) if chunk is not None else self.pending
        self.pending = None
        if items is None or len(items["dt"]) == 0:
            if final and self.at_rest:       # the first tick at or after the end
                js = np.arange(self.next_j, int(np.ceil(self.t_free / self.period - 1e-9)) + 1)
                self.next_j += len(js)
                return (np.repeat(self.x_prev[None, :], len(js), axis=0),
                        np.full(len(js), self.line))
            return None
        n = len(items["dt"])
        if not final and not items["rest_after"][-1]:
            self.pending = _take(items, slice(n - 1, n))
            items = _take(items, slice(0, n - 1))
            if n == 1:
                return None
        return self._ramps(items, final)

    def _ramps(self, it, final):
        period = self.period
        dt = it["dt"]
        w = it["dx"] / dt[:, None]
        n = len(dt)
        rest = it["rest_after"]
        hold = it["hold"]
        start_rest = np.empty(n, bool)
        start_rest[0] = self.at_rest
        start_rest[1:] = rest[:-1]
        next_dt = np.concatenate([dt[1:], [self.pending["dt"][0] if self.pending is not None
                                           else dt[-1]]])
        width_end = np.where(rest, dt, np.minimum(dt, next_dt))
        width_start = np.concatenate([[min(self.dt_prev, dt[0])], width_end[:-1]])
        width_start[start_rest] = dt[start_rest]
        w_in = np.vstack([self.w_prev[None, :], w[:-1]])
        w_in[start_rest] = 0.0
        # Knot times. After a stop the next start ramp (width dt) begins when the end ramp
        # (width dt) and the dwell are over.
        extra = np.zeros(n)
        sr = np.flatnonzero(start_rest[1:]) + 1
        extra[sr] = 0.5 * dt[sr - 1] + hold[sr - 1] + 0.5 * dt[sr]
        base = self.t_free + 0.5 * dt[0] if self.at_rest else self.t_knot
        t_start = base + np.concatenate([[0.0], np.cumsum(dt[:-1] + extra[1:])])
        t_end = t_start + dt
        x_start = np.vstack([self.x_prev[None, :], it["pos"][:-1]])
        # Ramps: one at the start of every increment, one more at every stop.
        centre = np.concatenate([t_start, t_end[rest]])
        width = np.concatenate([width_start, width_end[rest]])
        x_c = np.concatenate([x_start, it["pos"][rest]])
        v0 = np.concatenate([w_in, w[rest]])
        v1 = np.concatenate([w, np.zeros((int(rest.sum()), w.shape[1]))])
        order = np.argsort(centre, kind="stable")
        centre, width, x_c = centre[order], width[order], x_c[order]
        v0, v1 = v0[order], v1[order]
        r_start = centre - 0.5 * width
        # Ticks that are known now: before the ramp at the end of the last increment, or, at a
        # stop, up to the end of the dwell (and at the program end, the first tick after it).
        if rest[-1]:
            t_free = t_end[-1] + 0.5 * dt[-1] + hold[-1]
            j_end = int(np.ceil(t_free / period - 1e-9)) - (0 if final else 1)
        else:
            t_free = None
            j_end = int(np.ceil((t_end[-1] - 0.5 * width_end[-1]) / period)) - 1
        js = np.arange(self.next_j, j_end + 1)
        tau = js * period
        r = np.searchsorted(r_start, tau, side="right") - 1
        before = r < 0
        r = np.maximum(r, 0)
        h = (tau - centre[r])[:, None]
        hr = (tau - r_start[r])[:, None]
        in_ramp = (tau < centre[r] + 0.5 * width[r])[:, None]
        pos = np.where(in_ramp,
                       x_c[r] + v0[r] * h + (v1[r] - v0[r]) * hr * hr / (2.0 * width[r][:, None]),
                       x_c[r] + v1[r] * h)
        pos[before] = x_start[0]
        # The line of the increment being traversed at each tick (before the first one
        # starts, the line of the motion that came before).
        inc = np.searchsorted(t_end, tau, side="right")
        lines = it["line"][np.minimum(inc, n - 1)]
        if self.next_j and before.any():
            lines[before & (tau < t_start[0] - 0.5 * width_start[0])] = self.line
        # State for the next chunk.
        if len(js):
            self.next_j = int(js[-1]) + 1
        self.x_prev = it["pos"][-1].copy()
        self.w_prev = w[-1].copy()
        self.dt_prev = dt[-1]
        self.at_rest = bool(rest[-1])
        self.t_knot = t_end[-1]
        if t_free is not None:
            self.t_free = t_free
        self.line = int(it["line"][-1])
        return pos, lines
