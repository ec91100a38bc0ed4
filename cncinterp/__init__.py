"""cncinterp: time-optimal, limit-exact servo trajectories from G-code (mm, s).

    import cncinterp
    r = cncinterp.plan("samples/corner.nc")      # t (s), position (mm), velocity (mm/s), ...
    print(r.summary["cycle_time_s"], r.velocity.max(axis=0))

The names below are imported when first used (``__getattr__``), so ``import cncinterp`` costs
what it did when this file was empty; api.py documents them.
"""

#: Public name -> the module (under cncinterp) that defines it.
_HOMES = {
    "plan": "api", "plan_blocks": "api", "simulate": "api", "simulate_blocks": "api",
    "load_machine": "pipeline.runner", "PlanOptions": "pipeline.options",
    "run_plan": "pipeline.runner",
    "PlanBlocks": "api",
    "Trajectory": "api", "TrajectoryBlock": "api", "Simulation": "api",
    "SimulationBlock": "api",
    "Machine": "machine.config", "MachineError": "machine.config",
    "PRESETS": "machine.config", "DEFAULT_PRESET": "machine.config",
    "GCodeError": "stream.errors",
    "TrajectoryFormatError": "output",
}

__all__ = sorted(_HOMES)


def __getattr__(name):
    from importlib import import_module

    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'cncinterp' has no attribute {name!r}")
    value = getattr(import_module(f".{home}", __name__), name)
    globals()[name] = value                  # found once
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
