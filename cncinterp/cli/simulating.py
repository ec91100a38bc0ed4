"""The ``simulate`` command: a G-code program or a trajectory CSV through the table and a
servo controller, the errors per servo tick written."""

from __future__ import annotations

import dataclasses

import click

from ..machine import config
from .exits import Failure, main
from .options import SUBROUTINE_PATH, common_options, options_machine, plan_options
from .params import Controller, LazyHelpOption, controller_help
from .streams import (check_outputs, check_summary_target, counted_lines, open_input,
                      program_lines, progress_bar, run_and_report)
from .summaries import human_simulation_summary


@main.command()
@click.argument("input_file", metavar="INPUT")
@click.option("--controller", "controller_name", required=True, type=Controller(),
              cls=LazyHelpOption, lazy_help=controller_help)
@click.option("--settle", type=click.FloatRange(min=0), default=None,
              help="Seconds simulated after the reference ends (default 10 / bandwidth).")
@common_options("Errors CSV (default: stdout).")
@SUBROUTINE_PATH
def simulate(input_file, controller_name, settle, output, machine_file, preset_name,
             summary_file, tolerance, smoother, quiet, subroutine_path):
    """Run INPUT through the table and a servo controller; write the errors per servo tick.

    INPUT is a G-code program (planned first, with plan's options), a trajectory CSV written
    by plan (recognised by its header), or - for stdin."""
    from itertools import chain

    from ..output import ErrorsWriter, coarsest_resolution, is_trajectory_header, read_trajectory
    from ..pipeline.runner import controller_and_plant, run_plan, simulation_summary
    from ..servo import Simulator

    check_outputs(output, summary_file)
    check_summary_target(output, summary_file)
    machine = options_machine(machine_file, preset_name)
    stream, name, size = open_input(input_file)
    first = stream.readline()
    info, rows, machine, warnings = _file_machine(first, stream, name, machine, machine_file)
    try:
        plant, controller = controller_and_plant(machine, controller_name)
    except config.MachineError as exc:
        raise Failure(f"{exc}") from None
    _python_while_cold(is_trajectory_header(first))

    def work(out):
        sim = Simulator(plant, controller, ErrorsWriter(out, machine.servo_period), settle)
        plan_summary = None
        with progress_bar(size, quiet, "simulating") as progress:
            if is_trajectory_header(first):
                counted = rows if progress is None else counted_lines(rows, progress)
                for _, xy in read_trajectory(counted, first, machine.servo_period,
                                             coarsest_resolution(info or machine)):
                    sim.push(xy)
            else:
                lines = program_lines(chain([first], stream), name, progress)
                plan_summary = run_plan(
                    lines, machine, None,
                    plan_options(input_file, subroutine_path, tolerance, smoother),
                    sink=sim.push)
            summary = sim.finish()
        return simulation_summary(summary, plan_summary, warnings)

    run_and_report(output, work, name, summary_file, stream, quiet, human_simulation_summary)


def _python_while_cold(trajectory):
    """Where numba's cache lacks a kernel of the simulation (or, for a G-code input, of the
    planner), run the kernels as Python first (jit.python_first): compiling them all would
    take far longer than a short simulation does as Python. Warm, they run compiled."""
    from ..jit import python_first

    if not trajectory:
        from ..pipeline import planner  # noqa: F401  (its kernels count too)
    python_first(cold_only=True)


def _file_machine(first, stream, name, machine, machine_file):
    """For a trajectory CSV (``first`` its header) with a ``#`` line: its ``TrajectoryInfo``,
    its rows, ``machine`` at the file's servo period, and a warning when ``--machine``
    disagrees with the file. Otherwise (None, ``stream``, ``machine``, [])."""
    from ..output import TrajectoryFormatError, is_trajectory_header, read_metadata

    if not is_trajectory_header(first):
        return None, stream, machine, []
    try:
        info, rows = read_metadata(stream)
    except TrajectoryFormatError as exc:
        raise Failure(f"{name}:{exc.line}: {exc.message}") from None
    if info is None:                 # an older file: the machine's values
        return None, rows, machine, []
    differs = info.disagreements(machine)
    warnings = [f"the file was planned for {', '.join(differs)} (--machine); simulating at "
                f"the file's servo period"] if machine_file and differs else []
    return info, rows, dataclasses.replace(machine, servo_period=info.servo_period), warnings
