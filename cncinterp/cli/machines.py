"""Machines from a controller's own settings (``machine import``, estimate's --settings) and
the built-in ones (``presets``)."""

from __future__ import annotations

import click

from ..machine import config
from .exits import Failure, main
from .streams import check_outputs, write_text


def settings_machine(path, fmt):
    """The machine a controller's settings file describes (machine import's reading)."""
    import tomllib

    from ..machine.settings import SettingsError, import_machine

    try:
        return config.machine_from_dict(tomllib.loads(import_machine(path, fmt)), str(path))
    except (SettingsError, config.MachineError) as exc:
        raise Failure(str(exc)) from None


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
    from ..machine.settings import SettingsError, import_machine

    check_outputs(output)
    try:
        text = import_machine(settings_file, fmt)
    except SettingsError as exc:
        raise Failure(str(exc)) from None
    write_text(output, text)


@main.command()
def presets():
    """List the built-in machines (--preset NAME) and their limits."""
    click.echo(config.preset_table())
