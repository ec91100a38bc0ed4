"""The planning stages after the front, streamed chunk by chunk: the nominal interpolator's
records -> servo-rate positions.

    for pos_mm, line in plan_positions(items, machine):
        ...   # pos_mm (m, n_axes): positions at t = j * servo_period, in order

Stages (docs/pipeline.md walks one move through them), each an object with
``push(record) -> record | None`` and ``finish()`` over the records of records.py:
  interpolate.NominalInterpolator  Segment / Stop -> Increments at the programmed feed
  feedrate.FeedrateStage           Increments -> Timed: chapter-4 sample times, windows of
                                   each knot's kind (thesis 4.7)   (Stage1)
  timelaw.TimeLaw                 Timed -> ServoIncrements, re-interpolated at the modulated
                                   feed, one servo period each
  feedrate.FeedrateStage           ServoIncrements -> Timed: the same rules with the ramp
                                   window, the servo-rate guard
  resample.ServoResampler          Timed -> Ticks, positions at the constant servo period
                                   (ServoStages: the last three)
Each stage keeps only its look-ahead window, so memory does not grow with the program. The
limits each feedrate stage enforces are the constraint objects of constraints.py
(``stage_limits``).

A time-only plan runs every stage up to the guard and replaces the resampler by
``KnotClock``, which keeps the resampler's clock (hence the cycle time and sample count
exactly) and takes the other figures from the guarded knots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..machine.config import linear_columns
from ..output import position_decimals
from ..portable_math import row_norms
from ..stream.items import LeadHold
from ..timing.constraints import AxisAcceleration, AxisVelocity, GridTime, PathSpeed
from ..timing.feedrate import FeedrateStage
from ..timing.interpolate import NominalInterpolator
from ..timing.kinds import RAMP
from ..timing.knot_windows import ramp_widths
from ..timing.ramps import dwell_end
from ..timing.records import Record
from ..timing.resample import ServoResampler
from ..timing.timelaw import TimeLaw

#: Relative head-room of the first (thesis) pass under the limits, so that the servo-rate
#: guard rarely has to slow anything down.
STAGE1_MARGIN = 1e-3
#: Relative head-room of the guard, which covers rounding the output to its resolution.
STAGE2_MARGIN = 2e-4
#: The same for the velocity limits: stage 1 leaves 1e-4 of vmax (the time split's at-feed
#: test, timeloss.AT_FEED, counts on it), the guard 1e-7 (the floats' rounding only).
STAGE1_VMAX_MARGIN = 1e-4
STAGE2_VMAX_MARGIN = 1e-7
#: Look-ahead window of both feedrate stages: this many stopping distances (the
#: backtracking never reaches further back), plus 1 um so that a rest is always inside.
WINDOW_STOPS = 1.5
WINDOW_SLACK = 1e-3


@dataclass
class PlanStats:
    """What the stages did: counts of increments and how often the guard changed a time."""

    nominal_increments: int = 0
    servo_increments: int = 0
    stops: int = 0
    window_overflows: int = 0
    guard_raised: int = 0


def stage_limits(machine):
    """Feedrate stage 1's and the guard's constraints and their look-ahead window (mm)."""
    window = WINDOW_STOPS * machine.stopping_distance + WINDOW_SLACK
    # Rounding the written positions to their resolution q changes an increment by up to
    # q per axis (q sqrt(d) in length): the limits leave that much room at the servo rate.
    slack = 1.0 / 10 ** position_decimals(machine) / machine.servo_period
    feed = PathSpeed(slack * math.sqrt(machine.n_axes), 2.0 * slack)
    first = ((AxisVelocity(machine.vmax * (1.0 - STAGE1_VMAX_MARGIN) - slack), feed),
             AxisAcceleration(machine.amax * (1.0 - STAGE1_MARGIN)), window)
    guard = ((AxisVelocity(machine.vmax * (1.0 - STAGE2_VMAX_MARGIN) - slack), feed, GridTime()),
             AxisAcceleration(machine.amax * (1.0 - STAGE2_MARGIN)), window)
    return first, guard


@dataclass(frozen=True)
class MotionStart:
    """Stage1's first output once motion begins: the start position (d,) mm."""

    start: np.ndarray


@dataclass(frozen=True)
class Stage1End:
    """Stage1's last output: the final records.Timed (or None) and its counts."""

    timed: object
    nominal_increments: int
    stops: int
    overflow: int


class Stage1:
    """Feedrate stage 1, the chapter-4 pass, over the nominal interpolator's records
    (records.Increments, items.LeadHold): ``push(rec)`` and ``finish()`` return the
    list of what ServoStages takes: LeadHold, a MotionStart before the first records.Timed,
    the Timed records, and last a Stage1End."""

    def __init__(self, machine):
        self.stage = FeedrateStage(*stage_limits(machine)[0])
        self.started = False
        self.nominal_increments = self.stops = 0

    def push(self, rec) -> list:
        if isinstance(rec, LeadHold):
            return [rec]
        out = []
        if not self.started:
            self.started = True
            out.append(MotionStart(rec.pos[0] - rec.dx[0]))
        self.nominal_increments += len(rec)
        self.stops += int(np.sum(rec.rest_after))
        timed = self.stage.push(rec)
        return out + [timed] if timed is not None else out

    def finish(self) -> list:
        timed = self.stage.finish() if self.started else None
        return [Stage1End(timed, self.nominal_increments, self.stops, self.stage.overflow)]


def stage1_outputs(records, machine):
    """Stage1 over the interpolator's ``records``: its outputs in order."""
    stage = Stage1(machine)
    for rec in records:
        yield from stage.push(rec)
    yield from stage.finish()


class ServoStages:
    """The stages after Stage1 in a row: the time law, the servo-rate guard (feedrate stage
    2) and the servo resampler. ``push(x)`` takes each Stage1 output and returns an iterable
    of the records.Ticks now known (``time_only``: of KnotSpans, from a KnotClock in the
    resampler's place), made as they are taken: take them all before the next push.
    ``stats`` counts as it goes."""

    def __init__(self, machine, stats: PlanStats | None = None, time_only: bool = False):
        self.time_only, self.machine = time_only, machine
        self.stats = stats if stats is not None else PlanStats()
        self.period = machine.servo_period
        self.stage2 = FeedrateStage(*stage_limits(machine)[1])
        self.timelaw = self.resampler = None    # built at the MotionStart
        self.lead_hold = 0.0                    # s of rest before the first motion

    def push(self, x) -> list:
        if isinstance(x, LeadHold):
            self.lead_hold += x.hold
            return []
        if isinstance(x, MotionStart):
            self.timelaw = TimeLaw(self.period, x.start)
            if self.time_only:
                self.resampler = KnotClock(self.period, x.start, self.lead_hold,
                                           linear_columns(self.machine.axes))
            else:
                self.resampler = ServoResampler(self.period, x.start, self.lead_hold)
            return []
        if isinstance(x, Stage1End):
            self.stats.nominal_increments, self.stats.stops = x.nominal_increments, x.stops
            if self.timelaw is None:
                return []
            out = self._servo(x.timed, final=True)
            self.stats.window_overflows = x.overflow + self.stage2.overflow
            return out
        return self._servo(x, final=False)

    def _servo(self, timed, final):
        servo = self.timelaw.push(timed)
        guarded = [self.stage2.push(servo) if servo is not None else None]
        if servo is not None:
            self.stats.servo_increments += len(servo)
        if final:
            guarded.append(self.stage2.finish())
        guarded = [g for g in guarded if g is not None]
        for g in guarded:
            self.stats.guard_raised += int(np.sum(g.dt > g.dt_min * (1 + 1e-9)))
        return self._resampled(guarded, final)

    def _resampled(self, guarded, final):
        """The resampler's records of ``guarded`` (and its last, ``final``), made as they
        are taken: a long dwell's ticks come in pieces (ServoResampler.more)."""
        for g in guarded:
            yield from self._pieces(self.resampler.push(g))
        if final:
            yield from self._pieces(self.resampler.finish())

    def _pieces(self, first):
        if first is not None:
            yield first
        while (piece := self.resampler.more()) is not None:
            yield piece


class KnotClock:
    """The resampler's stand-in in a time-only plan: the same ``push(timed)`` / ``finish()``
    over the guard's records.Timed, but no positions. It keeps ServoResampler's clock (knot
    times, ramps of width dt at stops, dwells), so ``samples`` and ``cycle_time`` are the
    full plan's exactly. The other figures come from the knots: per-axis peak velocity
    max |dX_i| / dt_i (mm/s) and acceleration max |w_i+1 - w_i| / W_i over the ramps (mm/s^2),
    bounds of the servo ticks' differences, which are means of those; the path length
    sum |dX_i| (mm) and peak path speed, over the ``linear`` columns where a machine has a
    rotary axis (no degrees in them, as the full plan's writer counts them). ``push``
    returns a ``KnotSpans`` for TimeLoss."""

    def __init__(self, period, start_pos, lead_hold=0.0, linear=None):
        self.period = float(period)
        self.start = np.asarray(start_pos, float)
        self.end = self.start.copy()
        self._t_free = dwell_end(0.0, float(lead_hold), self.period)  # at rest: when the next
        #                                                           start ramp may begin (s)
        self._t_knot = 0.0                # moving: time of the last knot (s)
        self._at_rest = True
        self._w_prev = np.zeros_like(self.start)
        self._dt_prev = 0.0
        self._kind_prev = RAMP
        self.max_v = np.zeros_like(self.start)
        self.max_a = np.zeros_like(self.start)
        self.max_speed = 0.0
        self.length = 0.0
        self.lead_hold = float(lead_hold)
        self.linear = linear
        self._line = 0

    @property
    def samples(self) -> int:
        """Servo ticks of the full plan: up to the first at or after the end (at rest)."""
        return int(np.ceil(self._t_free / self.period - 1e-9)) + 1

    @property
    def cycle_time(self) -> float:
        return (self.samples - 1) * self.period

    @property
    def planned(self) -> float:
        """The motion time (s) of the knots pushed so far."""
        return max(self._t_knot, self._t_free)

    def push(self, timed):
        if timed is None or len(timed) == 0:
            return None
        dt, inc = timed.dt, timed.inc
        rest = inc.rest_after
        start_rest = np.concatenate([[self._at_rest], rest[:-1]])
        base = self._t_free + 0.5 * dt[0] if self._at_rest else self._t_knot
        t_end, dwell = self._knot_times(dt, inc.hold, start_rest, base)
        self._t_knot = t_end[-1]
        if rest[-1]:
            self._t_free = dwell_end(t_end[-1] + 0.5 * dt[-1], float(inc.hold[-1]), self.period)
            dwell[-1] = self._t_free - (t_end[-1] + 0.5 * dt[-1])
        self._figures(timed, start_rest)
        self._at_rest = bool(rest[-1])
        spans = KnotSpans.of(timed, start_rest, dwell)
        if self.lead_hold > 0.0:                   # a dwell before the first motion
            lead = dwell_end(0.0, self.lead_hold, self.period)
            spans = KnotSpans.concat([KnotSpans.rest(lead, inc.line[0], len(self.start)), spans])
            self.lead_hold = 0.0
        self._line = int(inc.line[-1])
        return spans

    def _knot_times(self, dt, hold, start_rest, base):
        """The time (s) of the knot at the end of each increment (sample times ``dt`` s),
        the first starting at ``base`` s, as ServoResampler's clock: after a stop the next
        start ramp begins when the end ramp and the dwell (``dwell_end``) are over. Also the
        time (s) at rest after each increment that ends at a stop (0 elsewhere)."""
        extra = np.zeros(len(dt))
        sr = np.flatnonzero(start_rest[1:]) + 1
        extra[sr] = 0.5 * dt[sr - 1] + hold[sr - 1] + 0.5 * dt[sr]
        t_end, dwell = np.empty(len(dt)), np.zeros(len(dt))
        dwell[sr - 1] = hold[sr - 1]
        first = 0                        # the clock restarts after each dwell, on a tick
        for end in np.append(sr[hold[sr - 1] > 0.0], len(dt)).tolist():
            t_end[first:end] = base + np.cumsum(dt[first:end] +
                                                np.concatenate([[0.0], extra[first + 1:end]]))
            if end < len(dt):
                arrive = t_end[end - 1] + 0.5 * dt[end - 1]
                free = dwell_end(arrive, float(hold[end - 1]), self.period)
                dwell[end - 1] = free - arrive
                base = free + 0.5 * dt[end]
            first = end
        return t_end, dwell

    def _figures(self, timed, start_rest):
        """Peak velocity and acceleration per axis, path length and speed, over the knots."""
        dt, inc = timed.dt, timed.inc
        w = inc.dx / dt[:, None]
        w_in = np.vstack([self._w_prev[None, :], w[:-1]])
        w_in[start_rest] = 0.0
        kind_in = np.concatenate([[self._kind_prev], inc.kind[:-1]])
        width = ramp_widths(np.concatenate([[self._dt_prev], dt[:-1]]), dt, kind_in)
        width[start_rest] = dt[start_rest]
        acc = np.max(np.abs(w - w_in) / width[:, None], axis=0)
        rest = inc.rest_after
        if rest.any():                           # the ramp to rest at a stop
            acc = np.maximum(acc, np.max(np.abs(w[rest]) / dt[rest][:, None], axis=0))
        np.maximum(self.max_v, np.max(np.abs(w), axis=0), out=self.max_v)
        np.maximum(self.max_a, acc, out=self.max_a)
        step = row_norms(inc.dx if self.linear is None else inc.dx[:, self.linear])
        self.length += float(step.sum())
        self.max_speed = max(self.max_speed, float(np.max(step / dt)))
        self._w_prev, self._dt_prev = w[-1].copy(), float(dt[-1])
        self._kind_prev = int(inc.kind[-1])
        self.end = inc.pos[-1].copy()

    def more(self):
        """Nothing (None): a push's spans come whole (ServoResampler.more's counterpart)."""

    def finish(self):
        """The rest after the end up to the last tick (s), as a zero increment."""
        return KnotSpans.rest(self.cycle_time - self._t_free, self._line, len(self.start))


@dataclass(frozen=True)
class KnotSpans(Record):
    """What TimeLoss.add_timed takes from the guarded knots: each increment's ``dx`` (m, d)
    mm, ``line``, its ``dt`` (s) and the cycle time it stands for (``duration``, s: dt, plus
    half of it next to a rest, where the resampler's ramp is dt wide), then a zero increment
    for each dwell (``hold`` s) after a stop."""

    dx: np.ndarray
    line: np.ndarray
    dt: np.ndarray
    duration: np.ndarray

    @classmethod
    def of(cls, timed, start_rest, dwell):
        """The spans of ``timed``, with ``dwell`` (m,) s at rest after each stop."""
        dt, inc = timed.dt, timed.inc
        rest = inc.rest_after
        duration = dt + 0.5 * dt * (start_rest.astype(float) + rest)
        if not rest.any():
            return cls(inc.dx, inc.line, dt, duration)
        at = np.flatnonzero(rest) + 1               # a dwell after each stop
        zeros = np.zeros((len(at), inc.dx.shape[1]))
        return cls(np.insert(inc.dx, at, zeros, axis=0), np.insert(inc.line, at, inc.line[at - 1]),
                   np.insert(dt, at, 1.0), np.insert(duration, at, dwell[at - 1]))

    @classmethod
    def rest(cls, duration, line, n_axes):
        """``duration`` s at rest on ``line``."""
        return cls(np.zeros((1, n_axes)), np.array([line], np.int64), np.ones(1),
                   np.array([max(duration, 0.0)]))


def nominal_records(items, machine, budget=None):
    """The nominal interpolator over ``items`` (the stream's segments and ``items.Stop``
    markers, in program order) within the tolerance ``budget`` (path.budget.ToleranceBudget;
    None: the machine's exact one): its records (records.Increments, items.LeadHold) in
    order, for Stage1.push."""
    interp = NominalInterpolator(machine, budget)
    for item in items:
        rec = interp.push(item)
        if rec is not None:
            yield rec
        while (rec := interp.more()) is not None:     # a long segment's pieces
            yield rec
    rec = interp.finish()
    if rec is not None:
        yield rec


def plan_positions(items, machine, budget=None, stats: PlanStats | None = None):
    """Yield (pos (m, d) mm, line (m,)) for consecutive servo ticks, t = j * servo_period.

    ``items`` yields the stream's segments and ``items.Stop`` markers in program
    order. The first tick is the program's start position, the last its end position, both at
    rest.
    """
    records = nominal_records(items, machine, budget)
    yield from servo_ticks(stage1_outputs(records, machine), machine, stats)


def servo_ticks(outputs, machine, stats, envelope=None, jerk=None):
    """(pos, line) of the servo ticks that ServoStages makes of Stage1's ``outputs``, each
    chunk first checked against ``envelope`` (envelope.Envelope) when there is one; with a
    ``jerk.JerkShape``, through its moving average (jerk.JerkFilter), whose ``PAD`` rest
    ticks come first and last."""
    servo = ServoStages(machine, stats)
    average = None
    if jerk is not None:
        from ..timing.jerk import JerkFilter, note_lines
        average = JerkFilter(jerk)
    for x in outputs:
        if average is not None:             # lines planned without jmax (G64 R0)
            note_lines(x, average.free, average.bound, average.corners)
        for ticks in servo.push(x):
            if envelope is not None:
                envelope.check(ticks.pos, ticks.line)
            if average is None:
                yield ticks.pos, ticks.line
            else:
                pos, line = average.push(ticks.pos, ticks.line)
                if len(pos):                  # it holds a stretch until the stretch ends
                    yield pos, line
    if average is not None:
        pos, line = average.finish()
        if len(pos):
            yield pos, line
