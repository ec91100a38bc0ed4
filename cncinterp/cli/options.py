"""The options the planning commands share (``common_options``, ``SUBROUTINE_PATH``), the
planner's options they keep in the click context (``remember``) and turn into
runner.PlanOptions (``plan_options``), and the machine they choose (``options_machine``)."""

from __future__ import annotations

import os

import click

from ..machine import config
from .exits import Failure, check_signals
from .params import PERCENT, TOLERANCE, LazyChoice, smoother_names
from .policy import SHORT_PROGRAM_BYTES, busy, processes


def options_machine(machine_file, preset_name):
    """The machine, with the command's --param values and --tool-table file (if any)."""
    from ..pipeline.runner import load_machine
    from ..program.tooltable import ToolTableError, with_tool_table

    meta = click.get_current_context().meta
    try:
        machine = load_machine(machine_file or None, None if machine_file else preset_name)
        machine = config.with_parameters(machine, meta.get("params", ()))
        if meta.get("tool_table"):
            machine = with_tool_table(machine, meta["tool_table"])
        return machine
    except (config.MachineError, ToolTableError) as exc:
        raise Failure(f"{exc}") from None


def remember(ctx, param, value):
    """Keep an option for the planner (``plan_options``) in the context."""
    ctx.meta[param.name] = value
    return value


def common_options(output_help):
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
        click.option("--tolerance", default=0.0, show_default=True, type=TOLERANCE,
                     help="Corner tolerance (mm) where the program does not set one with G64 P."),
        click.option("--smoother", default="adaptive", show_default=True,
                     type=LazyChoice(smoother_names),
                     help="How corners use the tolerance (chapter 5)."),
        click.option("-q", "--quiet", is_flag=True, help="No summary on stderr."),
        click.option("--exact", is_flag=True, expose_value=False, callback=remember,
                     help="Plan the exact path even where the program sets G64 P or Q (for "
                          "comparison): no corner is rounded."),
        click.option("--no-jerk", "no_jerk", is_flag=True, expose_value=False,
                     callback=remember,
                     help="Plan without the machine's jmax (for comparison): acceleration "
                          "may step, as on a machine without jerk limits."),
        click.option("--feed-override", default=100.0, show_default=True, type=PERCENT,
                     expose_value=False, callback=remember,
                     help="Feed override (%), as on a control panel: every feed move's F is "
                          "scaled (rapids are not); the axis limits still hold."),
        click.option("--block-delete", is_flag=True, expose_value=False,
                     callback=remember,
                     help="Skip lines that start with '/' (LinuxCNC's block-delete switch; "
                          "without it they run)."),
        click.option("--param", "params", multiple=True, metavar="NAME=VALUE",
                     expose_value=False, callback=remember,
                     help="The value of #<_hal[NAME]> or #<_ini[SECTION]NAME> (program "
                          "units), over the machine file's [parameters]. Repeatable."),
        click.option("--tool-table", "tool_table", metavar="FILE", expose_value=False,
                     callback=remember,
                     help="LinuxCNC tool table (T P X Y Z D ..., mm) for G43 H and G41/G42 "
                          "D; its tools win over the machine file's [tools]."),
        click.option("--processes", type=click.Choice(["auto", "1", "2"]), default="auto",
                     show_default=True, expose_value=False, callback=remember,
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


SUBROUTINE_PATH = click.option(
    "--subroutine-path", "subroutine_path", multiple=True, metavar="DIR",
    help="Folder searched for NAME.ngc when the program calls O<NAME> without defining it "
         "(LinuxCNC's SUBROUTINE_PATH; after the program's own folder). Repeatable, or "
         "DIR1:DIR2.")


def plan_options(program, subroutine_path, tolerance=0.0, smoother="adaptive"):
    """The api.PlanOptions of the command's options: the program's folder (none for stdin),
    the --subroutine-path folders, the planner's options kept by ``remember``."""
    from ..pipeline.runner import PlanOptions

    folder = None if program == "-" else os.path.dirname(os.path.abspath(program))
    dirs = [d for item in subroutine_path for d in item.split(os.pathsep) if d]
    meta = click.get_current_context().meta
    return PlanOptions(tolerance=tolerance, smoother=smoother,
                       exact=meta.get("exact", False),
                       feed_override=meta.get("feed_override", 100.0) / 100.0,
                       block_delete=meta.get("block_delete", False),
                       subroutine_path=tuple(dirs), program_dir=folder,
                       processes=processes(program, meta.get("processes", "auto")),
                       text_thread=not busy(), poll=check_signals,
                       jerk=not meta.get("no_jerk", False))
