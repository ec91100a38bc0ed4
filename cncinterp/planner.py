"""The planning pipeline: segments -> servo-rate positions, streamed chunk by chunk.

    for pos_mm, line in plan_positions(items, machine):
        ...   # pos_mm (m, n_axes): positions at t = j * servo_period, in order

Stages (docs/pipeline.md walks one move through them):
  interpolate.nominal_increments   increments at the programmed feed
  feedrate.FeedrateOptimizer       chapter-4 sample times, mean window (thesis 4.7)
  resample.TimeLaw                 re-interpolated at the modulated feed, one servo period each
  feedrate.FeedrateOptimizer       the same rules with the ramp window: the servo-rate guard
  resample.ServoResampler          positions at the constant servo period
Each stage keeps only its look-ahead window, so memory does not grow with the program.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .feedrate import RAMP, FeedrateOptimizer
from .interpolate import CORNER_TOL, nominal_increments
from .output import position_decimals
from .resample import ServoResampler, TimeLaw

#: Relative head-room of the first (thesis) pass under the limits, so that the servo-rate
#: guard rarely has to slow anything down.
STAGE1_MARGIN = 1e-3
#: Relative head-room of the guard, which covers rounding the output to its resolution.
STAGE2_MARGIN = 2e-4


@dataclass
class PlanStats:
    """What the stages did: counts of increments and how often the guard changed a time."""

    nominal_increments: int = 0
    servo_increments: int = 0
    stops: int = 0
    window_overflows: int = 0
    guard_raised: int = 0
    peak_buffer: int = 0
    extra: dict = field(default_factory=dict)


def _velocity_times(dx, length, feed, vmax, dt_floor=None):
    """Rule 1xy: least sample time (s) for the axis speed limits and the feed (mm/s)."""
    dt = np.max(np.abs(dx) / vmax, axis=1)
    np.maximum(dt, length / feed, out=dt)
    if dt_floor is not None:
        np.maximum(dt, dt_floor, out=dt)
    return dt


def _slowed(feed, slack):
    """The feed (mm/s) less the rounding ``slack`` (mm/s), never below a hundredth of it."""
    return np.maximum(feed * (1.0 - 1e-7) - slack, 0.01 * feed)


def plan_positions(items, machine, corner_tol: float = CORNER_TOL, stats: PlanStats | None = None):
    """Yield (pos (m, d) mm, line (m,)) for consecutive servo ticks, t = j * servo_period.

    ``items`` yields geometry ``Segment`` objects and ``interpolate.Stop`` markers in program
    order. The first tick is the program's start position, the last its end position, both at
    rest.
    """
    stats = stats if stats is not None else PlanStats()
    period = machine.servo_period
    window = 1.5 * machine.stopping_distance + 1e-3
    # Rounding the written positions to their resolution q changes an increment by up to q
    # per axis (q sqrt(d) in length): the limits leave that much room at the servo rate.
    slack = 10.0 ** -position_decimals(machine) / period
    v1 = machine.vmax * (1.0 - 1e-4) - slack
    v2 = machine.vmax * (1.0 - 1e-7) - slack
    feed_slack = slack * math.sqrt(machine.n_axes)
    stage1 = FeedrateOptimizer(machine.amax * (1.0 - STAGE1_MARGIN), window)
    stage2 = FeedrateOptimizer(machine.amax * (1.0 - STAGE2_MARGIN), window)
    registry: dict = {}
    timelaw = resampler = None
    lead_hold = 0.0

    def through_stage2(frozen1, final):
        out = timelaw.push(frozen1, final=final)
        if out is not None and len(out["dt_nom"]):
            length = np.linalg.norm(out["dx"], axis=1)
            dt0 = _velocity_times(out["dx"], length, _slowed(out["feed"], feed_slack), v2,
                                  out["dt_nom"])
            frozen2 = stage2.push(out["dx"], dt0, out["rest_after"],
                                  np.full(len(dt0), RAMP), pos=out["pos"],
                                  line=out["line"], hold=out["hold"], dt_nom=dt0.copy())
            stats.servo_increments += len(dt0)
        else:
            frozen2 = None
        results = []
        for f2 in ([frozen2] if frozen2 is not None else []) + \
                ([stage2.finish()] if final else []):
            if f2 is None:
                continue
            stats.guard_raised += int(np.sum(f2["dt"] > f2["dt_nom"] * (1 + 1e-9)))
            r = resampler.push(f2, final=False)
            if r is not None:
                results.append(r)
        if final:
            r = resampler.push(None, final=True)
            if r is not None:
                results.append(r)
        return results

    for chunk in nominal_increments(items, machine, registry, corner_tol=corner_tol):
        if "lead_hold" in chunk:
            lead_hold += chunk["lead_hold"]
            continue
        if timelaw is None:
            start = chunk["pos"][0] - chunk["dx"][0]
            timelaw = TimeLaw(period, registry, start)
            resampler = ServoResampler(period, start, lead_hold)
        length = np.linalg.norm(chunk["dx"], axis=1)
        dt0 = _velocity_times(chunk["dx"], length, _slowed(chunk["feed"], feed_slack), v1)
        stats.nominal_increments += len(dt0)
        stats.stops += int(np.sum(chunk["rest_after"]))
        payload = {k: chunk[k] for k in ("pos", "s_start", "s_end", "seg", "line", "feed",
                                         "exact", "fixed", "hold", "kind")}
        frozen1 = stage1.push(chunk["dx"], dt0, chunk["rest_after"], chunk["kind"], **payload)
        stats.peak_buffer = max(stats.peak_buffer, len(stage1.buf["dt"]) if stage1.buf else 0)
        if frozen1 is not None:
            for r in through_stage2(frozen1, final=False):
                yield r
            _forget_segments(registry, timelaw)
    if timelaw is None:
        return
    for r in through_stage2(stage1.finish(), final=True):
        yield r
    stats.window_overflows = stage1.overflow + stage2.overflow


def _forget_segments(registry, timelaw):
    """Drop the segments that the time law (the last stage that reads geometry) no longer
    holds increments on (bounded memory)."""
    if timelaw.buf is None or not len(timelaw.buf["seg"]):
        return
    oldest_live = int(timelaw.buf["seg"][0])
    for sid in [s for s in registry if s < oldest_live]:
        del registry[sid]


def plan_program(lines, machine, stream, corner_tol: float = CORNER_TOL,
                 tolerance: float = 0.0, smoother: str = "adaptive", sink=None, observer=None,
                 timeloss=None, program_dir=None, subroutine_path=(),
                 block_delete=False) -> dict:
    """Parse ``lines`` ((number, text) pairs), plan, write the trajectory CSV to the binary
    ``stream`` (None: figures only) and return the summary dict. ``tolerance`` (mm) is the
    default corner tolerance (G64 P in the program overrides it from its line on; G61 sets
    it to 0); ``smoother`` names the chapter-5 method; ``observer(positions, lines)``, if
    given, sees each written chunk with its source lines; ``sink``, if given, is called with
    each chunk of servo-rate positions (m, n_axes) mm as written to the CSV; ``timeloss``
    (a ``timeloss.TimeLoss``, default a new one) splits the cycle time, reported under
    "time_lost". The lines first go through the macro layer (macro.expand: parameters,
    expressions, O-words; ``program_dir`` and the folders ``subroutine_path`` hold
    ``name.ngc`` subroutine files; ``block_delete`` skips '/' lines). Raises
    gcode.GCodeError."""
    from .gcode import Interpreter
    from .macro import Parameters, expand
    from .output import TrajectoryWriter
    from .band import fit_band
    from .smooth import SMOOTHERS, CornerReport
    from .timeloss import TimeLoss

    if smoother not in SMOOTHERS:
        raise ValueError(f"unknown smoother {smoother!r}; choose one of {', '.join(SMOOTHERS)}")
    interp = Interpreter(machine)
    writer = TrajectoryWriter(stream, machine)
    stats = PlanStats()
    corners = CornerReport()
    tl = timeloss if timeloss is not None else TimeLoss(machine)
    params = Parameters()
    source = expand(lines, params, program_dir, subroutine_path, block_delete)
    items = tl.watch(SMOOTHERS[smoother](fit_band(interp.run(tl.lines(source)), tolerance,
                                                  amax=float(np.min(machine.amax))),
                                         tolerance, corners))
    for pos, line in plan_positions(items, machine, corner_tol, stats):
        written = writer.write(pos, line)
        tl.add(written, line)
        if sink is not None:
            sink(written)
        if observer is not None:
            observer(written, line)
    warnings = []
    if writer.j == 0:   # a program without motion: one row at the start position
        written = writer.write(np.zeros((1, machine.n_axes)), np.zeros(1, np.int64))
        if sink is not None:
            sink(written)
        warnings.append("the program has no motion: the trajectory is one row at the start")
    return writer.summary(
        warnings=warnings,
        stops=stats.stops,
        events=[{"line": e.line, "word": e.word} for e in interp.events],
        exact_corner_tolerance_mm=corner_tol,
        program_path_tolerance_mm=interp.path_tolerance,
        smoother=smoother,
        tolerance_default_mm=tolerance,
        corners_rounded=corners.rounded,
        tolerance_allowed_mm=corners.max_allowed,
        tolerance_used_mm=corners.max_deviation,
        nominal_increments=stats.nominal_increments,
        servo_increments=stats.servo_increments,
        guard_raised=stats.guard_raised,
        window_overflows=stats.window_overflows,
        time_lost=tl.summary(),
    )
