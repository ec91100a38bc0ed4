"""Command line: ``cncinterp plan part.nc -o traj.csv``.

The only module that knows about paths, '-', stderr and exit codes: data goes to stdout or the
output file, every human message to stderr, and a bad program ends with one line
``FILE:LINE: message`` and exit code 2, leaving no output file behind. Exit codes: 0 done,
2 bad input or an output that cannot be written (one line on stderr), 130 interrupted
(SIGINT), 143 terminated (SIGTERM); an interrupted run leaves no output file behind either.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import sys

#: One BLAS thread: numpy's (and scipy's) OpenBLAS otherwise starts a thread per core when
#: imported, 40 ms of CPU and more of wall time on 2 cores, for matrices far too small to
#: share out. A value the user sets is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import click  # noqa: E402  (after the BLAS setting: numpy is imported below)

from . import config  # noqa: E402


class _Failure(click.ClickException):
    exit_code = 2

    def show(self, file=None):
        click.echo(self.message, err=True)


class _Internal(click.ClickException):
    """A failure of cncinterp itself, not of its input (exit code 1)."""

    exit_code = 1

    def show(self, file=None):
        click.echo(self.message, err=True)


class _Terminated(BaseException):
    """SIGTERM, raised where the program is so that output files are cleaned up as on
    SIGINT."""


#: Signals received. The handler only notes them: an exception raised in it could land in a
#: C callback (numba compiling a kernel calls back into Python), which drops it and leaves
#: the compiler half torn down. The line reader and the output's writes raise it instead.
_signalled: list = []


#: Seconds a noted signal may wait for the next check (a chunk's work) before the process
#: ends at once (``_end_now``): the main thread can be where no check comes for longer
#: (importing numba and loading its kernels, a long compiled call).
SIGNAL_GRACE_S = 0.5
#: Whether a noted signal may end the process at once (while _Cli.main runs the command).
_end_armed: list = []


def _on_signal(signum, frame):
    _signalled.append(signum)
    if _end_armed and len(_signalled) == 1:
        import threading
        timer = threading.Timer(SIGNAL_GRACE_S, _end_now, (signum,))
        timer.daemon = True
        timer.start()


def _end_now(signum):
    """End the process with the signal's exit code if the signal noted SIGNAL_GRACE_S ago
    has not ended it yet: its temporary output files removed (the targets stay as they
    were), a forked front's child killed with it (PR_SET_PDEATHSIG)."""
    if not _end_armed:
        return
    from .output.atomic import exit_now

    exit_now(143 if signum == signal.SIGTERM else 130)


class _Interruptible:
    """A binary output stream whose writes first raise a signal noted by ``_on_signal``."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, data):
        _check_signals()
        return self._stream.write(data)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _check_signals():
    """Raise what a received SIGTERM (``_Terminated``) or SIGINT (KeyboardInterrupt) means."""
    if _signalled:
        raise _Terminated() if _signalled[0] == signal.SIGTERM else KeyboardInterrupt()


class _Cli(click.Group):
    """The command group; turns signals into the shell's exit codes (130, 143)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        _signalled.clear()
        _end_armed.append(True)
        previous = signal.signal(signal.SIGTERM, _on_signal)
        previous_int = signal.getsignal(signal.SIGINT)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, _on_signal)
        try:
            rc = super().main(args, prog_name, complete_var, False, **extra)
        except click.ClickException as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except (click.Abort, KeyboardInterrupt):
            sys.exit(130)
        except _Terminated:
            sys.exit(143)
        finally:
            _end_armed.clear()
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
        sys.exit(rc if isinstance(rc, int) else 0)


class _LazyChoice(click.Choice):
    """A ``click.Choice`` whose names come from ``load()`` when first needed, so that the
    module defining them (smooth.py, the simulator's scipy) is imported only by the commands
    that parse the option, not by ``cncinterp --help`` or ``plan``."""

    def __init__(self, load, case_sensitive=True):
        self._load, self._choices = load, None
        self.case_sensitive = case_sensitive

    @property
    def choices(self):
        if self._choices is None:
            self._choices = tuple(self._load())
        return self._choices

    @choices.setter
    def choices(self, value):
        self._choices = tuple(value)


class _LazyHelpOption(click.Option):
    """A ``click.Option`` whose help text is ``lazy_help()``, built when help is shown."""

    def __init__(self, *args, lazy_help=None, **kwargs):
        self._lazy_help = lazy_help
        super().__init__(*args, **kwargs)

    @property
    def help(self):
        return self._lazy_help() if self._lazy_help is not None else self._help

    @help.setter
    def help(self, value):
        self._help = value


def _smoother_names():
    from .smooth import SMOOTHERS
    return list(SMOOTHERS)


class _Number(click.ParamType):
    """A finite number for which ``accept(v)`` holds, else one line naming the option and
    ``expected`` (e.g. "a finite number >= 0 (mm)")."""

    def __init__(self, name, accept, expected):
        self.name, self.accept, self.expected = name, accept, expected

    def convert(self, value, param, ctx):
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = math.nan
        if not math.isfinite(v) or not self.accept(v):
            raise _Failure(f"--{param.name.replace('_', '-')}: expected {self.expected}, got "
                           f"{value!r}")
        return v


#: --tolerance: mm, >= 0; --feed-override: percent in (0, 1000].
_TOLERANCE = _Number("MM", lambda v: v >= 0, "a finite number >= 0 (mm)")
_PERCENT = _Number("PERCENT", lambda v: 0 < v <= 1000, "a percentage in (0, 1000]")


def _check_outputs(*paths):
    """Refuse, before any work, an output path that cannot be written: one line each."""
    for path in paths:
        if path is None or path == "-":
            continue
        if os.path.isdir(path):
            raise _Failure(f"{path}: is a directory")
        if os.path.exists(path):
            if os.path.isfile(path) and not os.access(path, os.W_OK):
                raise _Failure(f"{path}: permission denied")
            if not os.path.isfile(path):
                continue                     # a device or a pipe: written in place
        parent = os.path.dirname(os.path.realpath(path)) or "."
        if not os.path.isdir(parent):
            raise _Failure(f"{path}: no such directory {os.path.dirname(path)!r}")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise _Failure(f"{path}: permission denied (directory {parent!r})")


def _machine(machine_file, preset_name):
    """The machine, with the command's --param values and --tool-table file (if any)."""
    from .runner import load_machine
    from .tooltable import ToolTableError, with_tool_table

    meta = click.get_current_context().meta
    try:
        machine = load_machine(machine_file or None, None if machine_file else preset_name)
        machine = config.with_parameters(machine, meta.get("params", ()))
        if meta.get("tool_table"):
            machine = with_tool_table(machine, meta["tool_table"])
        return machine
    except (config.MachineError, ToolTableError) as exc:
        raise _Failure(f"{exc}") from None


def _lines(stream, name, progress):
    from .interpreter import read_lines

    for number, text in read_lines(stream, name):
        _check_signals()
        if progress is not None:
            progress.update(len(text) + 1)
        yield number, text


def _progress(size, quiet, label):
    """A progress bar on stderr over ``size`` bytes of input when stderr is a terminal (and
    not ``quiet``); otherwise a context that gives None."""
    from contextlib import nullcontext

    if size and sys.stderr.isatty() and not quiet:
        return click.progressbar(length=size, label=label, file=sys.stderr,
                                 item_show_func=_motion_shown)
    return nullcontext()


def _motion_shown(seconds):
    """The text after the bar: the motion time planned so far, once plan tells it."""
    return None if seconds is None else f"{seconds:.1f} s of motion"


def _motion_display(bar):
    """plan_program's ``progress`` for the bar ``bar`` (None: no callback): the motion time
    planned so far shown after the bar, at most 5 times a second, so that the display moves
    inside a long move too, where no input is read."""
    if bar is None:
        return None
    import time
    shown = [0.0]

    def show(seconds):
        now = time.monotonic()
        if now - shown[0] >= 0.2:
            shown[0] = now
            bar.current_item = seconds
            bar.render_progress()
    return show


def _counted(lines, progress):
    """The byte lines of ``lines``, their lengths added to ``progress``."""
    for line in lines:
        progress.update(len(line))
        yield line


def _open_input(path):
    if path == "-":
        return sys.stdin.buffer, "<stdin>", None
    if path.lower().endswith((".parquet", ".pq")) and os.path.isfile(path):
        return _open_parquet(path), path, None
    if os.path.isdir(path):
        raise _Failure(f"{path}: is a directory, not a program")
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise _Failure(f"{path}: {exc.strerror}") from None
    return f, path, os.fstat(f.fileno()).st_size


def _open_parquet(path):
    """A Parquet trajectory as the lines of its CSV (output.parquet.ParquetLines)."""
    from .output import TrajectoryFormatError
    from .output.parquet import ParquetLines, ParquetMissing

    try:
        return ParquetLines(path)
    except ParquetMissing as exc:
        raise _Failure(f"{path}: {exc}") from None
    except TrajectoryFormatError as exc:
        raise _Failure(f"{path}:{exc.line}: {exc.message}") from None
    except Exception as exc:                 # pyarrow's errors on a file that is not Parquet
        raise _Failure(f"{path}: not a Parquet trajectory ({exc})") from None


def _parquet_or(output, out, work):
    """``work(out)``, or for a .parquet ``output`` ``work`` on a ParquetSink over ``out``,
    closed (its footer written) before the file is put in place."""
    from .output.parquet import ParquetMissing, ParquetSink, is_parquet_name

    if not is_parquet_name(output):
        return work(out)
    try:
        sink = ParquetSink(out)
    except ParquetMissing as exc:
        raise _Failure(f"{output}: {exc}") from None
    result = work(sink)
    sink.close()
    return result


def _human_summary(s: dict) -> str:
    rows = [f"cycle time    {s['cycle_time_s']:.6f} s  ({s['samples']} samples at "
            f"{1.0 / s['servo_period_s']:.0f} Hz)",
            f"path length   {s['path_length_mm']:.4f} mm",
            "max |v|       " + "  ".join(
                f"{a} {v:.3f} {config.axis_unit(a)}/s "
                f"({100 * s['velocity_fraction_of_limit'][a]:.2f} %)"
                for a, v in s["max_velocity_mm_s"].items()),
            "max |a|       " + "  ".join(
                f"{a} {v:.1f} {config.axis_unit(a)}/s^2 "
                f"({100 * s['acceleration_fraction_of_limit'][a]:.2f} %)"
                for a, v in s["max_acceleration_mm_s2"].items())]
    if "max_jerk_mm_s3" in s:
        rows.append("max |j|       " + "  ".join(
            f"{a} {v:.4g} {config.axis_unit(a)}/s^3" + (
                f" ({100 * f:.2f} %)" if (f := s["jerk_fraction_of_limit"][a]) is not None
                else " (no limit)")
            for a, v in s["max_jerk_mm_s3"].items()) + ("" if s.get("jerk_limited", True)
                                                         else "  (planned with --no-jerk)"))
    rows.append(f"stops         {s['stops']}")
    if s["corners_rounded"]:
        rows.append(f"corners       {s['corners_rounded']} rounded ({s['smoother']}), tolerance "
                    f"used {1000 * s['tolerance_used_mm']:.1f} um of "
                    f"{1000 * s['tolerance_allowed_mm']:.1f} um")
    if s.get("band_vertices_moved"):
        dev = s["path_deviation_mm"]
        rows.append(f"band          {s['band_vertices_moved']} vertices moved (at most "
                    f"{1000 * s['band_max_deviation_mm']:.1f} um); path within "
                    f"{1000 * dev['used']:.1f} um of {1000 * dev['allowed']:.1f} um")
    if "time_lost" in s:
        from .timeloss import describe
        rows += describe(s["time_lost"])
    if "outside_motion" in s:
        from .machine_times import describe as describe_outside
        rows += describe_outside(s["outside_motion"])
    return "\n".join(rows)


@click.group(cls=_Cli, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cncinterp")
def main():
    """cncinterp: time-optimal, limit-exact servo trajectories from G-code."""


def _remember(ctx, param, value):
    """Keep an option for the planner (``_plan_options``) in the context."""
    ctx.meta[param.name] = value
    return value


#: Programs up to this size (bytes) start with the kernels run as Python (jit.python_first).
SHORT_PROGRAM_BYTES = 4096


def _common_options(output_help):
    """Options shared by ``plan`` and ``simulate``."""
    options = [
        click.option("-o", "--output", default="-",
                     help=output_help),
        click.option("--machine", "machine_file",
                     help="Machine TOML file (servo period, axis limits, [plant]); see README."),
        click.option("--preset", "preset_name", default=config.DEFAULT_PRESET,
                     show_default=True, type=click.Choice(sorted(config.PRESETS)),
                     help="Built-in machine when no --machine is given."),
        click.option("--summary", "summary_file",
                     help="Write the summary figures as JSON (- for stdout, when -o is a "
                          "file)."),
        click.option("--tolerance", default=0.0, show_default=True, type=_TOLERANCE,
                     help="Corner tolerance (mm) where the program does not set one with G64 P."),
        click.option("--smoother", default="adaptive", show_default=True,
                     type=_LazyChoice(_smoother_names),
                     help="How corners use the tolerance (chapter 5)."),
        click.option("-q", "--quiet", is_flag=True, help="No summary on stderr."),
        click.option("--exact", is_flag=True, expose_value=False, callback=_remember,
                     help="Plan the exact path even where the program sets G64 P or Q (for "
                          "comparison): no corner is rounded."),
        click.option("--no-jerk", "no_jerk", is_flag=True, expose_value=False,
                     callback=_remember,
                     help="Plan without the machine's jmax (for comparison): acceleration "
                          "may step, as on a machine without jerk limits."),
        click.option("--feed-override", default=100.0, show_default=True, type=_PERCENT,
                     expose_value=False, callback=_remember,
                     help="Feed override (%), as on a control panel: every feed move's F is "
                          "scaled (rapids are not); the axis limits still hold."),
        click.option("--block-delete", is_flag=True, expose_value=False,
                     callback=_remember,
                     help="Skip lines that start with '/' (LinuxCNC's block-delete switch; "
                          "without it they run)."),
        click.option("--param", "params", multiple=True, metavar="NAME=VALUE",
                     expose_value=False, callback=_remember,
                     help="The value of #<_hal[NAME]> or #<_ini[SECTION]NAME> (program "
                          "units), over the machine file's [parameters]. Repeatable."),
        click.option("--tool-table", "tool_table", metavar="FILE", expose_value=False,
                     callback=_remember,
                     help="LinuxCNC tool table (T P X Y Z D ..., mm) for G43 H and G41/G42 "
                          "D; its tools win over the machine file's [tools]."),
        click.option("--processes", type=click.Choice(["auto", "1", "2"]), default="auto",
                     show_default=True, expose_value=False, callback=_remember,
                     help="Plan in two processes (the interpreter, smoother and nominal "
                          "interpolator in one, the rest in the other: the same output, on "
                          "two cores) or one. auto: two for a program over "
                          f"{SHORT_PROGRAM_BYTES} bytes (a file, or stdin with that much "
                          "waiting) where two CPUs are ours and one besides ours is idle."),
    ]

    def decorate(f):
        for option in reversed(options):
            f = option(f)
        return f
    return decorate


_SUBROUTINE_PATH = click.option(
    "--subroutine-path", "subroutine_path", multiple=True, metavar="DIR",
    help="Folder searched for NAME.ngc when the program calls O<NAME> without defining it "
         "(LinuxCNC's SUBROUTINE_PATH; after the program's own folder). Repeatable, or "
         "DIR1:DIR2.")


def _plan_options(program, subroutine_path, tolerance=0.0, smoother="adaptive"):
    """The api.PlanOptions of the command's options: the program's folder (none for stdin),
    the --subroutine-path folders, the planner's options kept by ``_remember``."""
    from .runner import PlanOptions

    folder = None if program == "-" else os.path.dirname(os.path.abspath(program))
    dirs = [d for item in subroutine_path for d in item.split(os.pathsep) if d]
    meta = click.get_current_context().meta
    return PlanOptions(tolerance=tolerance, smoother=smoother,
                       exact=meta.get("exact", False),
                       feed_override=meta.get("feed_override", 100.0) / 100.0,
                       block_delete=meta.get("block_delete", False),
                       subroutine_path=tuple(dirs), program_dir=folder,
                       processes=_processes(program, meta.get("processes", "auto")),
                       text_thread=not _busy(), poll=_check_signals,
                       jerk=not meta.get("no_jerk", False))


def _processes(program, choice) -> int:
    """How many processes plan ``program`` (--processes ``choice``): auto gives two for a
    program over SHORT_PROGRAM_BYTES (a file's size; for stdin, the bytes waiting when plan
    began: _short_program) on Linux where two CPUs are ours and another is free, else one."""
    if not sys.platform.startswith("linux"):
        if choice == "2":
            raise _Failure("--processes 2 needs Linux (fork, memfd, SEQPACKET sockets)")
        return 1
    if choice != "auto":
        return int(choice)
    if program == "-":
        size = click.get_current_context().meta.get("stdin_bytes")
    else:
        size = os.path.getsize(program) if os.path.isfile(program) else None
    if size is None or size <= SHORT_PROGRAM_BYTES:
        return 1
    from .output.rows import usable_cpus

    return 2 if usable_cpus() >= 2 and not _busy() else 1


def _busy() -> bool:
    """Whether other tasks keep every CPU of ours but one busy when plan starts: a second
    process, or the CSV text's thread, would then only add CPU time."""
    from .output.rows import usable_cpus

    return _others_running() >= usable_cpus() - 1


def _others_running() -> int:
    """Tasks running or runnable on this machine now besides this one (/proc/loadavg's
    fourth field, which counts this process): where they keep the other CPUs busy, a second
    process would only add the hand-over's CPU time."""
    try:
        with open("/proc/loadavg") as f:
            return int(f.read().split()[3].split("/")[0]) - 1
    except (OSError, IndexError, ValueError):
        return 0


#: --time-only's help: what it prints and how each figure relates to the full plan's.
_TIME_ONLY_HELP = (
    "Print (and with --summary write) plan's summary without producing the servo samples or "
    "writing a trajectory (no -o): faster. Cycle time, samples, stops and the stage figures "
    "are the full plan's exactly. Peak velocity, acceleration and path speed are the "
    "servo-rate knots', bounds of the samples' (which average them over a servo period): "
    "within 0.1 % at 25 kHz, at 1 kHz up to a few % (velocity) or 2x (acceleration) above. "
    "The path length is within 0.2 %, the time split within 0.1 % of the cycle time plus 10 "
    "servo periods.")


@main.command()
@click.argument("program")
@_common_options("Trajectory CSV (default: stdout).")
@_SUBROUTINE_PATH
@click.option("--time-only", "time_only", is_flag=True, help=_TIME_ONLY_HELP)
def plan(program, output, machine_file, preset_name, summary_file, tolerance, smoother, quiet,
         subroutine_path, time_only):
    """Plan PROGRAM (a G-code file, or - for stdin) into servo-rate positions."""
    from .runner import run_plan

    if time_only:
        if click.get_current_context().get_parameter_source("output").name != "DEFAULT":
            raise _Failure("--time-only writes no trajectory: leave out -o")
        output = None
    _check_outputs(output, summary_file)
    _check_summary_target(output, summary_file)
    machine = _machine(machine_file, preset_name)
    stream, name, size = _open_input(program)
    _short_program(stream, size)
    try:
        with _progress(size, quiet, "planning") as progress:
            summary = _produce(output, lambda out: _parquet_or(
                output, out, lambda out: run_plan(
                    _lines(stream, name, progress), machine, out,
                    _plan_options(program, subroutine_path, tolerance, smoother),
                    time_only=time_only, progress=_motion_display(progress))), name,
                summary_file)
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    _report(summary, name, None if quiet else _human_summary(summary))


def _short_program(stream, size):
    """Let a program of ``size`` bytes run its kernels as Python first (jit.python_first): a
    short one then plans without numba's start-up. For stdin (``size`` None) the bytes
    already waiting stand for the size: up to SHORT_PROGRAM_BYTES + 1 of them are peeked (a
    CAM pipeline's long program is then planned compiled, in two processes)."""
    if size is None and hasattr(stream, "peek"):
        size = len(stream.peek(SHORT_PROGRAM_BYTES + 1))
        click.get_current_context().meta["stdin_bytes"] = size
    if size is None or size <= SHORT_PROGRAM_BYTES:
        from .jit import python_first
        python_first()


def _check_summary_target(output, summary_file):
    if summary_file == "-" and output == "-":
        raise _Failure("--summary -: stdout already carries the output; give -o FILE")


def _produce(output, work, name, summary_file=None):
    """Run ``work(binary stream)`` onto stdout, atomically the file ``output``, or nothing
    (``output`` None: ``work(None)``), and write
    the summary it returns to ``summary_file`` (a file, - for stdout, or None) before the
    output file is put in place, so that either both land or neither. Bad input becomes one
    ``NAME:LINE: message`` line and exit code 2, an OS error one ``PATH: reason`` line."""
    from .front_process import FrontProcessError
    from .output import TrajectoryFormatError, atomic_output
    from .words import GCodeError

    target = output
    try:
        if output is None or output == "-":
            result = work(None if output is None else _Interruptible(sys.stdout.buffer))
            if output:
                sys.stdout.buffer.flush()
            target = summary_file
            _write_summary(result, summary_file)
            return result
        with atomic_output(output) as out:
            result = work(_Interruptible(out))
            target = summary_file
            _write_summary(result, summary_file)
            target = output
        return result
    except (GCodeError, TrajectoryFormatError) as exc:
        raise _Failure(f"{name}:{exc.line}: {exc.message}") from None
    except FrontProcessError as exc:
        raise _Internal(f"{name}: {str(exc).splitlines()[0]}") from None
    except BrokenPipeError:
        sys.stderr.close()
        sys.exit(0)
    except OSError as exc:
        where = exc.filename if exc.filename and target in (None, "-") else target
        raise _Failure(f"{where}: {exc.strerror or exc}") from None


def _run_and_report(output, work, name, summary_file, stream, quiet, describe):
    """``_produce`` the output, close the input ``stream`` and report the summary (its text
    from ``describe(summary)`` unless ``quiet``)."""
    try:
        summary = _produce(output, work, name, summary_file)
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    _report(summary, name, None if quiet else describe(summary))


def _write_summary(summary, summary_file):
    from .output import atomic_output

    if not summary_file:
        return
    text = (json.dumps(summary, indent=2) + "\n").encode()
    if summary_file == "-":
        sys.stdout.buffer.write(text)
        sys.stdout.buffer.flush()
        return
    with atomic_output(summary_file) as f:
        f.write(text)


def _report(summary, name, text):
    """The human summary on stderr, after one ``NAME: warning: ...`` line per warning."""
    for warning in summary.get("warnings", []):
        click.echo(f"{name}: warning: {warning}", err=True)
    if text:
        click.echo(text, err=True)


def _controller_names():
    from .simulate import CONTROLLERS
    return list(CONTROLLERS)


class _Controller(_LazyChoice):
    """A controller name from the simulator's table (imported when the option is parsed or
    its help shown); an unknown one is one line listing the valid ones (exit code 2)."""

    def __init__(self):
        super().__init__(_controller_names)

    def convert(self, value, param, ctx):
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            raise _Failure(f"unknown controller {value!r}; choose one of "
                           f"{', '.join(self.choices)}") from None


def _controller_help():
    return "Controller: " + ", ".join(_controller_names()) + "."


@main.command()
@click.argument("input_file", metavar="INPUT")
@click.option("--controller", "controller_name", required=True, type=_Controller(),
              cls=_LazyHelpOption, lazy_help=_controller_help)
@click.option("--settle", type=click.FloatRange(min=0), default=None,
              help="Seconds simulated after the reference ends (default 10 / bandwidth).")
@_common_options("Errors CSV (default: stdout).")
@_SUBROUTINE_PATH
def simulate(input_file, controller_name, settle, output, machine_file, preset_name,
             summary_file, tolerance, smoother, quiet, subroutine_path):
    """Run INPUT through the table and a servo controller; write the errors per servo tick.

    INPUT is a G-code program (planned first, with plan's options), a trajectory CSV written
    by plan (recognised by its header), or - for stdin."""
    from itertools import chain

    from .output import ErrorsWriter, coarsest_resolution, is_trajectory_header, read_trajectory
    from .runner import controller_and_plant, run_plan, simulation_summary
    from .simulate import Simulator

    _check_outputs(output, summary_file)
    _check_summary_target(output, summary_file)
    machine = _machine(machine_file, preset_name)
    stream, name, size = _open_input(input_file)
    first = stream.readline()
    info, rows, machine, warnings = _file_machine(first, stream, name, machine, machine_file)
    try:
        plant, controller = controller_and_plant(machine, controller_name)
    except config.MachineError as exc:
        raise _Failure(f"{exc}") from None
    _python_while_cold(is_trajectory_header(first))

    def work(out):
        sim = Simulator(plant, controller, ErrorsWriter(out, machine.servo_period), settle)
        plan_summary = None
        with _progress(size, quiet, "simulating") as progress:
            if is_trajectory_header(first):
                counted = rows if progress is None else _counted(rows, progress)
                for _, xy in read_trajectory(counted, first, machine.servo_period,
                                             coarsest_resolution(info or machine)):
                    sim.push(xy)
            else:
                lines = _lines(chain([first], stream), name, progress)
                plan_summary = run_plan(
                    lines, machine, None,
                    _plan_options(input_file, subroutine_path, tolerance, smoother),
                    sink=sim.push)
            summary = sim.finish()
        return simulation_summary(summary, plan_summary, warnings)

    _run_and_report(output, work, name, summary_file, stream, quiet, _simulation_summary)


def _python_while_cold(trajectory):
    """Where numba's cache lacks a kernel of the simulation (or, for a G-code input, of the
    planner), run the kernels as Python first (jit.python_first): compiling them all would
    take far longer than a short simulation does as Python. Warm, they run compiled."""
    from .jit import python_first

    if not trajectory:
        from . import planner  # noqa: F401  (its kernels count too)
    python_first(cold_only=True)


def _file_machine(first, stream, name, machine, machine_file):
    """For a trajectory CSV (``first`` its header) with a ``#`` line: its ``TrajectoryInfo``,
    its rows, ``machine`` at the file's servo period, and a warning when ``--machine``
    disagrees with the file. Otherwise (None, ``stream``, ``machine``, [])."""
    from .output import TrajectoryFormatError, is_trajectory_header, read_metadata

    if not is_trajectory_header(first):
        return None, stream, machine, []
    try:
        info, rows = read_metadata(stream)
    except TrajectoryFormatError as exc:
        raise _Failure(f"{name}:{exc.line}: {exc.message}") from None
    if info is None:                 # an older file: the machine's values
        return None, rows, machine, []
    differs = info.disagreements(machine)
    warnings = [f"the file was planned for {', '.join(differs)} (--machine); simulating at "
                f"the file's servo period"] if machine_file and differs else []
    return info, rows, dataclasses.replace(machine, servo_period=info.servo_period), warnings


def _simulation_summary(s: dict) -> str:
    i, u = s["peak_current_a"], s["peak_voltage_v"]
    flexible = [f"{a} {f['resonance_hz']:g} Hz, damping {f['damping']:g}, load share "
                f"{f['load_share']:g}" for a, f in s.get("flexible_axes", {}).items()]
    return "\n".join([
        f"controller    {s['controller']} ({s['controller_description']}), bandwidth "
        f"{s['bandwidth_rad_s']:g} rad/s",
        f"samples       {s['samples']} ({s['duration_s']:.6f} s, {s['settle_s']:.4f} s of "
        f"settling after the reference)",
        f"contour error max {1000 * s['max_contour_error_mm']:.3f} um, rms "
        f"{1000 * s['rms_contour_error_mm']:.3f} um",
        "axis error    max " + "  ".join(f"{a} {1000 * v:.3f} um"
                                         for a, v in s["max_axis_error_mm"].items()) +
        f"  tangential {1000 * s['max_tangential_error_mm']:.3f} um",
        "peak current  " + "  ".join(f"{a} {v:.3f} A of {s['current_limit_a'][a]:g}"
                                     for a, v in i.items()),
        "peak voltage  " + "  ".join(f"{a} {v:.2f} V of {s['voltage_limit_v'][a]:g}"
                                     for a, v in u.items()),
        f"saturated     {s['saturated_samples']} samples (" + ", ".join(
            f"{a} {v}" for a, v in s["saturated_samples_per_axis"].items()) + ")"] +
        ["flexible      " + "  ".join(flexible) + " (errors at the tool)"] * bool(flexible))


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True))
@click.option("-o", "--output", required=True,
              help="Image file (PNG, SVG or PDF by its extension).")
@click.option("--label", "labels", multiple=True,
              help="Legend label of each file in order (default: the file names).")
@click.option("--machine", "machine_file",
              help="Machine TOML file whose limits are drawn on a trajectory plot.")
@click.option("--preset", "preset_name", default=config.DEFAULT_PRESET, show_default=True,
              type=click.Choice(sorted(config.PRESETS)),
              help="Built-in machine when no --machine is given.")
def plot(files, output, labels, machine_file, preset_name):
    """Plot trajectory CSVs (path, v and a per axis with the limits) or errors CSVs
    (magnified errors on the path, contour error against time; several are overlaid)."""
    from .output import atomic_output
    from .plot import PlotError, plot_files

    _check_outputs(output)
    machine = _machine(machine_file, preset_name)
    suffix = output.rsplit(".", 1)[-1] if "." in output else "png"
    source = f"--machine {machine_file}" if machine_file else f"preset {preset_name}"
    try:
        with atomic_output(output) as out:
            warnings = plot_files(list(files), out, machine, list(labels),
                                  image_format=suffix, limits_source=source)
    except PlotError as exc:
        raise _Failure(str(exc)) from None
    except OSError as exc:
        raise _Failure(f"{exc.filename or output}: {exc.strerror or exc}") from None
    for warning in warnings:
        click.echo(warning, err=True)



def _report_kind(output):
    """"png" or "html" by the output's extension (- is HTML on stdout)."""
    low = output.lower()
    if low.endswith(".png"):
        return "png"
    if output == "-" or low.endswith((".html", ".htm")):
        return "html"
    raise _Failure(f"{output}: a report is written as .html (one page) or .png (one figure)")


@main.command()
@click.argument("program")
@click.option("--controller", "controller_name", default=None, type=_Controller(),
              cls=_LazyHelpOption, lazy_help=lambda: "Also simulate with this controller and "
              "show the contour error. " + _controller_help())
@click.option("--like", type=click.Choice(["grbl", "linuxcnc", "klipper"]), default=None,
              help="Also show that controller's time beside cncinterp's (as estimate).")
@_common_options("Report file: .html, one self-contained page (- for stdout), or .png.")
@_SUBROUTINE_PATH
def report(program, controller_name, like, output, machine_file, preset_name, summary_file,
           tolerance, smoother, quiet, subroutine_path):
    """Report on PROGRAM: the cycle time and where it goes, the path coloured by speed over
    the programmed feed, the lines that lose the most time and, with --controller, the
    contour error."""
    from .report import collect, write_html, write_png

    _check_outputs(output, summary_file)
    _check_summary_target(output, summary_file)
    kind = _report_kind(output)
    machine = _machine(machine_file, preset_name)
    controller = plant = None
    if controller_name:
        from .runner import controller_and_plant
        try:
            plant, controller = controller_and_plant(machine, controller_name)
        except config.MachineError as exc:
            raise _Failure(f"{exc}") from None
    stream, name, size = _open_input(program)
    options = {"program": name, "machine": machine_file or f"preset {preset_name}",
               "tolerance": f"{tolerance:g} mm", "smoother": smoother,
               "controller": controller_name or "none"}

    def work(out):
        with _progress(size, quiet, "reporting") as progress:
            keywords = _plan_options(program, subroutine_path, tolerance, smoother).keywords()
            data = collect(_lines(stream, name, progress), machine, options,
                           controller=controller, plant=plant, like=like, **keywords)
        (write_png if kind == "png" else write_html)(data, out)
        extra = {} if data.simulation is None else {"simulation": data.simulation}
        return {**data.summary, **extra,
                **({} if data.estimate is None else {"estimate": data.estimate})}

    from .peers.blocks import Unsupported
    try:
        _run_and_report(output, work, name, summary_file, stream, quiet, _human_summary)
    except Unsupported as exc:
        raise _Failure(f"{name}:{exc.line}: {like}: {exc.message}") from None


@main.command()
@click.argument("program")
@click.option("--like", required=True, type=click.Choice(["grbl", "linuxcnc", "klipper"]),
              help="The controller whose planner's time is estimated.")
@click.option("--settings", "settings_file", metavar="FILE",
              help="The controller's own settings (grbl's $$ dump, a LinuxCNC INI, Klipper's "
                   "printer.cfg, as machine import reads them): the limits and the "
                   "controller's settings, instead of --machine.")
@click.option("--machine", "machine_file",
              help="Machine TOML file (limits, [times], [controller.<name>]).")
@click.option("--preset", "preset_name", default=config.DEFAULT_PRESET, show_default=True,
              type=click.Choice(sorted(config.PRESETS)),
              help="Built-in machine when neither --machine nor --settings is given.")
@click.option("--summary", "summary_file", help="Write the figures as JSON (- for stdout).")
@click.option("--tolerance", default=0.0, show_default=True, type=_TOLERANCE,
              help="Corner tolerance (mm) where the program sets no G64 P: cncinterp's, and "
                   "LinuxCNC's G64 P.")
@click.option("--planner-blocks", type=click.IntRange(min=0), default=None,
              help="grbl's planner buffer (BLOCK_BUFFER_SIZE; 0: unlimited). Default: the "
                   "machine file's controller.grbl.planner_blocks, else 16.")
@click.option("-q", "--quiet", is_flag=True, help="No text on stderr.")
@_SUBROUTINE_PATH
def estimate(program, like, settings_file, machine_file, preset_name, summary_file, tolerance,
             planner_blocks, quiet, subroutine_path):
    """The time the LIKE controller's planner takes on PROGRAM, beside cncinterp's plan on
    the same limits, with the difference split as the summary splits time."""
    from .peers.blocks import Unsupported
    from .peers.estimate import describe
    from .peers.estimate import estimate as run_estimate

    _check_outputs(summary_file)
    if settings_file and machine_file:
        raise _Failure("give --machine or --settings, not both")
    machine = _settings_machine(settings_file, like) if settings_file else \
        _machine(machine_file, preset_name)
    stream, name, size = _open_input(program)
    _short_program(stream, size)
    try:
        summary = _produce(None, lambda _: run_estimate(
            _lines(stream, name, None), machine, like, planner_blocks=planner_blocks,
            **_plan_options(program, subroutine_path, tolerance).keywords()),
            name, summary_file)
    except Unsupported as exc:
        raise _Failure(f"{name}:{exc.line}: {like}: {exc.message}") from None
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    _report(summary["plan"], name, None if quiet else "\n".join(describe(summary)))


def _settings_machine(path, fmt):
    """The machine a controller's settings file describes (machine import's reading)."""
    import tomllib

    from .machine_import import SettingsError, import_machine

    try:
        return config.machine_from_dict(tomllib.loads(import_machine(path, fmt)), str(path))
    except (SettingsError, config.MachineError) as exc:
        raise _Failure(str(exc)) from None


@main.group()
def machine():
    """Machine files: ``machine import`` reads one from a controller's settings."""


@machine.command("import")
@click.argument("settings_file", metavar="FILE")
@click.option("--from", "fmt", required=True, type=click.Choice(["grbl", "linuxcnc", "klipper"]),
              help="FILE's format: grbl's $$ dump, a LinuxCNC INI, Klipper's printer.cfg.")
@click.option("-o", "--output", default="-", show_default=True,
              help="Machine TOML file to write (- for stdout).")
def machine_import(settings_file, fmt, output):
    """Write a machine file from a controller's own settings FILE, each value commented with
    the setting it came from (or the default it took)."""
    from .machine_import import SettingsError, import_machine

    _check_outputs(output)
    try:
        text = import_machine(settings_file, fmt)
    except SettingsError as exc:
        raise _Failure(str(exc)) from None
    _write_text(output, text)


def _write_text(output, text):
    """``text`` to stdout (-) or atomically to the file ``output``; an OS error one line."""
    from .output import atomic_output

    try:
        if output == "-":
            click.echo(text, nl=False)
            return
        with atomic_output(output) as f:
            f.write(text.encode())
    except OSError as exc:
        raise _Failure(f"{output}: {exc.strerror or exc}") from None


@main.command()
def presets():
    """List the built-in machines (--preset NAME) and their limits."""
    click.echo(config.preset_table())


def run():
    """The console script: ``main``, then ``os._exit`` with its exit code once stdout and
    stderr are flushed (and, after a command that ran its kernels as Python because numba's
    cache was cold, the background warm-up of warm.py started). Python's own shutdown frees numba's and LLVM's tables object by
    object, some 0.1 s of every command; every file cncinterp writes is closed (and put in
    place) before ``main`` returns, so nothing is lost by skipping it."""
    try:
        main()
        code = 0
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
        code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):      # a closed pipe (| head) or a closed stream
            pass
    jit = sys.modules.get("cncinterp.jit")
    if code == 0 and jit is not None and jit.ran_cold():
        from .warm import spawn
        spawn()                            # numba's cache filled in the background
    os._exit(code)


if __name__ == "__main__":
    run()
