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
from ..timing.interpolate import CORNER_TOL
from ..timing.jerk import PAD
from .stages import PlanStats, ServoStages, servo_ticks


def plan_program(lines, machine, stream, corner_tol: float = CORNER_TOL,
                 tolerance: float = 0.0, smoother: str = "adaptive", sink=None, observer=None,
                 timeloss=None, program_dir=None, subroutine_path=(),
                 block_delete=False, exact=False, feed_override=1.0,
                 time_only=False, processes: int = 1, poll=None,
                 text_thread: bool = True, progress=None, jerk: bool = True) -> dict:
    """Parse ``lines`` ((number, text) pairs), plan, write the trajectory CSV to the binary
    ``stream`` (None: figures only) and return the summary dict. ``tolerance`` (mm) applies
    where the program sets none (G64 P wins, G61 is 0); ``smoother`` names the chapter-5
    method; ``sink(positions)`` and ``observer(positions, lines)`` see each written chunk (mm;
    the sink also the one row of a program without motion);
    ``timeloss`` (default a new ``timeloss.TimeLoss``) splits the cycle time ("time_lost").
    The lines first go through ``macro.expand`` (``name.ngc`` subroutines in ``program_dir``
    and ``subroutine_path``; ``block_delete`` skips '/' lines); ``exact`` ignores G64 P/Q,
    ``feed_override`` scales the feeds. ``processes=2`` runs the Front in a second process
    (front_process.py, Linux: the same output, on two cores). ``poll()`` is called
    between chunks (each of at most some CHUNK increments, also inside a long move), in
    the front's process too: the CLI raises a signal noted there; ``progress(seconds)``
    then gets the motion time planned so far (s).  ``text_thread``: the CSV
    text is formatted and written by a thread of its own where it can be (output.rows.
    RowStream; the CLI turns it off on a busy machine). ``jerk`` False plans without the
    axes' jmax (--no-jerk). Raises gcode.GCodeError."""
    if time_only and (stream, sink, observer) != (None, None, None):
        raise ValueError("a time-only plan writes no samples: stream, sink and observer are None")
    chunks = plan_chunks(lines, machine, stream, corner_tol, tolerance, smoother, timeloss,
                         program_dir, subroutine_path, block_delete, exact, feed_override,
                         time_only, processes, poll, text_thread, progress, jerk)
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


def plan_chunks(lines, machine, stream, corner_tol: float = CORNER_TOL,
                tolerance: float = 0.0, smoother: str = "adaptive", timeloss=None,
                program_dir=None, subroutine_path=(), block_delete=False, exact=False,
                feed_override=1.0, time_only=False, processes: int = 1, poll=None,
                text_thread: bool = True, progress=None, jerk: bool = True):
    """``plan_program`` as a generator: yields ``(written, line, moving)`` after each chunk
    is written (``written`` (m, d) mm as the CSV has them, ``line`` (m,), ``moving`` False
    only for the one row of a program without motion) and returns the summary dict
    (``StopIteration.value``). Closing it early stops the plan: the front's process ends and
    the rows not yet written are dropped. The keywords are plan_program's."""
    from ..output import TrajectoryWriter
    from ..path.smooth import SMOOTHERS
    from ..timing.timeloss import TimeLoss

    if smoother not in SMOOTHERS:
        raise ValueError(f"unknown smoother {smoother!r}; choose one of {', '.join(SMOOTHERS)}")
    writer = TrajectoryWriter(stream, machine, threaded=text_thread)
    envelope, stats = Envelope.of(machine), PlanStats()
    tl = timeloss if timeloss is not None else TimeLoss(machine)
    options = {"tolerance": tolerance, "smoother": smoother, "corner_tol": corner_tol,
               "program_dir": program_dir, "subroutine_path": subroutine_path,
               "block_delete": block_delete, "exact": exact, "feed_override": feed_override,
               "jerk": jerk}
    shape = jerk_shape(machine, options)
    writer.padding = 0 if shape is None else PAD
    if processes > 1:
        from .front_process import ForkedFront
        front = ForkedFront(lines, machine, tl, options, poll)
    else:
        front = Front(lines, machine, tl, options)
    try:
        try:
            knots_only = time_only and shape is None   # jerk.JerkFilter needs the ticks
            if knots_only:
                _time_only(front.outputs(), machine, stats, writer, tl, envelope, poll, progress)
            for pos, line in () if knots_only else servo_ticks(front.outputs(), machine, stats,
                                                            envelope, shape):
                if poll is not None:
                    poll()
                if progress is not None:
                    progress(writer.j * machine.servo_period)
                if writer.j == 0 and writer.padding:      # rest ticks before the start
                    yield _pad(writer, pos[0], line[0])
                written = writer.write(pos, line)
                tl.add(written, line)
                yield written, line, True
            if writer.padding and writer.j:                # and after the end
                yield _pad(writer, written[-1], line[-1])
        finally:
            front.close()
        if not writer.j:
            yield _no_motion(writer, machine), np.zeros(1, np.int64), False
            warnings = list(machine.notes) + [NO_MOTION]
        else:
            warnings = list(machine.notes)
    except BaseException:
        writer.close(abandon=True)          # the rows not written yet are dropped
        raise
    writer.close()
    rep = front.reports()
    return writer.summary(
        warnings=warnings, stops=stats.stops, events=rep["events"],
        exact_corner_tolerance_mm=corner_tol, program_path_tolerance_mm=rep["path_tolerance"],
        smoother=smoother, tolerance_default_mm=tolerance,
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
