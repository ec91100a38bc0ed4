"""Running a plan or a simulation: the steps ``cncinterp``'s commands and its Python API
(api.py) share, so that both load a machine, take the options and run the planner one way.

    machine = load_machine("mill.toml")         # or load_machine(preset="router1k")
    summary = run_plan(lines, machine, stream, PlanOptions(tolerance=0.02))

Units: mm and s (the tolerance in mm); the summary dict is ``cncinterp plan --summary``'s.
Kept apart from api.py, whose result dataclasses the commands do not need to build.
"""

from __future__ import annotations

from ..machine import config
from ..machine.config import Machine
from .options import PlanOptions


def load_machine(machine=None, preset: str | None = None) -> Machine:
    """The machine to plan for: ``machine`` a ``Machine`` or the path of a machine TOML file,
    else the built-in ``preset`` named (``cncinterp presets`` lists them), else the default
    preset (config.DEFAULT_PRESET). Raises MachineError (its ``key`` names the key at fault)."""
    if machine is not None and preset is not None:
        raise TypeError("give a machine or a preset, not both")
    if isinstance(machine, Machine):
        return machine
    if machine is not None:
        return config.load_machine(machine)
    return config.preset(config.DEFAULT_PRESET if preset is None else preset)


def run_plan(lines, machine: Machine, stream, options: PlanOptions, *, sink=None,
             time_only: bool = False, progress=None) -> dict:
    """Plan ``lines`` ((number, text) pairs) on ``machine``: the trajectory CSV to the binary
    ``stream`` (None: none; an output.parquet.ParquetSink: Parquet), ``sink(positions mm)``
    called with each chunk, ``progress(seconds)`` with the motion time planned so far (s);
    returns the summary dict. ``cncinterp plan`` and ``simulate`` plan through this. Raises
    GCodeError."""
    from .planner import plan_program

    return plan_program(lines, machine, stream, options, sink=sink, time_only=time_only,
                        progress=progress)


def controller_and_plant(machine: Machine, controller: str):
    """(plant, controller) for simulating on ``machine`` (its ``[plant]`` table, Table 3.2 by
    default) with the controller named ``controller`` (simulate.CONTROLLERS). Raises
    MachineError for the plant, KeyError listing the valid names for the controller."""
    from ..servo import get_controller, load_plant

    return load_plant(machine), get_controller(controller)


def simulation_summary(sim: dict, plan_summary: dict | None, warnings=()) -> dict:
    """The summary of a simulation: the simulator's figures ``sim``, what was simulated, the
    plan's summary for a G-code input (None for a trajectory) and the warnings of both."""
    sim["input"] = "trajectory CSV" if plan_summary is None else "G-code"
    sim["simulated_axes"] = ["x", "y"]
    if plan_summary is not None:
        sim["plan"] = plan_summary
    sim["warnings"] = list(warnings) + (plan_summary or {}).get("warnings", [])
    return sim
