"""cncinterp: time-optimal, limit-exact servo trajectories from G-code (mm, s).

    import cncinterp
    r = cncinterp.plan("samples/corner.nc")      # t (s), position (mm), velocity (mm/s), ...
    print(r.summary["cycle_time_s"], r.velocity.max(axis=0))

The names below are imported when first used (``__getattr__``), so ``import cncinterp`` costs
what it did when this file was empty; api.py documents them.
"""

#: Public name -> the module (under cncinterp) that defines it.
_HOMES = {
    "plan": "api", "plan_blocks": "api", "simulate_blocks": "api",
    "load_machine": "runner", "PlanOptions": "runner", "run_plan": "runner",
    "PlanBlocks": "api",
    "Trajectory": "api", "TrajectoryBlock": "api", "Simulation": "api",
    "SimulationBlock": "api",
    "Machine": "config", "MachineError": "config", "PRESETS": "config",
    "DEFAULT_PRESET": "config",
    "GCodeError": "words",
    "TrajectoryFormatError": "output",
}

__all__ = [*sorted(_HOMES), "simulate"]


def __getattr__(name):
    from importlib import import_module

    if name == "simulate":
        # the package cncinterp.simulate, which, called, is api.simulate: importing the
        # package binds this name to it, whatever was put here before
        return import_module(".simulate", __name__)
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'cncinterp' has no attribute {name!r}")
    value = getattr(import_module(f".{home}", __name__), name)
    globals()[name] = value                  # found once
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
