"""The stream's items besides segments (stream/__init__.py), ``Item``, and the unit legend.

Units everywhere in cncinterp: lengths and positions in mm, times in s, speeds in mm/s,
accelerations in mm/s^2, angles in rad, curvature in 1/mm; arrays of increments are (m,) or
(m, n_axes) with one row per increment, in program order.

    Stop(line, hold)      come to rest at the end of the motion before it, then dwell hold s
    Event(line, word)     a non-motion word carried through (tool, spindle, coolant)
    LeadHold(hold)        hold s of rest before any motion (a G4 before the first move)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Union

if TYPE_CHECKING:
    from .segments import Segment

@dataclass
class Stop:
    """Come to rest here: M0/M1/M2/M30, G4 (``hold`` seconds), G61, program end."""

    line: int
    hold: float = 0.0
    reason: str = "stop"


@dataclass
class Event:
    """A non-motion word carried through (tool, spindle, coolant...): line and text."""

    line: int
    word: str


@dataclass(frozen=True)
class LeadHold:
    """Rest of ``hold`` seconds before the first motion (a dwell before any move)."""

    hold: float


#: One item of the stream, as the interpreter emits it and the planner consumes it.
Item = Union["Segment", Stop, Event, LeadHold]
