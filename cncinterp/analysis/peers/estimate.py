"""Another controller's time for a program beside cncinterp's plan on the same limits.

    s = estimate(lines, machine, "grbl", tolerance=0.0)   # dict, see ``estimate``
    print("\\n".join(describe(s)))

The controller's model (grbl.py, linuxcnc.py, klipper.py) and cncinterp's time-only plan run
on the same machine (axis limits, servo period, [times]); the controller's settings come from
the machine file's ``[controller.<name>]`` table (``cncinterp machine import`` writes it) or
the stated defaults. The difference is split as the summary splits time (timeloss.PARTS).
Where the controller's own plan leaves the axis limits: the junctions at which an axis
velocity jumps by more than one servo period of its acceleration (grbl and Klipper take every
corner at a non-zero junction speed; LinuxCNC only the joins it passes without a blend).
Units: s, mm.
"""

from __future__ import annotations

import dataclasses

from ...timing.timeloss import LABELS, PARTS
from . import grbl, klipper, linuxcnc

NAMES = {"grbl": "grbl 1.1", "linuxcnc": "LinuxCNC", "klipper": "Klipper"}
CONTROLLERS = tuple(NAMES)


def controller_plan(like: str, lines, machine, tolerance: float, planner_blocks=None):
    """(blocks.Split, settings dict) of the ``like`` controller's model on ``lines``.
    ``planner_blocks`` (grbl's buffer; 0 unlimited) overrides the machine file's."""
    given = machine.controller.get(like, {})
    if like == "grbl":
        blocks = given.get("planner_blocks", grbl.PLANNER_BLOCKS) if planner_blocks is None \
            else planner_blocks
        settings = {"junction_deviation_mm": given.get("junction_deviation",
                                                       grbl.JUNCTION_DEVIATION_D),
                    "arc_tolerance_mm": given.get("arc_tolerance", grbl.ARC_TOLERANCE_D),
                    "planner_blocks": int(blocks) or None}
        split = grbl.grbl_estimate(lines, machine, settings["junction_deviation_mm"],
                                   settings["arc_tolerance_mm"], settings["planner_blocks"])
    elif like == "linuxcnc":
        settings = {"path_tolerance_mm": tolerance}
        split = linuxcnc.linuxcnc_estimate(lines, machine, tolerance)
    else:
        s = klipper.KlipperSettings.of(machine)
        settings = dataclasses.asdict(s)
        split = klipper.klipper_estimate(lines, machine, s)
    return split, settings


def estimate(lines, machine, like: str, tolerance: float = 0.0, smoother: str = "adaptive",
             planner_blocks=None, **plan_options) -> dict:
    """Plan ``lines`` ((number, text) pairs) with cncinterp (time only) and the ``like``
    controller's model; the summary: both cycle times (s), each split and their difference
    by part, the controller's velocity jumps, its settings and cncinterp's plan summary.
    Raises errors.GCodeError and blocks.Unsupported."""
    from ...pipeline.planner import plan_program

    lines = list(lines)
    ours = plan_program(lines, machine, None, tolerance=tolerance, smoother=smoother,
                        time_only=True, **plan_options)
    return compare(ours, like, lines, machine, tolerance, planner_blocks)


def compare(ours: dict, like: str, lines, machine, tolerance: float = 0.0,
            planner_blocks=None) -> dict:
    """``estimate``'s summary for cncinterp's plan summary ``ours`` of ``lines`` (a list)."""
    split, settings = controller_plan(like, lines, machine, tolerance, planner_blocks)
    mine = {p: ours["time_lost"][p] for p in PARTS}
    theirs = dict(split.parts)
    return {
        "controller": like, "controller_name": NAMES[like], "controller_settings": settings,
        "cncinterp_cycle_time_s": ours["cycle_time_s"],
        "controller_cycle_time_s": split.cycle_time,
        "difference_s": split.cycle_time - ours["cycle_time_s"],
        "split_s": {"cncinterp": mine, "controller": theirs,
                    "difference": {p: theirs[p] - mine[p] for p in PARTS}},
        "controller_limits": {
            "servo_period_s": machine.servo_period, "junctions": split.junctions,
            "velocity_jumps_over_one_servo_period": split.jumps_over,
            "worst_jump_over_servo_period_acceleration": split.worst_jump},
        "tolerance_mm": tolerance, "plan": ours,
    }


def describe(s: dict) -> list[str]:
    """Rows of text for an ``estimate`` summary."""
    ours, theirs = s["cncinterp_cycle_time_s"], s["controller_cycle_time_s"]
    name = s["controller_name"]
    settings = ", ".join(f"{k} {'unlimited' if v is None else f'{v:g}'}"
                         for k, v in s["controller_settings"].items())
    rel = f", {100 * (theirs / ours - 1):+.1f} %" if ours > 0 else ""
    split = s["split_s"]
    rows = [f"cncinterp     {ours:.4f} s  (its plan on the machine's limits)",
            f"{name:<13} {theirs:.4f} s  ({theirs - ours:+.4f} s{rel}; {settings})",
            "difference    " + "  ".join(f"{LABELS[p]} {split['difference'][p]:+.4f} s"
                                         for p in PARTS),
            f"{name} split " + "  ".join(f"{LABELS[p]} {split['controller'][p]:.4f} s"
                                         for p in PARTS)]
    lim = s["controller_limits"]
    n, over = lim["junctions"], lim["velocity_jumps_over_one_servo_period"]
    if n:
        rows.append(f"limits        {name} leaves the axis limits at {over} of {n} junctions "
                    f"({100 * over / n:.1f} %): an axis velocity jumps by more than one servo "
                    f"period ({1000 * lim['servo_period_s']:g} ms) of acceleration, at worst "
                    f"{lim['worst_jump_over_servo_period_acceleration']:.1f}x")
    else:
        rows.append(f"limits        {name}'s plan passes no junction at speed without a "
                    f"blend: no velocity jump")
    return rows
