"""Running a plan or a simulation: the steps ``cncinterp``'s commands and its Python API
(api.py) share, so that both load a machine, take the options and run the planner one way.

    machine = load_machine("mill.toml")         # or load_machine(preset="router1k")
    summary = run_plan(lines, machine, stream, PlanOptions(tolerance=0.02))

Units: mm and s (the tolerance in mm); the summary dict is ``cncinterp plan --summary``'s.
Kept apart from api.py, whose result dataclasses the commands do not need to build.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..machine import config
from ..machine.config import Machine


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


@dataclass(frozen=True)
class PlanOptions:
    """How a program is planned (``cncinterp plan``'s options).

    tolerance        corner tolerance (mm) where the program sets none with G64 P
    smoother         how corners use the tolerance (smooth.SMOOTHERS' names)
    exact            ignore G64 P/Q: no corner is rounded
    feed_override    scale of every feed move's F (1.0 = 100 %; rapids keep their speed)
    block_delete     skip lines that start with '/'
    subroutine_path  folders searched for NAME.ngc after ``program_dir``
    program_dir      the program's own folder (None for stdin or lines)
    processes        1, or 2 to plan in two processes (Linux; the same output)
    text_thread      format the CSV text in a thread of its own where that helps
    poll             called between chunks, in both processes (the CLI raises signals there)
    jerk             plan within the axes' jmax (False: --no-jerk, for comparison)
    """

    tolerance: float = 0.0
    smoother: str = "adaptive"
    exact: bool = False
    feed_override: float = 1.0
    block_delete: bool = False
    subroutine_path: tuple = ()
    program_dir: str | None = None
    processes: int = 1
    text_thread: bool = True
    poll: object = None
    jerk: bool = True

    def keywords(self) -> dict:
        """The keywords of planner.plan_program and planner.plan_chunks."""
        return {"tolerance": self.tolerance, "smoother": self.smoother, "exact": self.exact,
                "feed_override": self.feed_override, "block_delete": self.block_delete,
                "subroutine_path": list(self.subroutine_path),
                "program_dir": self.program_dir, "processes": self.processes,
                "text_thread": self.text_thread, "poll": self.poll, "jerk": self.jerk}


def run_plan(lines, machine: Machine, stream, options: PlanOptions, *, sink=None,
             time_only: bool = False, progress=None) -> dict:
    """Plan ``lines`` ((number, text) pairs) on ``machine``: the trajectory CSV to the binary
    ``stream`` (None: none; an output.parquet.ParquetSink: Parquet), ``sink(positions mm)``
    called with each chunk, ``progress(seconds)`` with the motion time planned so far (s);
    returns the summary dict. ``cncinterp plan`` and ``simulate`` plan through this. Raises
    GCodeError."""
    from .planner import plan_program

    return plan_program(lines, machine, stream, sink=sink, time_only=time_only,
                        progress=progress, **options.keywords())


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
