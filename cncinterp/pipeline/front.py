"""The pipeline's front: source lines -> the nominal interpolator's records, through the
macro layer, the interpreter, the band stage and the corner smoother (docs/pipeline.md,
steps 2-5). planner.plan_chunks runs it in the planning process, front_process.ForkedFront
in a second one.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..path.budget import ToleranceBudget
from .stages import nominal_records, stage1_outputs


def _band_and_corners(items, machine, budget, smoother, band, corners, jerk=None):
    """The interpreter's items (the run's overrides applied: Interpreter.exact and
    feed_scale), through the band stage and the corner smoother (band.py, smooth.py) within the tolerance ``budget``
    (path.budget.ToleranceBudget), reporting into ``band`` and ``corners``. With a
    ``jerk.JerkShape`` the two get the tolerances' base share and its rests and caps follow."""
    from ..path.band import fit_band

    if jerk is not None:
        items = jerk.shrink(items)
        budget = replace(budget, tolerance=jerk.base_tolerance(budget.tolerance))
    xyz = [k for k, a in enumerate(machine.axes) if a in "xyz"]     # mm/s^2, not deg/s^2
    items = fit_band(items, budget, band, amax=float(np.min(machine.amax[xyz])))
    items = smoother(items, budget, corners)
    return items if jerk is None else jerk.items(items, budget.tolerance)


def jerk_shape(machine, options):
    """The jerk.JerkShape of ``machine`` unless ``options.jerk`` is False (--no-jerk)."""
    from ..timing.jerk import JerkShape

    return JerkShape.of(machine) if options.jerk else None


class Front:
    """The pipeline's front, from source lines to the nominal interpolator's records: the
    macro layer, the interpreter, the band stage, the corner smoother and the interpolator.
    ``records()`` yields the records, ``outputs()`` Stage1's outputs of them (for
    ServoStages); ``reports()`` then gives what the summary takes from the front.
    ``program_side`` (a timeloss.TimeLoss or ProgramEvents) sees the lines and the segments
    on their way; ``options`` are the plan's options.PlanOptions."""

    def __init__(self, lines, machine, program_side, options):
        self.lines, self.machine, self.side, self.opt = lines, machine, program_side, options
        self.outside = None                # times.OutsideMotion with a [times] table

    def records(self):
        from ..path.band import BandReport
        from ..program.interpreter import Interpreter
        from ..program.parameters import Parameters
        from ..program.oword import expand
        from ..path.smooth import SMOOTHERS, CornerReport

        o = self.opt
        params = Parameters()              # the interpreter keeps #5420... current in it
        self.interp = Interpreter(self.machine, params, exact=o.exact,
                                  feed_scale=o.feed_override)
        self.corners, self.band = CornerReport(), BandReport()
        source = self.side.lines(expand(self.lines, params, o.program_dir,
                                        list(o.subroutine_path), o.block_delete))
        program = self.interp.run(source, expanded=True)
        if self.machine.times is not None:
            from ..machine.times import OutsideMotion
            self.outside = OutsideMotion(self.machine.times)
            program = self.outside.wrap(program, self.interp)
        budget = ToleranceBudget.of(self.machine, 0.0 if o.exact else o.tolerance,
                                    o.corner_tol)
        shaped = _band_and_corners(
            program, self.machine, budget, SMOOTHERS[o.smoother], self.band,
            self.corners, jerk_shape(self.machine, o))
        yield from nominal_records(self.side.watch(shaped), self.machine, budget)

    def outputs(self):
        yield from stage1_outputs(self.records(), self.machine)

    def close(self):
        """Nothing to stop (ForkedFront's stops its process)."""

    def reports(self) -> dict:
        """The interpreter's events and path tolerance, the smoother's and band's reports,
        and with a [times] table the time outside motion (machine/times.py)."""
        return {"events": [{"line": e.line, "word": e.word} for e in self.interp.events],
                "path_tolerance": self.interp.path_tolerance,
                "corners": self.corners, "band": self.band,
                "outside_motion": None if self.outside is None else self.outside.summary()}
