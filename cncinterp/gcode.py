"""G-code front end: program text -> path segments and stops, in machine coordinates (mm).

    interp = Interpreter(machine)
    for item in interp.run(lines):      # lines: iterable of (line number, text)
        ...                             # geometry.Segment or interpolate.Stop

:mod:`cncinterp.words` reads each block into its words (LinuxCNC's syntax and modal groups);
this module keeps the modal state (units, distance modes, plane, feed, offsets, path mode)
and turns motion into Line, Arc and Bezier segments. Inch programs (G20) are converted to mm
here. What a real controller refuses is refused, with its line: :class:`GCodeError` carries
the line number and a one-line message.

Sanity bounds, without travel limits in the machine file: no coordinate, offset or arc word
beyond ``COORDINATE_LIMIT`` (1e6 mm = 1 km), no feed beyond ``FEED_LIMIT`` (1e6 mm/min).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import WORK_OFFSET_CODES
from .geometry import Arc, Bezier, Line
from .interpolate import Stop
from .words import MOTION_CODES, GCodeError, read_block

__all__ = ["Event", "GCodeError", "Interpreter", "read_lines"]

INCH = 25.4
AXES = "XYZ"
#: Largest coordinate, offset, radius or arc-centre distance accepted (mm).
COORDINATE_LIMIT = 1.0e6
#: Largest feed accepted (mm/min), 16.7 m/s.
FEED_LIMIT = 1.0e6
# LinuxCNC's arc tolerances (interp_arc.cc): the radius-format slack and the allowed "spiral"
# of a centre-format arc (absolute, in program units, and relative).
RADIUS_TOLERANCE = {"mm": 0.00127, "inch": 0.00005}
SPIRAL_TOLERANCE = {"mm": 0.02 * math.sqrt(2.0), "inch": 0.002 * math.sqrt(2.0)}
SPIRAL_RELATIVE = 0.001


@dataclass
class Event:
    """A non-motion word carried through (tool, spindle, coolant...): line and text."""

    line: int
    word: str


# Codes accepted; everything else with a G or M letter is refused.
_MOTION = {"G0", "G1", "G2", "G3", "G5", "G5.1"}
_NO_OPS = {"G40", "G49", "G80", "G94", "G98", "G99", "G17", "G18", "G19", "G20", "G21",
           "G90", "G91", "G90.1", "G91.1", "G61", "G61.1", "G64", "G43", "G53", "G28", "G30",
           "G92", "G92.1", "G4"} | set(WORK_OFFSET_CODES)
_EVENTS_M = {"M3", "M4", "M5", "M6", "M7", "M8", "M9", "M48", "M49"}
_STOP_M = {"M0", "M1", "M60"}
_END_M = {"M2", "M30"}
_REFUSED_HINT = {
    "G41": "cutter radius compensation (G41/G42) is not supported",
    "G42": "cutter radius compensation (G41/G42) is not supported",
    "G41.1": "cutter radius compensation (G41/G42) is not supported",
    "G42.1": "cutter radius compensation (G41/G42) is not supported",
    "G93": "inverse time feed (G93) is not supported",
    "G95": "feed per revolution (G95) is not supported",
    "G5.2": "NURBS (G5.2/G5.3) is not supported",
    "G5.3": "NURBS (G5.2/G5.3) is not supported",
}
_ACCEPTED = _MOTION | _NO_OPS | _EVENTS_M | _STOP_M | _END_M
# Modal codes that set one attribute of the interpreter.
_MODAL_SETTINGS = {
    "G17": ("plane", (0, 1, 2)), "G18": ("plane", (2, 0, 1)), "G19": ("plane", (1, 2, 0)),
    "G20": ("units", "inch"), "G21": ("units", "mm"),
    "G61": ("path_mode", "G61"), "G61.1": ("path_mode", "G61.1"), "G64": ("path_mode", "G64"),
    "G90": ("absolute", True), "G91": ("absolute", False),
    "G90.1": ("arc_absolute", True), "G91.1": ("arc_absolute", False),
}
_CANNED = {"G73", "G76", "G81", "G82", "G83", "G84", "G85", "G86", "G87", "G88", "G89"}
# Words that are lengths (scaled by the units, bounded by COORDINATE_LIMIT).
_LENGTH_WORDS = set("XYZIJKR")
# Words that codes other than motion take from their block.
_CONSUMES = {"G4": "P", "G64": "PQ", "G43": "H"}
# Words only some codes use; elsewhere they are refused.
_OWNED_WORDS = {"E": "word E is not supported", "L": "word L is not supported"}


class Interpreter:
    """Modal G-code interpreter for a machine (config.Machine).

    Positions are kept in machine coordinates (mm) for X, Y, Z; the machine's own axes are
    the first ``machine.n_axes`` of them. ``events`` collects non-motion words,
    ``path_tolerance`` the last G64 P value (mm; None when not given).
    """

    def __init__(self, machine):
        self.machine = machine
        self.n = machine.n_axes
        self.pos = np.zeros(3)          # programs start at the machine origin
        self.units = "mm"
        self.absolute = True
        self.arc_absolute = False
        self.plane = (0, 1, 2)          # G17: (first, second, normal) axis indices
        self.feed_word = None           # F as programmed (program units per minute)
        self.motion = "G0"             # as grbl; LinuxCNC starts in G80
        self.work = "G54"
        self.g92 = np.zeros(3)
        self.tool_offset = 0.0
        self.tool = 0
        self.path_mode = "G64"
        self.path_tolerance = None
        self.last_spline_pq = None      # (P, Q) of the previous G5 (mm), for omitted I J
        self.events: list[Event] = []
        self.ended = False

    @property
    def feed(self):
        """Feed (mm/s) in the units now in force, as LinuxCNC reads F; None before any F."""
        return None if self.feed_word is None else self.feed_word * self._scale() / 60.0

    # -- coordinates -------------------------------------------------------------------
    def _offset(self) -> np.ndarray:
        off = np.zeros(3)
        wo = self.machine.work_offsets.get(self.work)
        if wo is not None:
            off[: self.n] += wo
        off += self.g92
        off[2] += self.tool_offset       # tool length along Z
        return off

    def _scale(self) -> float:
        return INCH if self.units == "inch" else 1.0

    def _target(self, axes: dict, line: int, machine_coords=False) -> np.ndarray:
        """Machine-coordinate end point (mm) for the axis words given."""
        target = self.pos.copy()
        off = np.zeros(3) if machine_coords else self._offset()
        for letter, value in axes.items():
            i = AXES.index(letter)
            if i >= self.n:
                raise GCodeError(line, f"axis {letter} is not on this machine "
                                       f"(add [axes.{letter.lower()}] to the machine file)")
            v = value * self._scale()
            target[i] = v + off[i] if (self.absolute or machine_coords) else self.pos[i] + v
        self._check_travel(line, target[None, :])
        return target

    def _check_travel(self, line: int, points: np.ndarray):
        """Refuse points (mm, shape (m, 3)) outside the machine's travel or the sanity bound."""
        lo, hi = self.machine.travel_min, self.machine.travel_max
        for i in range(self.n):
            a, b = float(points[:, i].min()), float(points[:, i].max())
            if a < lo[i] - 1e-9 or b > hi[i] + 1e-9:
                v = a if a < lo[i] - 1e-9 else b
                raise GCodeError(line, f"axis {AXES[i]} would move to {v:.10g} mm, outside its "
                                       f"travel [{lo[i]:g}, {hi[i]:g}] mm")
            if max(-a, b) > COORDINATE_LIMIT:
                raise GCodeError(line, f"axis {AXES[i]} would move to {max(-a, b):.10g} mm, "
                                       f"beyond the sanity bound of {COORDINATE_LIMIT:g} mm")

    # -- one line ----------------------------------------------------------------------
    def run(self, lines):
        """Yield segments and stops for ``lines`` (iterable of (number, text)); a final Stop
        closes the program."""
        number = 0
        for number, text in lines:
            if self.ended:
                break
            yield from self.line(number, text)
        yield Stop(line=number, reason="end")

    def line(self, number: int, text: str):
        """Segments and stops of one program line (mm)."""
        block = read_block(number, text)
        if block is None:
            return []
        if block.delete:
            raise GCodeError(number, "block delete (/) is not supported")
        self._check_words(block)
        return self._execute(block)

    def _check_words(self, block):
        """Refuse codes and words this interpreter does not run, and values out of bounds."""
        number = block.line
        for name in [*block.g, *block.m]:
            if name not in _ACCEPTED:
                raise GCodeError(number, _unsupported(name))
        scale = self._scale() if "G20" not in block.g and "G21" not in block.g \
            else (INCH if "G20" in block.g else 1.0)
        for letter, value in block.words.items():
            if not math.isfinite(value):
                raise GCodeError(number, f"word {letter} has a non-finite value")
            if letter in "ABCUVW":
                raise GCodeError(number, f"axis {letter} is not supported")
            if letter in _OWNED_WORDS:
                raise GCodeError(number, _OWNED_WORDS[letter])
            if letter in _LENGTH_WORDS and abs(value) * scale > COORDINATE_LIMIT:
                raise GCodeError(number, f"word {letter}{value:g} is beyond the sanity bound "
                                         f"of {COORDINATE_LIMIT:g} mm")
        f = block.words.get("F")
        if f is not None and f * scale > FEED_LIMIT:
            raise GCodeError(number, f"feed F{f:g} is beyond the sanity bound of "
                                     f"{FEED_LIMIT:g} mm/min")

    def _execute(self, block):
        number, names, words = block.line, [*block.g, *block.m], block.words
        items = []
        self._settings(block)
        if "G4" in names:
            p = words.get("P")
            if p is None:
                raise GCodeError(number, "G4 dwell needs P (seconds)")
            if p < 0:
                raise GCodeError(number, "negative dwell time")
            items.append(Stop(number, hold=float(p), reason="dwell"))
        for name in names:                # plane, units, path mode, distance modes
            if name in _MODAL_SETTINGS:
                attr, value = _MODAL_SETTINGS[name]
                setattr(self, attr, value)
        self._tool_length(block)
        for code in WORK_OFFSET_CODES:
            if code in names:
                self.work = code
        if "G64" in names and "P" in words:
            if words["P"] < 0:
                raise GCodeError(number, f"G64 P (path tolerance) must not be negative, got "
                                         f"P{words['P']:g}")
            self.path_tolerance = words["P"] * self._scale()
        elif "G64" in names:
            self.path_tolerance = None
        axes = {k: v for k, v in words.items() if k in AXES}
        consumed = self._axis_codes(block, axes, items)
        self._moves(block, consumed, items)
        blend = self._blend_tolerance()
        for item in items:
            if not isinstance(item, Stop):
                item.blend = blend
        if self.path_mode == "G61.1" and any(not isinstance(i, Stop) for i in items):
            items.append(Stop(number, reason="exact stop"))
        for name in names:
            if name in _STOP_M or name in _END_M:
                items.append(Stop(number, reason=name))
            self.ended = self.ended or name in _END_M
        return items

    def _settings(self, block):
        """F, S, T and the event M codes, in LinuxCNC's order of execution."""
        number, words = block.line, block.words
        if "F" in words:
            f = words["F"]
            if f < 0:
                raise GCodeError(number, f"negative feed F{f:g}")
            self.feed_word = f
        for letter in "ST":
            if letter in words:
                if letter == "T":
                    if words["T"] < 0 or words["T"] != int(words["T"]):
                        raise GCodeError(number, f"tool number T{words['T']:g} must be a "
                                                 f"whole number >= 0")
                    self.tool = int(words["T"])
                self.events.append(Event(number, f"{letter}{words[letter]:g}"))
        for name in block.m:
            if name in _EVENTS_M:
                self.events.append(Event(number, name))

    def _tool_length(self, block):
        if "G43" in block.g:
            h = block.words.get("H")
            tool = int(h) if h is not None else self.tool
            self.tool_offset = self.machine.tool_lengths.get(tool, 0.0)
        if "G49" in block.g:
            self.tool_offset = 0.0

    def _axis_codes(self, block, axes, items) -> bool:
        """G92, G92.1, G28, G30: the codes other than motion that use axis words. Returns
        True when one of them took this block's axis words."""
        number, names = block.line, block.g
        consumed = False
        if "G92" in names:
            if not axes:
                raise GCodeError(number, "G92 needs at least one axis word")
            for letter, value in axes.items():
                i = AXES.index(letter)
                if i >= self.n:
                    raise GCodeError(number, f"axis {letter} is not on this machine")
                # program position = machine - offset: choose g92 so it reads `value`
                base = self._offset()[i] - self.g92[i]
                self.g92[i] = self.pos[i] - base - value * self._scale()
            consumed = True
        if "G92.1" in names:
            self.g92[:] = 0.0
        for name in ("G28", "G30"):
            if name in names:
                items.extend(self._home(number, name, axes))
                consumed = True
        return consumed

    def _moves(self, block, consumed, items):
        number, words = block.line, block.words
        g53 = "G53" in block.g
        motion_code = next((n for n in block.g if n in MOTION_CODES), None)
        taken = set("FSTN").union(*(_CONSUMES.get(n, "") for n in block.g + block.m))
        args = {k: v for k, v in words.items() if k not in taken}
        if motion_code == "G80":
            self.motion = None            # cancels the modal motion (and a canned cycle)
            motion_code = None
        if motion_code is not None:
            if consumed:
                raise GCodeError(number, f"{motion_code} and another code both use the axis "
                                         f"words")
            self.motion = motion_code
            items.extend(self._motion(number, motion_code, args, g53))
        elif args and not consumed:
            if g53 and self.motion not in ("G0", "G1"):
                raise GCodeError(number, "G53 needs G0 or G1")
            if self.motion is None:
                raise GCodeError(number, f"axis words without an active motion mode "
                                         f"({' '.join(sorted(args))})")
            items.extend(self._motion(number, self.motion, args, g53))

    def _blend_tolerance(self):
        """Corner tolerance in force (mm): 0 in G61/G61.1, G64 P's value, or None for G64
        without P (the command line's --tolerance then applies)."""
        if self.path_mode in ("G61", "G61.1"):
            return 0.0
        return self.path_tolerance

    # -- moves -------------------------------------------------------------------------
    def _home(self, number, name, axes):
        """G28/G30: rapid through the optional intermediate point to the home position."""
        home = np.zeros(3)
        source = self.machine.home if name == "G28" else self.machine.home_g30
        home[: self.n] = source
        items = []
        if axes:
            mid = self._target(axes, number)
            items.extend(self._line(number, mid, rapid=True))
            end = self.pos.copy()
            for letter in axes:
                end[AXES.index(letter)] = home[AXES.index(letter)]
        else:
            end = home
        items.extend(self._line(number, end, rapid=True))
        return items

    def _line(self, number, target, rapid):
        if not rapid and self.feed is None:
            raise GCodeError(number, "feed move with no feed rate set (F)")
        if not rapid and self.feed == 0:
            raise GCodeError(number, "feed move with a zero feed rate")
        start = self.pos.copy()
        self.pos = target
        if max(abs(start[0] - target[0]), abs(start[1] - target[1]),
               abs(start[2] - target[2])) <= 1e-12:
            return []
        return [Line(start[: self.n], target[: self.n], self.feed or 0.0, number, rapid=rapid)]

    def _motion(self, number, code, args, machine_coords):
        axes = {k: v for k, v in args.items() if k in AXES}
        if machine_coords and code not in ("G0", "G1"):
            raise GCodeError(number, "G53 needs G0 or G1")
        if machine_coords and not self.absolute:
            raise GCodeError(number, "G53 is not allowed with G91")
        extra = set(args) - set(AXES)
        if code in ("G0", "G1"):
            if extra:
                raise GCodeError(number, f"word {sorted(extra)[0]} has no meaning with {code}")
            target = self._target(axes, number, machine_coords)
            return self._line(number, target, rapid=(code == "G0"))
        if self.feed is None:
            raise GCodeError(number, "feed move with no feed rate set (F)")
        if self.feed == 0:
            raise GCodeError(number, "feed move with a zero feed rate")
        if code in ("G2", "G3"):
            return self._arc(number, code, args)
        return self._spline(number, code, args)

    def _arc(self, number, code, args):
        i0, i1, i2 = self.plane
        names = AXES[i0] + AXES[i1]
        offset_letters = {0: "I", 1: "J", 2: "K"}
        allowed = set(AXES) | {"R", "P", offset_letters[i0], offset_letters[i1]}
        extra = set(args) - allowed
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code} "
                                     f"in this plane")
        axes = {k: v for k, v in args.items() if k in AXES}
        if i0 >= self.n or i1 >= self.n:
            raise GCodeError(number, f"arc plane {names} needs an axis this machine lacks")
        start = self.pos.copy()
        end = self._target(axes, number)
        turns = args.get("P", 1)
        if turns != int(turns) or turns < 1:
            raise GCodeError(number, f"P (turns) must be a positive integer, got {turns:g}")
        scale = self._scale()
        a0, b0, a1, b1 = start[i0], start[i1], end[i0], end[i1]
        ccw = code == "G3"
        if "R" in args:
            if offset_letters[i0] in args or offset_letters[i1] in args:
                raise GCodeError(number, "arc with both R and I/J/K")
            r = args["R"] * scale
            chord = math.hypot(a1 - a0, b1 - b0)
            if chord < 1e-12:
                raise GCodeError(number, "R-format arc with start equal to end "
                                         "(a full circle needs I/J/K)")
            half = chord / 2.0
            tol = RADIUS_TOLERANCE[self.units] * scale
            if half > abs(r) + tol:
                raise GCodeError(number, f"arc radius {abs(r):g} mm is too small for a "
                                         f"chord of {chord:g} mm")
            h = math.sqrt(max(r * r - half * half, 0.0))
            ma, mb = (a0 + a1) / 2.0, (b0 + b1) / 2.0
            ua, ub = (a1 - a0) / chord, (b1 - b0) / chord
            # Centre to the left of the chord for a short CCW arc (or a long CW one).
            side = 1.0 if (ccw == (r > 0)) else -1.0
            ca, cb = ma - side * h * ub, mb + side * h * ua
        else:
            oa = args.get(offset_letters[i0], 0.0) * scale
            ob = args.get(offset_letters[i1], 0.0) * scale
            if offset_letters[i0] not in args and offset_letters[i1] not in args:
                raise GCodeError(number, f"{code} needs I/J/K or R")
            if self.arc_absolute:
                off = self._offset()
                ca, cb = oa + off[i0], ob + off[i1]
            else:
                ca, cb = a0 + oa, b0 + ob
            r0 = math.hypot(a0 - ca, b0 - cb)
            r1 = math.hypot(a1 - ca, b1 - cb)
            tol_r = RADIUS_TOLERANCE[self.units] * scale
            if r0 < tol_r:
                raise GCodeError(number, "arc radius is zero (centre at the start point)")
            spiral = SPIRAL_TOLERANCE[self.units] * scale
            err = abs(r1 - r0)
            if err > 100 * spiral or (err > spiral and err / max(r0, r1) > SPIRAL_RELATIVE):
                raise GCodeError(number, f"radius to end of arc ({r1:.6g} mm) differs from "
                                         f"radius to start ({r0:.6g} mm)")
        t0 = math.atan2(b0 - cb, a0 - ca)
        t1 = math.atan2(b1 - cb, a1 - ca)
        if ccw:
            sweep = (t1 - t0) % (2 * math.pi)
        else:
            sweep = -((t0 - t1) % (2 * math.pi))
        if abs(sweep) < 1e-12 or math.hypot(a1 - a0, b1 - b0) < 1e-9:
            sweep = 2 * math.pi if ccw else -2 * math.pi
            if "R" in args:
                raise GCodeError(number, "R-format arc cannot be a full circle")
        sweep += (turns - 1) * (2 * math.pi if ccw else -2 * math.pi)
        self._check_travel(number, _arc_extremes(start, end, self.plane, (ca, cb), t0, sweep))
        self.pos = end
        plane2 = (i0, i1)
        seg = Arc(start[: self.n], end[: self.n], plane2, (ca, cb), sweep, self.feed, number)
        if i2 >= self.n and abs(end[i2] - start[i2]) > 0:
            raise GCodeError(number, "helical arc needs an axis this machine lacks")
        return [seg]

    def _spline(self, number, code, args):
        if self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} is only defined in the XY plane (G17)")
        allowed = set("XY") | ({"I", "J", "P", "Q"} if code == "G5" else {"I", "J"})
        extra = set(args) - allowed
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code}")
        scale = self._scale()
        start = self.pos.copy()
        end = self._target({k: v for k, v in args.items() if k in "XY"}, number)
        p0 = start[:2]
        p3 = end[:2]
        if code == "G5":
            if "P" not in args or "Q" not in args:
                raise GCodeError(number, "G5 needs P and Q")
            if "I" in args or "J" in args:
                if "I" not in args or "J" not in args:
                    raise GCodeError(number, "G5 needs both I and J (or neither, after a G5)")
                c1 = p0 + np.array([args["I"], args["J"]]) * scale
            elif self.last_spline_pq is not None:
                c1 = p0 - self.last_spline_pq
            else:
                raise GCodeError(number, "G5 needs I and J (no previous G5 to continue)")
            pq = np.array([args["P"], args["Q"]]) * scale
            c2 = p3 + pq
            ctrl = np.array([p0, c1, c2, p3])
            self.last_spline_pq = pq
        else:
            if "I" not in args and "J" not in args:
                raise GCodeError(number, "G5.1 needs I and J")
            c1 = p0 + np.array([args.get("I", 0.0), args.get("J", 0.0)]) * scale
            ctrl = np.array([p0, c1, p3])
        self.pos = end
        if np.allclose(ctrl, ctrl[0], atol=1e-12, rtol=0):
            return []
        return [Bezier(start[: self.n], end[: self.n], (0, 1), ctrl, self.feed, number)]


def _arc_extremes(start, end, plane, center, t0, sweep):
    """Start, end and the points where an arc (angles in rad) is extreme along its plane's
    axes: the arc's bounding box (mm), shape (m, 3)."""
    i0, i1, _ = plane
    r = math.hypot(start[i0] - center[0], start[i1] - center[1])
    lo, hi = sorted((t0, t0 + sweep))
    points = [start, end]
    for k in range(math.ceil(lo / (math.pi / 2)), math.floor(hi / (math.pi / 2)) + 1):
        p = start.copy()
        p[i0] = center[0] + r * math.cos(k * math.pi / 2)
        p[i1] = center[1] + r * math.sin(k * math.pi / 2)
        points.append(p)
        if len(points) > 6:
            break
    return np.array(points)


def _unsupported(code: str) -> str:
    if code in _REFUSED_HINT:
        return _REFUSED_HINT[code]
    if code in _CANNED:
        return f"canned cycle {code} is not supported"
    return f"{code} is not supported"


def read_lines(stream, name: str):
    """Yield (line number, text) from a binary stream of UTF-8 (or ASCII) lines.

    A byte-order mark at the start is dropped. Bytes that are not UTF-8 are kept as
    surrogates (``surrogateescape``): inside a comment they are text like any other, outside
    one the block reader refuses them by their byte value."""
    for number, raw in enumerate(stream, start=1):
        if number == 1 and raw.startswith(b"\xef\xbb\xbf"):
            raw = raw[3:]
        yield number, raw.decode("utf-8", errors="surrogateescape").rstrip("\r\n")
