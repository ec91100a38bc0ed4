"""What the controller models share: the program as their planners see it, trapezoid blocks,
the time split and the velocity jumps at junctions.

Units: mm, s; suffixes _v (mm/s), _v2 (mm^2/s^2), _a (mm/s^2), _d (mm), _t (s).

A model cuts the program into runs (between the points where its controller comes to rest)
of constant-acceleration blocks and returns, per block, its entry and exit speed, its
acceleration, cruise and deceleration times (``trapezoid_parts``). ``Split`` sorts those
times as timeloss.py sorts cncinterp's: cruise at the block's nominal speed is "at feed", a
ramp next to a join of two source lines (or the whole of a blend) "joins/corners", the other
ramps (from and to rest, between the chords of one arc) "accel/decel", and rests (dwells and
the machine file's [times]) "stops/dwells".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...program.interpreter import Interpreter
from ...machine.times import PAUSE_REASONS, OutsideMotion
from ...stream.items import Stop
from ...timing.timeloss import AT_FEED, PARTS

SPINDLE_WORDS = ("M3", "M4", "M5")
COOLANT_WORDS = {"M7": {"mist"}, "M8": {"flood"}}
#: How a block begins or ends: at rest, at a join of two source lines, or inside one line
#: (between the chords of an arc).
REST, JOIN, INSIDE = 0, 1, 2


class Unsupported(ValueError):
    """The program uses a motion the controller (or its model) does not have: its source
    ``line`` and a ``message``."""

    def __init__(self, line: int, message: str):
        super().__init__(f"line {line}: {message}")
        self.line, self.message = line, message


def axis_limited(limit, u):
    """min_i limit_i / |u_i| over the moving axes (grbl's limit_value_by_axis_maximum).

    ``limit`` (n_axes,), ``u`` (m, n_axes) unit vectors -> (m,)."""
    with np.errstate(divide="ignore"):
        per_axis = np.where(np.abs(u) > 0, limit / np.abs(u), np.inf)
    return per_axis.min(axis=1)


def backward_pass(max_entry, two_a_d):
    """Entry speeds^2 of blocks (from rest at the end, backwards) at most ``max_entry`` (v2),
    whose speed^2 changes by at most ``two_a_d`` (2 a d) over each: what each block could
    enter at and still stop in time."""
    n = len(max_entry)
    entry = [0.0] * n
    nxt = 0.0
    for k in range(n - 1, -1, -1):
        nxt = entry[k] = min(max_entry[k], nxt + two_a_d[k])
    return entry


def forward_pass(limit, two_a_d):
    """``limit`` (entry speeds^2, e.g. a ``backward_pass``) cut where the blocks before
    cannot accelerate to it from rest at the start."""
    entry = list(limit)
    for k in range(1, len(entry)):
        entry[k] = min(entry[k], entry[k - 1] + two_a_d[k - 1])
    return entry


def look_ahead(max_entry, two_a_d):
    """A backward pass (from rest at the end) then a forward pass (from rest at the start):
    the entry speeds^2 of blocks whose entry is at most ``max_entry`` (v2) and whose speed^2
    changes by at most ``two_a_d`` (2 a d) over each."""
    return forward_pass(backward_pass(max_entry, two_a_d), two_a_d)


def trapezoid_parts(entry_v2, exit_v2, nom_v, acc_a, length_d):
    """(accelerating, cruising, decelerating) times (s) of blocks that accelerate at
    ``acc_a`` from the entry speed towards the nominal speed and decelerate to the exit
    speed within ``length_d`` (arrays); and the peak speed (mm/s)."""
    peak_v2 = np.minimum(nom_v**2, 0.5 * (2.0 * acc_a * length_d + entry_v2 + exit_v2))
    peak_v2 = np.maximum(peak_v2, np.maximum(entry_v2, exit_v2))
    peak_v = np.sqrt(peak_v2)
    ramp_d = (2.0 * peak_v2 - entry_v2 - exit_v2) / (2.0 * acc_a)
    cruise_d = np.maximum(length_d - ramp_d, 0.0)
    return ((peak_v - np.sqrt(entry_v2)) / acc_a, cruise_d / peak_v,
            (peak_v - np.sqrt(exit_v2)) / acc_a, peak_v)


def trapezoid_time(entry_v2, exit_v2, nom_v, acc_a, length_d):
    """Total time (s) of the blocks of ``trapezoid_parts``."""
    up, cruise, down, _ = trapezoid_parts(entry_v2, exit_v2, nom_v, acc_a, length_d)
    return up + cruise + down


@dataclass
class Split:
    """The time split of a controller's plan (seconds by timeloss.PARTS) and the velocity
    jumps at its junctions."""

    parts: dict = field(default_factory=lambda: dict.fromkeys(PARTS, 0.0))
    junctions: int = 0
    jumps_over: int = 0          # junctions whose velocity jump exceeds one servo period
    worst_jump: float = 0.0      # of acceleration: the largest ratio jump / (amax T)

    def blocks(self, up, cruise, down, start, end, at_feed):
        """Add blocks: their ramp and cruise times (s), how each starts and ends (REST,
        JOIN, INSIDE) and whether its cruise is at the feed (else it is a join's)."""
        p = self.parts
        up, cruise, down = (np.asarray(x, float) for x in (up, cruise, down))
        ramp_part = {REST: "accel_curves_s", JOIN: "joins_corners_s", INSIDE: "accel_curves_s"}
        for kinds, times in ((start, up), (end, down)):
            kinds = np.asarray(kinds)
            for kind, name in ramp_part.items():
                p[name] += float(times[kinds == kind].sum())
        at_feed = np.asarray(at_feed, bool)
        p["at_feed_s"] += float(cruise[at_feed].sum())
        p["joins_corners_s"] += float(cruise[~at_feed].sum())

    def rest(self, seconds):
        self.parts["stops_dwells_s"] += float(seconds)

    def jumps(self, u_in, u_out, v, machine):
        """Count the junctions where the axis velocities jump: from ``v`` u_in to ``v``
        u_out ((m, n) unit vectors, (m,) mm/s), against one servo period of acceleration."""
        if not len(v):
            return
        jump = np.abs(np.asarray(v)[:, None] * (np.asarray(u_out) - np.asarray(u_in)))
        ratio = np.max(jump / (machine.amax * machine.servo_period), axis=1)
        self.junctions += len(ratio)
        self.jumps_over += int(np.sum(ratio > 1.0))
        self.worst_jump = max(self.worst_jump, float(ratio.max()))

    @property
    def cycle_time(self) -> float:
        return sum(self.parts.values())


def at_nominal(peak_v, nom_v):
    """Whether blocks cruise at their nominal speed (timeloss.AT_FEED's margin)."""
    return np.asarray(peak_v) >= (1.0 - AT_FEED) * np.asarray(nom_v)


def _changes(state: dict, word: str) -> bool:
    """Update the spindle / coolant ``state`` with an event word; True if it changed (grbl
    synchronises its buffer on such changes, LinuxCNC's task waits for motion to end)."""
    if word in SPINDLE_WORDS or word[0] == "S":
        key, value = ("spindle", word) if word[0] == "M" else ("speed", word)
    elif word in COOLANT_WORDS or word == "M9":
        key = "coolant"
        value = frozenset() if word == "M9" else state.get(key, frozenset()) | COOLANT_WORDS[word]
    else:
        return False
    changed = state.get(key, None if key != "coolant" else frozenset()) != value
    state[key] = value
    return changed


def program_items(lines, machine, xyz_model=None):
    """Segments and stops of a program of (number, text) ``lines`` (through the macro layer,
    as cncinterp reads it), with a Stop before the motion that follows a change of the
    spindle or coolant state, and with a [times] table the machine file's rests
    (machine/times.py) as Stops with their hold. With ``xyz_model`` (a controller's name), on
    a machine with an axis beyond X Y Z the first segment raises Unsupported: that model plans
    X Y Z machines only."""
    interp = Interpreter(machine)
    timer = OutsideMotion(machine.times) if machine.times is not None else None
    state, seen = {}, 0
    for item in interp.run(lines):
        new = interp.events[seen:]
        seen = len(interp.events)
        if new and any([_changes(state, ev.word) for ev in new]):    # a list: each updates
            yield Stop(new[-1].line, reason="sync")
        if xyz_model is not None and not isinstance(item, Stop):
            _refuse_other_axes(item, machine, xyz_model)
        if timer is not None:
            yield from timer.rests(new)
            if isinstance(item, Stop) and item.reason in PAUSE_REASONS:
                item = timer.pause(item)
        yield item


def _refuse_other_axes(seg, machine, model):
    """Unsupported at the first segment ``seg`` (its line) on a machine with an axis beyond
    X Y Z: ``model`` (the controller's name) plans X Y Z machines only."""
    other = [a.upper() for a in machine.axes if a not in "xyz"]
    if other:
        raise Unsupported(seg.line, f"the {model} model plans X Y Z machines only (this one "
                                    f"has axis {other[0]})")


def feed_program(collector, lines, machine, xyz_model=None):
    """Hand the ``program_items`` of ``lines`` to a model's ``collector``: each segment to
    ``add(segment)``, each stop to ``sync(hold s)``, and a last ``sync()`` at the end; returns
    the collector. ``xyz_model``: the name of a model of X Y Z only (``program_items``)."""
    for item in program_items(lines, machine, xyz_model):
        if isinstance(item, Stop):
            collector.sync(item.hold)
        else:
            collector.add(item)
    collector.sync()
    return collector
