"""Canned cycles G73 G81 G82 G83 G85 G86 G89, expanded into moves and dwells as LinuxCNC's
interpreter does (interp_cycles.cc: convert_cycle_xy/zx/yz and the convert_cycle_g8x bodies).

    items = run_cycle(interp, line, "G81", {"X": 1, "Y": 1, "Z": -1, "R": 1})

The cycle works in the selected plane: in G17 it drills along Z at X Y, in G18 along Y at
Z X, in G19 along X at Y Z. ``Z`` (the drilling axis word), ``R`` (retract plane), ``P``
(dwell, s) and ``Q`` (peck, program units) stay in force while the cycle's motion mode does;
``L`` repeats the cycle (in G91 each repeat moves by X Y again). The initial level is the
drilling-axis coordinate where the first cycle block of a series started; it holds until a
motion that is not a cycle (G0 G1 G2 G3 G5.x, G80) ends the series (``interp.cycle_initial``,
LinuxCNC's cycle_il). G98 returns to it (or to R if higher), G99 to R; in G91, R is measured
from it, so a cycle repeated by later blocks (or by M98 L) drills the same depths. Lengths
are computed in program coordinates and units and converted to machine coordinates (mm,
through the coordinate system's offsets and rotation) for each move.
"""

from __future__ import annotations

import numpy as np

from ..stream.items import Event
from ..stream.errors import GCodeError

AXES = "XYZ"
#: LinuxCNC's G83_RAPID_DELTA: how far above the last peck the rapid re-entry stops (inch).
RAPID_DELTA_INCH = 0.010
#: Most moves one cycle block may make (L repeats of a hole's moves, pecks included): a
#: sanity bound (G83 Q0.0000001 once built 2e7 pecks; Q1e-300 never ended).
MAX_CYCLE_MOVES = 100_000


def run_cycle(interp, number, code, args):
    """Segments and stops (mm) of one canned-cycle block; updates ``interp.cycle``."""
    i0, i1, i2 = interp.plane
    a_letter, b_letter, c_letter = AXES[i0], AXES[i1], AXES[i2]
    allowed = {a_letter, b_letter, c_letter, "R", "L", "P", "Q"}
    extra = set(args) - allowed
    if extra:
        raise GCodeError(number, f"word {sorted(extra)[0]} has no meaning with {code}")
    for i in interp.plane:
        interp.axis_index(number, AXES[i])
    sticky = interp.cycle
    first = not sticky
    for letter in (c_letter, "R") + (("P",) if code in ("G82", "G86", "G89") else ()) + \
            (("Q",) if code in ("G73", "G83") else ()):
        if letter in args:
            sticky[letter] = args[letter]
        elif first or letter not in sticky:
            raise GCodeError(number, f"{code} needs {letter}"
                                     f"{' (the bottom of the hole)' if letter == c_letter else ''}")
    repeats = args.get("L", 1)
    if repeats != int(repeats) or repeats < 1:
        raise GCodeError(number, f"L (repeats) must be a whole number >= 1, got {repeats:g}")
    return _expand(interp, number, code, args, int(repeats))


def _expand(interp, number, code, args, repeats):
    i0, i1, i2 = interp.plane
    sticky = interp.cycle
    prog = interp.program_position()
    if interp.cycle_initial is None:
        interp.cycle_initial = float(prog[i2])
    old_cc = interp.cycle_initial
    a, b = prog[i0], prog[i1]
    if interp.absolute:
        inc_a = inc_b = 0.0
        r, cc = sticky["R"], sticky[AXES[i2]]
        a, b = args.get(AXES[i0], a), args.get(AXES[i1], b)
    else:
        inc_a, inc_b = args.get(AXES[i0], 0.0), args.get(AXES[i1], 0.0)
        r = sticky["R"] + old_cc
        cc = r + sticky[AXES[i2]]
    if r < cc:
        raise GCodeError(number, f"R value less than {AXES[i2]} value in canned cycle {code}")
    _check_size(number, code, repeats, r - cc, sticky)
    mover = _Mover(interp, number)
    if old_cc < r:
        mover.go(prog[i0], prog[i1], r, rapid=True)
        old_cc = r
    clear = r if interp.retract_mode == "G99" else old_cc
    for _ in range(repeats):
        a, b = a + inc_a, b + inc_b
        mover.go(a, b, old_cc, rapid=True)
        if old_cc != r:
            mover.go(a, b, r, rapid=True)
        _BODIES[code](mover, a, b, r, clear, cc, sticky)
        old_cc = clear
    return mover.items


def _check_size(number, code, repeats, depth, sticky):
    """Refuse a block whose ``repeats`` holes of ``depth`` (program units; pecks of Q in
    G73/G83) would make more than MAX_CYCLE_MOVES moves."""
    pecks, why = 0.0, ""
    if code in ("G73", "G83"):
        if sticky["Q"] <= 0:
            raise GCodeError(number, "negative or zero Q value used")
        pecks = depth / sticky["Q"]
        why = f" of {pecks:.3g} pecks of Q{sticky['Q']:g}"
    moves = repeats * (4.0 + 3.0 * pecks)
    if moves > MAX_CYCLE_MOVES:
        raise GCodeError(number, f"{code} would make {moves:.3g} moves (L{repeats:g} holes{why}), "
                                 f"beyond the bound of {MAX_CYCLE_MOVES} moves per block")


class _Mover:
    """Moves and dwells in program coordinates of the plane (a, b along the plane, c along
    the drilling axis), turned into machine-coordinate segments."""

    def __init__(self, interp, number):
        self.interp, self.number, self.items = interp, number, []

    def go(self, a, b, c, rapid):
        it = self.interp
        i0, i1, i2 = it.plane
        prog = np.array(it.program_position())
        prog[i0], prog[i1], prog[i2] = a, b, c
        target = it.to_machine(prog * it.axis_scales())
        it.check_travel(self.number, target[None, :])
        self.items.extend(it.straight_to(self.number, target, rapid=rapid))

    def dwell(self, seconds):
        self.items.append(self.interp.dwell(self.number, seconds))


def _g81(m, a, b, r, clear, cc, sticky):
    m.go(a, b, cc, rapid=False)
    m.go(a, b, clear, rapid=True)


def _g82(m, a, b, r, clear, cc, sticky):
    m.go(a, b, cc, rapid=False)
    m.dwell(sticky["P"])
    m.go(a, b, clear, rapid=True)


def _peck(m, a, b, r, clear, cc, sticky, full_retract):
    delta = sticky["Q"]
    rapid_delta = RAPID_DELTA_INCH * (1.0 if m.interp.units == "inch" else 25.4)
    depth = r - delta
    while depth > cc:
        m.go(a, b, depth, rapid=False)
        if full_retract:
            m.go(a, b, clear, rapid=True)
        m.go(a, b, depth + rapid_delta, rapid=True)
        depth -= delta
    m.go(a, b, cc, rapid=False)
    m.go(a, b, clear, rapid=True)


def _g73(m, a, b, r, clear, cc, sticky):
    _peck(m, a, b, r, clear, cc, sticky, full_retract=False)


def _g83(m, a, b, r, clear, cc, sticky):
    _peck(m, a, b, r, clear, cc, sticky, full_retract=True)


def _g85(m, a, b, r, clear, cc, sticky):
    m.go(a, b, cc, rapid=False)
    m.go(a, b, clear, rapid=False)


def _g86(m, a, b, r, clear, cc, sticky):
    it = m.interp
    if it.spindle not in ("M3", "M4"):
        raise GCodeError(m.number, "spindle not turning in G86")
    m.go(a, b, cc, rapid=False)
    m.dwell(sticky["P"])
    it.events.append(Event(m.number, "M5"))
    m.go(a, b, clear, rapid=True)
    it.events.append(Event(m.number, it.spindle))


def _g89(m, a, b, r, clear, cc, sticky):
    m.go(a, b, cc, rapid=False)
    m.dwell(sticky["P"])
    m.go(a, b, clear, rapid=False)


_BODIES = {"G73": _g73, "G81": _g81, "G82": _g82, "G83": _g83, "G85": _g85, "G86": _g86,
           "G89": _g89}
