"""Command line: ``cncinterp plan part.nc -o traj.csv``.

The only module that knows about paths, '-', stderr and exit codes: data goes to stdout or the
output file, every human message to stderr, and a bad program ends with one line
``FILE:LINE: message`` and exit code 2, leaving no output file behind.
"""

from __future__ import annotations

import json
import sys

import click

from . import config
from .smooth import SMOOTHERS


class _Failure(click.ClickException):
    exit_code = 2

    def show(self, file=None):
        click.echo(self.message, err=True)


def _machine(machine_file, preset_name):
    try:
        if machine_file:
            return config.load_machine(machine_file)
        return config.preset(preset_name)
    except config.MachineError as exc:
        raise _Failure(f"{exc}") from None


def _lines(stream, name, progress):
    from .gcode import read_lines

    for number, text in read_lines(stream, name):
        if progress is not None:
            progress.update(len(text) + 1)
        yield number, text


def _open_input(path):
    if path == "-":
        return sys.stdin.buffer, "<stdin>", None
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise _Failure(f"{path}: {exc.strerror}") from None
    import os
    return f, path, os.fstat(f.fileno()).st_size


def _human_summary(s: dict) -> str:
    rows = [f"cycle time    {s['cycle_time_s']:.6f} s  ({s['samples']} samples at "
            f"{1.0 / s['servo_period_s']:.0f} Hz)",
            f"path length   {s['path_length_mm']:.4f} mm",
            "max |v|       " + "  ".join(
                f"{a} {v:.3f} mm/s ({100 * s['velocity_fraction_of_limit'][a]:.2f} %)"
                for a, v in s["max_velocity_mm_s"].items()),
            "max |a|       " + "  ".join(
                f"{a} {v:.1f} mm/s^2 ({100 * s['acceleration_fraction_of_limit'][a]:.2f} %)"
                for a, v in s["max_acceleration_mm_s2"].items()),
            f"stops         {s['stops']}"]
    if s["corners_rounded"]:
        rows.append(f"corners       {s['corners_rounded']} rounded ({s['smoother']}), tolerance "
                    f"used {1000 * s['tolerance_used_mm']:.1f} um of "
                    f"{1000 * s['tolerance_allowed_mm']:.1f} um")
    return "\n".join(rows)


@click.group()
@click.version_option(package_name="cncinterp")
def main():
    """cncinterp: time-optimal, limit-exact servo trajectories from G-code."""


@main.command()
@click.argument("program", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-o", "--output", default="-", type=click.Path(dir_okay=False, allow_dash=True),
              help="Trajectory CSV (default: stdout).")
@click.option("--machine", "machine_file", type=click.Path(dir_okay=False),
              help="Machine TOML file (servo period, axis limits); see README.")
@click.option("--preset", "preset_name", default=config.DEFAULT_PRESET, show_default=True,
              type=click.Choice(sorted(config.PRESETS)),
              help="Built-in machine when no --machine is given.")
@click.option("--summary", "summary_file", type=click.Path(dir_okay=False),
              help="Write the summary figures as JSON.")
@click.option("--tolerance", default=0.0, show_default=True, type=click.FloatRange(min=0),
              help="Corner tolerance (mm) where the program does not set one with G64 P.")
@click.option("--smoother", default="adaptive", show_default=True,
              type=click.Choice(list(SMOOTHERS)), help="How corners use the tolerance (chapter 5).")
@click.option("-q", "--quiet", is_flag=True, help="No summary on stderr.")
def plan(program, output, machine_file, preset_name, summary_file, tolerance, smoother, quiet):
    """Plan PROGRAM (a G-code file, or - for stdin) into servo-rate positions."""
    from .gcode import GCodeError
    from .output import atomic_output
    from .planner import plan_program

    machine = _machine(machine_file, preset_name)
    stream, name, size = _open_input(program)
    progress = None
    if size and sys.stderr.isatty() and not quiet:
        progress = click.progressbar(length=size, label="planning", file=sys.stderr)
        progress.__enter__()
    try:
        lines = _lines(stream, name, progress)
        if output == "-":
            out = sys.stdout.buffer
            summary = plan_program(lines, machine, out, tolerance=tolerance,
                                   smoother=smoother)
            out.flush()
        else:
            with atomic_output(output) as out:
                summary = plan_program(lines, machine, out, tolerance=tolerance,
                                       smoother=smoother)
    except GCodeError as exc:
        raise _Failure(f"{name}:{exc.line}: {exc.message}") from None
    except BrokenPipeError:
        sys.stderr.close()
        sys.exit(0)
    finally:
        if progress is not None:
            progress.__exit__(None, None, None)
        if stream is not sys.stdin.buffer:
            stream.close()
    if summary_file:
        with atomic_output(summary_file) as f:
            f.write(json.dumps(summary, indent=2).encode())
    if not quiet:
        click.echo(_human_summary(summary), err=True)


if __name__ == "__main__":
    main()
