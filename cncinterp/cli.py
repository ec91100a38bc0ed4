"""Command line: ``cncinterp plan part.nc -o traj.csv``.

The only module that knows about paths, '-', stderr and exit codes: data goes to stdout or the
output file, every human message to stderr, and a bad program ends with one line
``FILE:LINE: message`` and exit code 2, leaving no output file behind.
"""

from __future__ import annotations

import json
import sys

import click
import numpy as np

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


def _common_options(output_help):
    """Options shared by ``plan`` and ``simulate``."""
    options = [
        click.option("-o", "--output", default="-",
                     type=click.Path(dir_okay=False, allow_dash=True), help=output_help),
        click.option("--machine", "machine_file", type=click.Path(dir_okay=False),
                     help="Machine TOML file (servo period, axis limits, [plant]); see README."),
        click.option("--preset", "preset_name", default=config.DEFAULT_PRESET,
                     show_default=True, type=click.Choice(sorted(config.PRESETS)),
                     help="Built-in machine when no --machine is given."),
        click.option("--summary", "summary_file", type=click.Path(dir_okay=False),
                     help="Write the summary figures as JSON."),
        click.option("--tolerance", default=0.0, show_default=True,
                     type=click.FloatRange(min=0),
                     help="Corner tolerance (mm) where the program does not set one with G64 P."),
        click.option("--smoother", default="adaptive", show_default=True,
                     type=click.Choice(list(SMOOTHERS)),
                     help="How corners use the tolerance (chapter 5)."),
        click.option("-q", "--quiet", is_flag=True, help="No summary on stderr."),
    ]

    def decorate(f):
        for option in reversed(options):
            f = option(f)
        return f
    return decorate


@main.command()
@click.argument("program", type=click.Path(dir_okay=False, allow_dash=True))
@_common_options("Trajectory CSV (default: stdout).")
def plan(program, output, machine_file, preset_name, summary_file, tolerance, smoother, quiet):
    """Plan PROGRAM (a G-code file, or - for stdin) into servo-rate positions."""
    from .planner import plan_program

    machine = _machine(machine_file, preset_name)
    stream, name, size = _open_input(program)
    progress = None
    if size and sys.stderr.isatty() and not quiet:
        progress = click.progressbar(length=size, label="planning", file=sys.stderr)
        progress.__enter__()
    try:
        summary = _produce(output, lambda out: plan_program(
            _lines(stream, name, progress), machine, out, tolerance=tolerance,
            smoother=smoother), name)
    finally:
        if progress is not None:
            progress.__exit__(None, None, None)
        if stream is not sys.stdin.buffer:
            stream.close()
    _report(summary, summary_file, None if quiet else _human_summary(summary))


def _produce(output, work, name):
    """Run ``work(binary stream)`` onto stdout or, atomically, the file ``output``; bad input
    becomes one ``NAME:LINE: message`` line and exit code 2."""
    from .gcode import GCodeError
    from .output import TrajectoryFormatError, atomic_output

    try:
        if output == "-":
            result = work(sys.stdout.buffer)
            sys.stdout.buffer.flush()
            return result
        with atomic_output(output) as out:
            return work(out)
    except (GCodeError, TrajectoryFormatError) as exc:
        raise _Failure(f"{name}:{exc.line}: {exc.message}") from None
    except BrokenPipeError:
        sys.stderr.close()
        sys.exit(0)


def _report(summary, summary_file, text):
    from .output import atomic_output

    if summary_file:
        with atomic_output(summary_file) as f:
            f.write(json.dumps(summary, indent=2).encode())
    if text:
        click.echo(text, err=True)


class _Controller(click.Choice):
    """A controller name from the simulator's table; an unknown one is one line listing the
    valid ones (exit code 2)."""

    def __init__(self):
        from .simulate import CONTROLLERS
        super().__init__(list(CONTROLLERS))

    def convert(self, value, param, ctx):
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            raise _Failure(f"unknown controller {value!r}; choose one of "
                           f"{', '.join(self.choices)}") from None


def _controller_help():
    from .simulate import CONTROLLERS
    return "Controller: " + ", ".join(CONTROLLERS) + "."


@main.command()
@click.argument("input_file", metavar="INPUT", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--controller", "controller_name", required=True, type=_Controller(),
              help=_controller_help())
@click.option("--settle", type=click.FloatRange(min=0), default=None,
              help="Seconds simulated after the reference ends (default 10 / bandwidth).")
@_common_options("Errors CSV (default: stdout).")
def simulate(input_file, controller_name, settle, output, machine_file, preset_name,
             summary_file, tolerance, smoother, quiet):
    """Run INPUT through the table and a servo controller; write the errors per servo tick.

    INPUT is a G-code program (planned first, with plan's options), a trajectory CSV written
    by plan (recognised by its header), or - for stdin."""
    from itertools import chain

    from .output import (ErrorsWriter, coarsest_resolution, is_trajectory_header,
                         read_trajectory)
    from .planner import plan_program
    from .simulate import Simulator, get_controller, load_plant

    machine = _machine(machine_file, preset_name)
    try:
        plant = load_plant(machine)
        controller = get_controller(controller_name)
    except config.MachineError as exc:
        raise _Failure(f"{exc}") from None
    stream, name, _ = _open_input(input_file)
    first = stream.readline()

    def work(out):
        sim = Simulator(plant, controller, ErrorsWriter(out, machine.servo_period), settle)
        plan_summary = None
        if is_trajectory_header(first):
            for _, xy in read_trajectory(stream, first, machine.servo_period,
                                         coarsest_resolution(machine)):
                sim.push(xy)
        else:
            lines = _lines(chain([first], stream), name, None)
            plan_summary = plan_program(lines, machine, None, tolerance=tolerance,
                                        smoother=smoother, sink=sim.push)
        summary = sim.finish()
        summary["input"] = "trajectory CSV" if plan_summary is None else "G-code"
        summary["simulated_axes"] = ["x", "y"]
        if plan_summary is not None:
            summary["plan"] = plan_summary
        return summary

    try:
        summary = _produce(output, work, name)
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    _report(summary, summary_file, None if quiet else _simulation_summary(summary))


def _simulation_summary(s: dict) -> str:
    i, u = s["peak_current_a"], s["peak_voltage_v"]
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
            f"{a} {v}" for a, v in s["saturated_samples_per_axis"].items()) + ")"])


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Image file (PNG, SVG or PDF by its extension).")
@click.option("--label", "labels", multiple=True,
              help="Legend label of each file in order (default: the file names).")
@click.option("--machine", "machine_file", type=click.Path(dir_okay=False),
              help="Machine TOML file whose limits are drawn on a trajectory plot.")
@click.option("--preset", "preset_name", default=config.DEFAULT_PRESET, show_default=True,
              type=click.Choice(sorted(config.PRESETS)),
              help="Built-in machine when no --machine is given.")
def plot(files, output, labels, machine_file, preset_name):
    """Plot trajectory CSVs (path, v and a per axis with the limits) or errors CSVs
    (magnified errors on the path, contour error against time; several are overlaid)."""
    from .output import atomic_output
    from .plot import PlotError, plot_files

    machine = _machine(machine_file, preset_name)
    suffix = output.rsplit(".", 1)[-1] if "." in output else "png"
    try:
        with atomic_output(output) as out:
            plot_files(list(files), out, machine, list(labels), image_format=suffix)
    except PlotError as exc:
        raise _Failure(str(exc)) from None


if __name__ == "__main__":
    main()
