"""The travel envelope checked on the planned trajectory, not only at programmed points.

    envelope = Envelope.of(machine)     # None when no axis has a travel limit
    envelope.check(pos_mm, line)        # raises errors.GCodeError at the first point outside

The interpreter checks each programmed point and arc's extremes against the machine's travel
(``[axes.<a>] min``/``max``); what the later stages make of the path can still leave it: the
band stage's moved vertices (G64 Q), cutter compensation's offset path, a blend. This checks
every servo tick (or, in a time-only plan, every knot) as planned. Units: mm.
"""

from __future__ import annotations

import numpy as np

from ..output import position_decimals
from ..stream.errors import GCodeError


class Envelope:
    """The travel box of a machine (mm, -inf/inf where an axis has none), with the slack of
    one output resolution step (the written positions are rounded to it)."""

    def __init__(self, lo, hi, names, slack):
        self.lo, self.hi = np.asarray(lo, float) - slack, np.asarray(hi, float) + slack
        self.bounds = (np.asarray(lo, float), np.asarray(hi, float))
        self.names = names

    @classmethod
    def of(cls, machine):
        lo, hi = machine.travel_min, machine.travel_max
        if np.all(np.isinf(lo)) and np.all(np.isinf(hi)):
            return None
        return cls(lo, hi, machine.axes, 1.0 / 10 ** position_decimals(machine) + 1e-9)

    def check(self, pos, line):
        """Raise GCodeError (on the line of the first point outside, naming the axis) if a
        point of ``pos`` (m, n_axes) mm on source ``line`` (m,) leaves the travel."""
        pos = np.asarray(pos, float)
        if not len(pos):
            return
        if np.all(pos.min(axis=0) >= self.lo) and np.all(pos.max(axis=0) <= self.hi):
            return
        out = (pos < self.lo) | (pos > self.hi)
        j = int(np.flatnonzero(out.any(axis=1))[0])
        i = int(np.flatnonzero(out[j])[0])
        line = np.asarray(line)
        on_line = pos[line == line[j], i]           # the furthest out of that line's points
        v = on_line.min() if pos[j, i] < self.lo[i] else on_line.max()
        lo, hi = self.bounds[0][i], self.bounds[1][i]
        raise GCodeError(int(line[j]), f"axis {self.names[i].upper()} would move to {v:.6f} mm "
                                       f"on the planned path, outside its travel [{lo:g}, "
                                       f"{hi:g}] mm")
