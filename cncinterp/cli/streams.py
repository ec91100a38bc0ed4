"""The commands' input and output: paths, '-' (stdin, stdout), the progress bar on stderr,
and the output files, written atomically with the summary JSON so that either both land or
neither; bad input becomes one ``NAME:LINE: message`` line (exit code 2)."""

from __future__ import annotations

import json
import os
import sys

import click

from .exits import Failure, Internal, Interruptible, check_signals


def check_outputs(*paths):
    """Refuse, before any work, an output path that cannot be written: one line each."""
    for path in paths:
        if path is None or path == "-":
            continue
        if os.path.isdir(path):
            raise Failure(f"{path}: is a directory")
        if os.path.exists(path):
            if os.path.isfile(path) and not os.access(path, os.W_OK):
                raise Failure(f"{path}: permission denied")
            if not os.path.isfile(path):
                continue                     # a device or a pipe: written in place
        parent = os.path.dirname(os.path.realpath(path)) or "."
        if not os.path.isdir(parent):
            raise Failure(f"{path}: no such directory {os.path.dirname(path)!r}")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise Failure(f"{path}: permission denied (directory {parent!r})")


def program_lines(stream, name, progress):
    from ..program.interpreter import read_lines

    for number, text in read_lines(stream, name):
        check_signals()
        if progress is not None:
            progress.update(len(text) + 1)
        yield number, text


def progress_bar(size, quiet, label):
    """A progress bar on stderr over ``size`` bytes of input when stderr is a terminal (and
    not ``quiet``); otherwise a context that gives None."""
    from contextlib import nullcontext

    if size and sys.stderr.isatty() and not quiet:
        return click.progressbar(length=size, label=label, file=sys.stderr,
                                 item_show_func=motion_shown)
    return nullcontext()


def motion_shown(seconds):
    """The text after the bar: the motion time planned so far, once plan tells it."""
    return None if seconds is None else f"{seconds:.1f} s of motion"


def motion_display(bar):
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


def counted_lines(lines, progress):
    """The byte lines of ``lines``, their lengths added to ``progress``."""
    for line in lines:
        progress.update(len(line))
        yield line


def open_input(path):
    if path == "-":
        return sys.stdin.buffer, "<stdin>", None
    if path.lower().endswith((".parquet", ".pq")) and os.path.isfile(path):
        return open_parquet(path), path, None
    if os.path.isdir(path):
        raise Failure(f"{path}: is a directory, not a program")
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise Failure(f"{path}: {exc.strerror}") from None
    return f, path, os.fstat(f.fileno()).st_size


def open_parquet(path):
    """A Parquet trajectory as the lines of its CSV (output.parquet.ParquetLines)."""
    from ..output import TrajectoryFormatError
    from ..output.parquet import ParquetLines, ParquetMissing

    try:
        return ParquetLines(path)
    except ParquetMissing as exc:
        raise Failure(f"{path}: {exc}") from None
    except TrajectoryFormatError as exc:
        raise Failure(f"{path}:{exc.line}: {exc.message}") from None
    except Exception as exc:                 # pyarrow's errors on a file that is not Parquet
        raise Failure(f"{path}: not a Parquet trajectory ({exc})") from None


def parquet_or(output, out, work):
    """``work(out)``, or for a .parquet ``output`` ``work`` on a ParquetSink over ``out``,
    closed (its footer written) before the file is put in place."""
    from ..output.parquet import ParquetMissing, ParquetSink, is_parquet_name

    if not is_parquet_name(output):
        return work(out)
    try:
        sink = ParquetSink(out)
    except ParquetMissing as exc:
        raise Failure(f"{output}: {exc}") from None
    result = work(sink)
    sink.close()
    return result


def check_summary_target(output, summary_file):
    if summary_file == "-" and output == "-":
        raise Failure("--summary -: stdout already carries the output; give -o FILE")


def produce(output, work, name, summary_file=None):
    """Run ``work(binary stream)`` onto stdout, atomically the file ``output``, or nothing
    (``output`` None: ``work(None)``), and write
    the summary it returns to ``summary_file`` (a file, - for stdout, or None) before the
    output file is put in place, so that either both land or neither. Bad input becomes one
    ``NAME:LINE: message`` line and exit code 2, an OS error one ``PATH: reason`` line."""
    from ..pipeline.front_process import FrontProcessError
    from ..stream.errors import GCodeError
    from ..output import TrajectoryFormatError, atomic_output

    target = output
    try:
        if output is None or output == "-":
            result = work(None if output is None else Interruptible(sys.stdout.buffer))
            if output:
                sys.stdout.buffer.flush()
            target = summary_file
            write_summary(result, summary_file)
            return result
        with atomic_output(output) as out:
            result = work(Interruptible(out))
            target = summary_file
            write_summary(result, summary_file)
            target = output
        return result
    except (GCodeError, TrajectoryFormatError) as exc:
        raise Failure(f"{name}:{exc.line}: {exc.message}") from None
    except FrontProcessError as exc:
        raise Internal(f"{name}: {str(exc).splitlines()[0]}") from None
    except BrokenPipeError:
        sys.stderr.close()
        sys.exit(0)
    except OSError as exc:
        where = exc.filename if exc.filename and target in (None, "-") else target
        raise Failure(f"{where}: {exc.strerror or exc}") from None


def run_and_report(output, work, name, summary_file, stream, quiet, describe):
    """``produce`` the output, close the input ``stream`` and report the summary (its text
    from ``describe(summary)`` unless ``quiet``)."""
    try:
        summary = produce(output, work, name, summary_file)
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    report_summary(summary, name, None if quiet else describe(summary))


def write_summary(summary, summary_file):
    from ..output import atomic_output

    if not summary_file:
        return
    text = (json.dumps(summary, indent=2) + "\n").encode()
    if summary_file == "-":
        sys.stdout.buffer.write(text)
        sys.stdout.buffer.flush()
        return
    with atomic_output(summary_file) as f:
        f.write(text)


def report_summary(summary, name, text):
    """The human summary on stderr, after one ``NAME: warning: ...`` line per warning."""
    for warning in summary.get("warnings", []):
        click.echo(f"{name}: warning: {warning}", err=True)
    if text:
        click.echo(text, err=True)


def write_text(output, text):
    """``text`` to stdout (-) or atomically to the file ``output``; an OS error one line."""
    from ..output import atomic_output

    try:
        if output == "-":
            click.echo(text, nl=False)
            return
        with atomic_output(output) as f:
            f.write(text.encode())
    except OSError as exc:
        raise Failure(f"{output}: {exc.strerror or exc}") from None
