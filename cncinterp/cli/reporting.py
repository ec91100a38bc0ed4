"""The commands that draw: ``report`` (an HTML page or a PNG on a program's plan) and
``plot`` (trajectory or errors CSVs)."""

from __future__ import annotations

import click

from ..machine import config
from .exits import Failure, main
from .options import SUBROUTINE_PATH, common_options, options_machine, plan_options
from .params import Controller, LazyHelpOption, controller_help
from .streams import (check_outputs, check_summary_target, open_input, program_lines,
                      progress_bar, run_and_report)
from .summaries import human_summary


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
    from ..output import atomic_output
    from ..analysis.plot import PlotError, plot_files

    check_outputs(output)
    machine = options_machine(machine_file, preset_name)
    suffix = output.rsplit(".", 1)[-1] if "." in output else "png"
    source = f"--machine {machine_file}" if machine_file else f"preset {preset_name}"
    try:
        with atomic_output(output) as out:
            warnings = plot_files(list(files), out, machine, list(labels),
                                  image_format=suffix, limits_source=source)
    except PlotError as exc:
        raise Failure(str(exc)) from None
    except OSError as exc:
        raise Failure(f"{exc.filename or output}: {exc.strerror or exc}") from None
    for warning in warnings:
        click.echo(warning, err=True)



def _report_kind(output):
    """"png" or "html" by the output's extension (- is HTML on stdout)."""
    low = output.lower()
    if low.endswith(".png"):
        return "png"
    if output == "-" or low.endswith((".html", ".htm")):
        return "html"
    raise Failure(f"{output}: a report is written as .html (one page) or .png (one figure)")


@main.command()
@click.argument("program")
@click.option("--controller", "controller_name", default=None, type=Controller(),
              cls=LazyHelpOption, lazy_help=lambda: "Also simulate with this controller and "
              "show the contour error. " + controller_help())
@click.option("--like", type=click.Choice(["grbl", "linuxcnc", "klipper"]), default=None,
              help="Also show that controller's time beside cncinterp's (as estimate).")
@common_options("Report file: .html, one self-contained page (- for stdout), or .png.")
@SUBROUTINE_PATH
def report(program, controller_name, like, output, machine_file, preset_name, summary_file,
           tolerance, smoother, quiet, subroutine_path):
    """Report on PROGRAM: the cycle time and where it goes, the path coloured by speed over
    the programmed feed, the lines that lose the most time and, with --controller, the
    contour error."""
    from ..analysis.report import collect, write_html, write_png

    check_outputs(output, summary_file)
    check_summary_target(output, summary_file)
    kind = _report_kind(output)
    machine = options_machine(machine_file, preset_name)
    controller = plant = None
    if controller_name:
        from ..pipeline.runner import controller_and_plant
        try:
            plant, controller = controller_and_plant(machine, controller_name)
        except config.MachineError as exc:
            raise Failure(f"{exc}") from None
    stream, name, size = open_input(program)
    options = {"program": name, "machine": machine_file or f"preset {preset_name}",
               "tolerance": f"{tolerance:g} mm", "smoother": smoother,
               "controller": controller_name or "none"}

    def work(out):
        with progress_bar(size, quiet, "reporting") as progress:
            keywords = plan_options(program, subroutine_path, tolerance, smoother).keywords()
            data = collect(program_lines(stream, name, progress), machine, options,
                           controller=controller, plant=plant, like=like, **keywords)
        (write_png if kind == "png" else write_html)(data, out)
        extra = {} if data.simulation is None else {"simulation": data.simulation}
        return {**data.summary, **extra,
                **({} if data.estimate is None else {"estimate": data.estimate})}

    from ..analysis.peers.blocks import Unsupported
    try:
        run_and_report(output, work, name, summary_file, stream, quiet, human_summary)
    except Unsupported as exc:
        raise Failure(f"{name}:{exc.line}: {like}: {exc.message}") from None
