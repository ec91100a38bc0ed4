"""The commands that plan a program: ``plan`` (servo-rate positions, or with --time-only the
summary alone) and ``estimate`` (another controller's planner time beside cncinterp's)."""

from __future__ import annotations

import sys

import click

from ..machine import config
from .exits import Failure, main
from .machines import settings_machine
from .options import SUBROUTINE_PATH, common_options, options_machine, plan_options
from .params import TOLERANCE
from .policy import short_program
from .streams import (check_outputs, check_summary_target, motion_display, open_input,
                      parquet_or, produce, program_lines, progress_bar, report_summary)
from .summaries import human_summary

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
@common_options("Trajectory CSV (default: stdout).")
@SUBROUTINE_PATH
@click.option("--time-only", "time_only", is_flag=True, help=_TIME_ONLY_HELP)
def plan(program, output, machine_file, preset_name, summary_file, tolerance, smoother, quiet,
         subroutine_path, time_only):
    """Plan PROGRAM (a G-code file, or - for stdin) into servo-rate positions."""
    from ..pipeline.runner import run_plan

    if time_only:
        if click.get_current_context().get_parameter_source("output").name != "DEFAULT":
            raise Failure("--time-only writes no trajectory: leave out -o")
        output = None
    check_outputs(output, summary_file)
    check_summary_target(output, summary_file)
    machine = options_machine(machine_file, preset_name)
    stream, name, size = open_input(program)
    short_program(stream, size)
    try:
        with progress_bar(size, quiet, "planning") as progress:
            summary = produce(output, lambda out: parquet_or(
                output, out, lambda out: run_plan(
                    program_lines(stream, name, progress), machine, out,
                    plan_options(program, subroutine_path, tolerance, smoother),
                    time_only=time_only, progress=motion_display(progress))), name,
                summary_file)
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    report_summary(summary, name, None if quiet else human_summary(summary))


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
@click.option("--tolerance", default=0.0, show_default=True, type=TOLERANCE,
              help="Corner tolerance (mm) where the program sets no G64 P: cncinterp's, and "
                   "LinuxCNC's G64 P.")
@click.option("--planner-blocks", type=click.IntRange(min=0), default=None,
              help="grbl's planner buffer (BLOCK_BUFFER_SIZE; 0: unlimited). Default: the "
                   "machine file's controller.grbl.planner_blocks, else 16.")
@click.option("-q", "--quiet", is_flag=True, help="No text on stderr.")
@SUBROUTINE_PATH
def estimate(program, like, settings_file, machine_file, preset_name, summary_file, tolerance,
             planner_blocks, quiet, subroutine_path):
    """The time the LIKE controller's planner takes on PROGRAM, beside cncinterp's plan on
    the same limits, with the difference split as the summary splits time."""
    from ..analysis.peers.blocks import Unsupported
    from ..analysis.peers.estimate import describe
    from ..analysis.peers.estimate import estimate as run_estimate

    check_outputs(summary_file)
    if settings_file and machine_file:
        raise Failure("give --machine or --settings, not both")
    machine = settings_machine(settings_file, like) if settings_file else \
        options_machine(machine_file, preset_name)
    stream, name, size = open_input(program)
    short_program(stream, size)
    try:
        summary = produce(None, lambda _: run_estimate(
            program_lines(stream, name, None), machine, like, planner_blocks=planner_blocks,
            **plan_options(program, subroutine_path, tolerance).keywords()),
            name, summary_file)
    except Unsupported as exc:
        raise Failure(f"{name}:{exc.line}: {like}: {exc.message}") from None
    finally:
        if stream is not sys.stdin.buffer:
            stream.close()
    report_summary(summary["plan"], name, None if quiet else "\n".join(describe(summary)))
