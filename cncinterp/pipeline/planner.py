"""Planning a program: source lines -> the trajectory CSV (or Parquet, or a sink), streamed
chunk by chunk. ``plan_program`` runs the front (front.py: macro layer, interpreter, band,
corners, nominal interpolator; in a second process with front_process.py) and the stages
after it (stages.py: feedrate modulation, time law, servo-rate guard, resampler), writes
each block of ticks (output.TrajectoryWriter) and returns the summary; ``plan_chunks`` is
the same as a generator of the written blocks.

A time-only plan (``plan_program(..., time_only=True)``) runs every stage up to the guard and
replaces the resampler by ``stages.KnotClock`` (the cycle time and sample count exactly); with
jerk limits it computes the ticks (jerk.JerkFilter shapes them) and writes none.
"""

from __future__ import annotations

from contextlib import closing

import numpy as np

from .envelope import Envelope
from .front import Front, jerk_shape
from .options import PlanOptions
from ..timing.jerk import PAD
from .stages import PlanStats, ServoStages, servo_ticks


def plan_program(lines, machine, stream, options: PlanOptions | None = None, *, sink=None,
                 observer=None, timeloss=None, time_only=False, progress=None,
                 **choices) -> dict:
    """Parse ``lines`` ((number, text) pairs), plan, write the trajectory CSV to the binary
    ``stream`` (None: figures only) and return the summary dict. ``options`` (a
    options.PlanOptions; fields of it may also be given by name, ``tolerance=0.02``) say
    how: the tolerance (mm) where the program sets none (G64 P wins, G61 is 0), the
    smoother, the macro layer's folders, the overrides, one or two processes, the CSV
    thread, ``poll()`` (called between chunks, in the front's process too: the CLI raises a
    signal noted there) and the jerk limits. ``sink(positions)`` and ``observer(positions,
    lines)`` see each written chunk (mm; the sink also the one row of a program without
    motion); ``timeloss`` (default a new ``timeloss.TimeLoss``) splits the cycle time
    ("time_lost"); ``progress(seconds)`` gets the motion time planned so far (s);
    ``time_only`` plans the figures without writing a tick. Raises errors.GCodeError."""
    if time_only and (stream, sink, observer) != (None, None, None):
        raise ValueError("a time-only plan writes no samples: stream, sink and observer are None")
    chunks = plan_chunks(lines, machine, stream, options, timeloss=timeloss,
                         time_only=time_only, progress=progress, **choices)
    with closing(chunks):                  # an error of sink or observer stops the plan
        while True:
            try:
                written, line, moving = next(chunks)
            except StopIteration as done:
                return done.value
            if sink is not None:
                sink(written)
            if observer is not None and moving:
                observer(written, line)


def plan_chunks(lines, machine, stream, options: PlanOptions | None = None, *, timeloss=None,
                time_only=False, progress=None, **choices):
    """``plan_program`` as a generator: yields ``(written, line, moving)`` after each chunk
    is written (``written`` (m, d) mm as the CSV has them, ``line`` (m,), ``moving`` False
    only for the one row of a program without motion) and returns the summary dict
    (``StopIteration.value``). Closing it early stops the plan: the front's process ends and
    the rows not yet written are dropped. The arguments are plan_program's."""
    from ..output import TrajectoryWriter
    from ..path.smooth import SMOOTHERS
    from ..timing.timeloss import TimeLoss

    o = (options or PlanOptions()).with_choices(**choices)
    if o.smoother not in SMOOTHERS:
        raise ValueError(f"unknown smoother {o.smoother!r}; choose one of {', '.join(SMOOTHERS)}")
    writer = TrajectoryWriter(stream, machine, threaded=o.text_thread)
    envelope, stats = Envelope.of(machine), PlanStats()
    tl = timeloss if timeloss is not None else TimeLoss(machine)
    shape = jerk_shape(machine, o)
    writer.padding = 0 if shape is None else PAD
    if o.processes > 1:
        from .front_process import ForkedFront
        front = ForkedFront(lines, machine, tl, o, o.poll)
    else:
        front = Front(lines, machine, tl, o)
    run = _Run(machine, writer, stats, tl, envelope, o.poll, progress)
    try:
        try:
            yield from run.ticks(front, shape, time_only and shape is None)
        finally:
            front.close()
        warnings = list(machine.notes)
        if not writer.j:
            yield _no_motion(writer, machine), np.zeros(1, np.int64), False
            warnings.append(NO_MOTION)
    except BaseException:
        writer.close(abandon=True)          # the rows not written yet are dropped
        raise
    writer.close()
    return _summary(writer, machine, front.reports(), stats, tl, o, warnings, time_only, shape)


class _Run:
    """What one plan writes through: the writer, the figures, the polls."""

    def __init__(self, machine, writer, stats, tl, envelope, poll, progress):
        self.machine, self.writer, self.stats, self.tl = machine, writer, stats, tl
        self.envelope, self.poll, self.progress = envelope, poll, progress

    def ticks(self, front, shape, knots_only):
        """Yield ``(written, line, True)`` per chunk of ``front``'s servo ticks (through
        ``shape``, a jerk.JerkShape or None), the jerk limit's rest rows around them; with
        ``knots_only`` plan the figures alone (``_time_only``; jerk.JerkFilter needs the
        ticks, so a jerk-limited time-only plan computes them)."""
        writer, tl = self.writer, self.tl
        if knots_only:
            _time_only(front.outputs(), self.machine, self.stats, writer, tl, self.envelope,
                       self.poll, self.progress)
            return
        written = None
        for pos, line in servo_ticks(front.outputs(), self.machine, self.stats,
                                     self.envelope, shape):
            if self.poll is not None:
                self.poll()
            if self.progress is not None:
                self.progress(writer.j * self.machine.servo_period)
            if writer.j == 0 and writer.padding:      # rest ticks before the start
                yield _pad(writer, pos[0], line[0])
            written = writer.write(pos, line)
            tl.add(written, line)
            yield written, line, True
        if writer.padding and writer.j:                # and after the end
            yield _pad(writer, written[-1], line[-1])


def _summary(writer, machine, rep, stats, tl, o, warnings, time_only, shape) -> dict:
    """The plan's summary dict (``cncinterp plan --summary``) from the writer's figures and
    the front's reports ``rep``."""
    return writer.summary(
        warnings=warnings, stops=stats.stops, events=rep["events"],
        exact_corner_tolerance_mm=o.corner_tol, program_path_tolerance_mm=rep["path_tolerance"],
        smoother=o.smoother, tolerance_default_mm=o.tolerance,
        **_stage_figures(rep["corners"], rep["band"], stats), time_lost=tl.summary(),
        **({"time_only": True} if time_only else {}),
        **({"jerk_limited": shape is not None,
            "jerk_window_s": 0.0 if shape is None else shape.span} if machine.jerk_limited
           else {}),
        **({} if rep["outside_motion"] is None else {"outside_motion": rep["outside_motion"]}))


def _stage_figures(corners, band, stats) -> dict:
    """The summary's figures of the smoother, the band stage and the planner stages."""
    return {"corners_rounded": corners.rounded, "band_vertices_moved": band.moved,
            "band_max_deviation_mm": band.max_deviation,
            "tolerance_allowed_mm": corners.max_allowed,
            "tolerance_used_mm": corners.max_deviation,
            "path_deviation_mm": _path_deviation(band, corners),
            "nominal_increments": stats.nominal_increments,
            "servo_increments": stats.servo_increments, "guard_raised": stats.guard_raised,
            "window_overflows": stats.window_overflows}


def _polled(items, poll):
    """``items``, ``poll()`` called before each."""
    for item in items:
        poll()
        yield item


def _time_only(outputs, machine, stats, writer, tl, envelope=None, poll=None, progress=None):
    """Plan Stage1's ``outputs`` up to the guard with a ``KnotClock`` at the end, feeding
    ``tl`` the knots (and their positions to ``envelope``, an envelope.Envelope), and put the
    clock's figures into ``writer`` (which writes nothing), rounded to its resolution as the
    samples would be; ``poll()`` between chunks, and ``progress(seconds)`` after each with
    the motion time planned so far (s)."""
    servo = ServoStages(machine, stats, time_only=True)
    at = None                                    # the last knot's position (mm)
    for x in outputs if poll is None else _polled(outputs, poll):
        if progress is not None and servo.resampler is not None:
            progress(servo.resampler.planned)
        for spans in servo.push(x):
            tl.add_timed(spans.dx, spans.line, spans.dt, spans.duration)
            if envelope is not None and len(spans.dx):
                at = servo.resampler.start if at is None else at
                knots = at + np.cumsum(spans.dx, axis=0)
                envelope.check(knots, spans.line)
                at = knots[-1]
    clock = servo.resampler
    if clock is None:
        return                                   # no motion: _no_motion writes the row
    q = writer.q
    writer.j = clock.samples
    if writer.max_j is not None:     # --no-jerk on a machine with jmax: a bound, no samples
        writer.max_j = clock.max_a * (2.0 / machine.servo_period)
    writer.start = np.rint(clock.start / q).astype(np.int64) * q
    writer.end = np.rint(clock.end / q).astype(np.int64) * q
    writer.length, writer.max_speed = clock.length, clock.max_speed
    writer.max_v, writer.max_a = clock.max_v.copy(), clock.max_a.copy()


def _pad(writer, at, line):
    """Write ``writer.padding`` rest ticks at ``at`` (mm) on ``line``: the jerk limit's rest
    before the first tick and after the last (jerk.PAD; not in the cycle time)."""
    pos, lines = np.repeat(np.asarray(at, float)[None, :], writer.padding, axis=0), \
        np.full(writer.padding, int(line), np.int64)
    writer.padded += writer.padding
    return writer.write(pos, lines), lines, True


def _path_deviation(band, corners) -> dict:
    """The largest planned distance (mm) from the programmed path, a band move and the blend
    of the corner at the moved vertex added up, and the tolerance in force there."""
    if corners.max_total >= band.max_deviation:
        return {"used": corners.max_total, "allowed": corners.max_total_allowed}
    return {"used": band.max_deviation, "allowed": band.max_allowed}


#: The summary's warning for a program without motion.
NO_MOTION = "the program has no motion: the trajectory is one row at the start"


def _no_motion(writer, machine):
    """For a program without motion, the one row written at the start position (mm)."""
    return writer.write(np.zeros((1, machine.n_axes)), np.zeros(1, np.int64))
