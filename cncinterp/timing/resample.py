"""From variable sample times to the constant servo period (thesis 4.1), the second step:
``ServoResampler``, after timelaw.TimeLaw and the servo-rate guard (feedrate stage 2).

The guarded increments become positions at t = j * T. Between knots the motion has the
constant velocity w_i = dX_i / dt_i; around knot i the velocity changes linearly from w_i to
w_{i+1} over a ramp of width W_i = min(dt_i, dt_{i+1}) centred on the knot (W = dt for a
start from or a stop at rest; around an exact corner the windows of motion_types' EDGE_IN
... WIDE kinds, which do not overlap either). The ramp is symmetric, so every position after
it is exactly the polyline's: no drift, and rest points are reached exactly.
Its acceleration is (w_{i+1} - w_i) / W_i, the quantity the optimizer bounds; a servo-rate
second difference is a weighted mean of that acceleration and a first difference a mean
of the velocity, so the sampled trajectory keeps every limit. Inside the ramp the path
leaves the polyline by at most |w_{i+1} - w_i| W_i / 8.

The ramps' arithmetic is ramps.py's; this module keeps the stage's state across chunks.
"""

from __future__ import annotations

import numpy as np

from . import interpolate, ranks
from .kinds import RAMP
from .ramps import dwell_end, ramp_positions, ramp_rows, with_stop_ramps
from .records import Ticks, Timed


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
        w, w_in, x_start, t_start, width_start, width_end = ramp_rows(
            inc.dx, inc.pos, dt, float(dt_last), inc.kind, rest, inc.hold, start_rest,
            self._x_prev, self._w_prev, float(self._dt_prev), int(self._kind_prev), float(base),
            self.period)
        t_end = t_start + dt
        ramps = (t_start, width_start, x_start, w_in, w)    # t_start never decreases: in order
        if rest.any():
            ramps = with_stop_ramps(ramps, t_end[rest], width_end[rest], inc.pos[rest],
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
        """The next ticks: all of them if few (merged ranks, ``ranks.rank``), else a chunk."""
        last = self.j_end if self.whole else min(self.j_end, self.j + interpolate.CHUNK - 1)
        tau = np.arange(self.j, last + 1) * self.period
        self.j = max(self.j, last + 1)
        rank = ranks.rank if self.whole else _searched_rank      # the same counts
        centre, r_start, width, x_c, v0, v1 = self.ramps
        r = rank(r_start, tau) - 1
        pos = ramp_positions(tau, r, centre, r_start, width, x_c, v0, v1)
        lines = self.line[np.minimum(rank(self.edges, tau), len(self.line) - 1)]
        t_before, line_before = self.before
        before = r < 0
        if line_before is not None and before.any():
            lines[before & (tau < t_before)] = line_before
        return Ticks(pos, lines)


def _searched_rank(edges, keys):
    """``ranks.rank(edges, keys)`` by bisection, for a few keys among many edges: how many of
    ``edges`` are at or before each key (np.searchsorted, as ranks.rank where edges decrease)."""
    return np.searchsorted(edges, keys, side="right")
