"""G-code front end: program text -> path segments and stops, in machine coordinates (mm).

    interp = Interpreter(machine)
    for item in interp.run(lines):      # lines: iterable of (line number, text)
        ...                             # geometry.Segment or interpolate.Stop

:mod:`cncinterp.program.words` reads each block into its words (LinuxCNC's syntax and modal groups);
this module keeps the modal state (units, distance modes, plane, feed, offsets, path mode)
and turns motion into Line, Arc and Bezier segments. Inch programs (G20) are converted to mm
here. What a real controller refuses is refused, with its line: :class:`GCodeError` carries
the line number and a one-line message.

Sanity bound, without travel limits in the machine file: no coordinate, offset or arc word
beyond ``COORDINATE_LIMIT`` (1e6 mm = 1 km). A finite positive feed is never refused for being
large: as LinuxCNC, the axes cap it. Feeds above ``FEED_LIMIT`` (1e6 mm/min) are first taken
as the larger of FEED_LIMIT and the machine's fastest path speed (the norm of its ``vmax``:
no direction allows more), which the planner then caps along each move, so that no number
grows without bound.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.axes import LETTERS, ROTARY, AxisLayout
from .bounds import DWELL_LIMIT, FEED_MIN, TURNS_LIMIT, feed_refusal, weight_refusal
from ..machine.config import WORK_OFFSET_CODES
from ..stream.segments import Arc, Bezier, Line
from .macro import Parameters, expand
from ..stream.items import Event, Stop
from .cutter import CutterComp, comp_block
from .cycles import run_cycle
from .nurbs import Nurbs, NurbsBlock
from .offsets import OffsetCodes, rotate_xy
from .polar import POLAR, polar_words
from .words import MOTION_CODES, read_block
from ..stream.errors import GCodeError

__all__ = ["Event", "GCodeError", "Interpreter", "read_lines"]

INCH = 25.4
AXES = "XYZ"
#: Largest coordinate, offset, radius or arc-centre distance accepted (mm).
COORDINATE_LIMIT = 1.0e6
#: Feeds above this (mm/min, 16.7 m/s) are read as ``Interpreter.feed_ceiling``.
FEED_LIMIT = 1.0e6
#: G64 R's peak scale is clamped to [PEAK_SCALE_MIN, 1] when R > 0 (LinuxCNC 2.10).
PEAK_SCALE_MIN = 0.1
# LinuxCNC's arc tolerances (interp_arc.cc): the radius-format slack and the allowed "spiral"
# of a centre-format arc (absolute, in program units, and relative).
RADIUS_TOLERANCE = {"mm": 0.00127, "inch": 0.00005}
SPIRAL_TOLERANCE = {"mm": 0.02 * math.sqrt(2.0), "inch": 0.002 * math.sqrt(2.0)}
SPIRAL_RELATIVE = 0.001


# Codes accepted; everything else with a G or M letter is refused.
_MOTION = {"G0", "G1", "G2", "G3", "G5", "G5.1", "G5.2", "G5.3"}
_CYCLES = {"G73", "G81", "G82", "G83", "G85", "G86", "G89"}
_NO_OPS = {"G40", "G41", "G42", "G41.1", "G42.1",
           "G49", "G80", "G93", "G94", "G95", "G98", "G99", "G17", "G18", "G19",
           "G20", "G21", "G90", "G91", "G90.1", "G91.1", "G61", "G61.1", "G64", "G43",
           "G43.1", "G53", "G28", "G30", "G28.1", "G30.1", "G92", "G92.1", "G92.2", "G92.3",
           "G52", "G10", "G4", "G96", "G97"} | set(WORK_OFFSET_CODES)
_EVENTS_M = ({"M3", "M4", "M5", "M6", "M7", "M8", "M9", "M48", "M49", "M50", "M51", "M52",
              "M53", "M61", "M62", "M63", "M64", "M65", "M66", "M67", "M68"}
             | {f"M{n}" for n in range(100, 200)})
_STOP_M = {"M0", "M1", "M60"}
_END_M = {"M2", "M30"}
_REFUSED_HINT = {
    "G33": "spindle-synchronised motion (G33) needs a spindle encoder: not supported",
    "G33.1": "rigid tapping (G33.1) needs a spindle encoder: not supported",
    "G84": "tapping cycle G84 is spindle-synchronised: not supported",
    "G74": "tapping cycle G74 is spindle-synchronised: not supported",
    "G76": "threading cycle G76 is spindle-synchronised: not supported",
    "G7": "lathe diameter mode (G7) is not supported: this is an XYZ mill planner",
    "M19": "spindle orientation (M19) is not supported",
    **{f"G38.{k}": "probing (G38.x) needs a machine with a probe: not supported"
       for k in (2, 3, 4, 5)},
}
_ACCEPTED = _MOTION | _CYCLES | _NO_OPS | _EVENTS_M | _STOP_M | _END_M
# Modal codes that set one attribute of the interpreter.
_MODAL_SETTINGS = {
    "G17": ("plane", (0, 1, 2)), "G18": ("plane", (2, 0, 1)), "G19": ("plane", (1, 2, 0)),
    "G20": ("units", "inch"), "G21": ("units", "mm"),
    "G61": ("path_mode", "G61"), "G61.1": ("path_mode", "G61.1"), "G64": ("path_mode", "G64"),
    "G90": ("absolute", True), "G91": ("absolute", False),
    "G90.1": ("arc_absolute", True), "G91.1": ("arc_absolute", False),
    "G93": ("feed_mode", "G93"), "G94": ("feed_mode", "G94"), "G95": ("feed_mode", "G95"),
    "G98": ("retract_mode", "G98"), "G99": ("retract_mode", "G99"),
}
# Motion codes that read R (an arc's radius, a cycle's retract level).
_R_MOTIONS = {"G2", "G3"} | _CYCLES
_CANNED = {"G73", "G76", "G81", "G82", "G83", "G84", "G85", "G86", "G87", "G88", "G89"}
# Words that are lengths or angles (lengths scaled by the units; bounded by COORDINATE_LIMIT).
_LENGTH_WORDS = set("XYZIJKR@ABCUVW")
# Words that codes other than motion take from their block (event M codes keep theirs).
_CONSUMES = {"G4": "P", "G41": "D", "G42": "D", "G41.1": "D", "G42.1": "D",
             "G64": "PQR", "G43": "H", "G10": "LPRXYZ", "G96": "D", "M61": "Q",
             "M62": "P", "M63": "P", "M64": "P", "M65": "P", "M66": "PELQ", "M67": "EQ",
             "M68": "EQ", "M50": "P", "M51": "P", "M52": "P", "M53": "P",
             **{f"M{n}": "PQ" for n in range(100, 200)}}
_WORK_OFFSETS = frozenset(WORK_OFFSET_CODES)
# Codes other than motion that use the axis words.
_AXIS_USERS = ("G10", "G28", "G30", "G52", "G92", "G43.1")
# The codes of _g92_family (offsets.py).
_G92_FAMILY = frozenset({"G92", "G52", "G92.1", "G92.2", "G92.3"})
# The codes _axis_codes acts on besides _AXIS_USERS (G28.1 and G30.1: _store_home).
_AXIS_CODES = frozenset(_AXIS_USERS) | _G92_FAMILY | {"G28.1", "G30.1"}
_TOOL_LENGTH = frozenset({"G43", "G43.1", "G49"})


class _Steps:
    """What ``Interpreter._check_words`` and ``_execute`` do for a block's codes ``g`` and
    ``m`` (in order), worked out once per set of codes: the first code refused (or None),
    the units the words are in (G20 "inch", G21 "mm", else None: the modal units), whether
    E may be given (M66-M68); the feed mode set (the last of G93-G95, or None), a dwell,
    the modal settings in order, whether tool length, path control (G64) and the
    axis-word codes have work, the work offset codes, the motion code, G53, the letters
    other codes take, the stop and end codes in order."""

    __slots__ = ("refused", "units", "takes_e", "feed_mode", "dwell", "modal", "tool_length",
                 "work", "path", "axis_codes", "motion", "g53", "taken", "stops")

    def __init__(self, g, m):
        names = [*g, *m]
        self.refused = next((n for n in names if n not in _ACCEPTED), None)
        self.units = "inch" if "G20" in g else "mm" if "G21" in g else None
        self.takes_e = bool({"M66", "M67", "M68"}.intersection(m))
        modes = [n for n in names if n in ("G93", "G94", "G95")]
        self.feed_mode = modes[-1] if modes else None
        self.dwell = "G4" in names
        self.modal = [_MODAL_SETTINGS[n] for n in names if n in _MODAL_SETTINGS]
        self.tool_length = bool(_TOOL_LENGTH.intersection(g))
        self.work = tuple(_WORK_OFFSETS.intersection(names))
        self.path = "G64" in names
        motions = [n for n in g if n in MOTION_CODES and n != "G80"]
        self.axis_codes = bool(_AXIS_CODES.intersection(g)) or len(motions) > 1
        self.motion = next((n for n in g if n in MOTION_CODES), None)
        self.g53 = "G53" in g
        self.taken = set("FSTN").union(*(_CONSUMES.get(n, "") for n in names))
        self.stops = [n for n in names if n in _STOP_M or n in _END_M]


_STEPS: dict = {}       # (G codes, M codes) -> _Steps


def _steps(block) -> _Steps:
    """The block's _Steps, kept in _STEPS (up to 10 000 sets of codes)."""
    key = (tuple(block.g), tuple(block.m))
    steps = _STEPS.get(key)
    if steps is None:
        steps = _Steps(block.g, block.m)
        if len(_STEPS) < 10_000:
            _STEPS[key] = steps
    return steps


class Interpreter(OffsetCodes):
    """Modal G-code interpreter for a machine (config.Machine).

    Positions are kept in machine coordinates (mm) for X, Y, Z; the machine's own axes are
    the first ``machine.n_axes`` of them. ``events`` collects non-motion words,
    ``path_tolerance`` the last G64 P value (mm; None when not given); ``jerk`` whether the
    moves are planned within the axes' jerk limits (False after G64 R0 or less) and
    ``peak_scale`` G64 R's clamped value (None before an R and after R <= 0).

    The program first passes through the macro layer (:func:`macro.expand`: parameters,
    expressions, O-words) with ``params`` (a :class:`macro.Parameters`, new when None), in
    which LinuxCNC's system parameters are kept current after each block (see
    :mod:`cncinterp.program.offsets`). ``program_dir`` and ``search_path`` are where ``O<name> call``
    looks for ``name.ngc``; with ``block_delete`` lines starting with ``/`` are skipped.
    """

    def __init__(self, machine, params=None, program_dir=None, search_path=(),
                 block_delete=False):
        self.machine = machine
        self.n = machine.n_axes
        self.layout = AxisLayout(machine)
        self.width, self.cols = self.layout.width, self.layout.cols
        #: The axis words this interpreter reads: X Y Z (an axis the machine lacks is
        #: refused where it is used) and the machine's other axes.
        self.axis_letters = frozenset("XYZ" + self.layout.letters)
        self.params = params
        self.program_dir, self.search_path = program_dir, tuple(search_path)
        self.block_delete = block_delete
        self.pos = np.zeros(self.width)  # programs start at the machine origin
        self.units = "mm"
        self.absolute = True
        self.arc_absolute = False
        self.plane = (0, 1, 2)          # G17: (first, second, normal) axis indices
        self.feed_word = None           # F as programmed (program units per minute)
        self.feed_mode = "G94"
        self.spindle_word = None        # S (rev/min)
        self.spindle = "M5"
        self.motion = "G0"             # as grbl; LinuxCNC starts in G80
        self.retract_mode = "G98"
        self.cycle = {}                 # sticky canned-cycle words (program units)
        self.cycle_initial = None       # the cycles' initial level (program units), cycles.py
        self.tool = 0                   # in the spindle (#5400)
        self.selected_tool = 0          # by the last T
        self.path_mode = "G64"
        self.path_tolerance = None
        self.merge_tolerance = None     # G64 Q (mm): how far the band stage may move the path
        self.jerk = True                # G64 R > 0 or no R: within the axes' jmax
        self.peak_scale = None          # G64 R, clamped to [0.1, 1] (unitless)
        self.last_spline_pq = None      # (P, Q) of the previous G5 (mm), for omitted I J
        self.nurbs = None               # the open G5.2 block (nurbs.NurbsBlock)
        self.cutter = CutterComp()      # G41/G42 (cutter.py): offsets the segments
        self.events: list[Event] = []
        self.ended = False
        self._offsets_changed = True
        self._unbounded = bool(np.all(np.isinf(machine.travel_min)) and
                               np.all(np.isinf(machine.travel_max)))
        self._init_offsets(machine)
        #: The largest feed handed on (mm/s): FEED_LIMIT or the fastest path speed the axes
        #: allow in any direction (the norm of vmax), whichever is larger.
        self.feed_ceiling = max(FEED_LIMIT / 60.0, pm.norm(machine.vmax))

    @property
    def feed(self):
        """Feed (mm/s) in the units now in force, as LinuxCNC reads F, at most
        ``feed_ceiling``; None before any F. In G95 F is per spindle revolution (times S);
        in G93 each move's own feed is set from its length once it is built (see
        ``_inverse_time``)."""
        if self.feed_word is None:
            return None
        f = self.feed_word * self.mm_per_unit() / 60.0
        if self.feed_mode == "G95":
            f *= self.spindle_word
        return min(f, self.feed_ceiling)

    def feed_of(self, seg):
        """``seg``'s feed (per s along its length) by LinuxCNC's rule (axes.py): the feed in
        force on the XYZ or UVW length, or F in deg/min on a move of A B C alone."""
        feed = self.feed
        if not self.layout.extra or feed is None:
            return feed
        return min(self.layout.feed_along(seg, feed, feed / self.mm_per_unit()),
                   self.feed_ceiling)

    # -- coordinates -------------------------------------------------------------------
    def mm_per_unit(self) -> float:
        """Millimetres per program unit: 25.4 in G20 (inch), 1 in G21. Cycles, cutter
        compensation and the offset codes scale their words by it."""
        return INCH if self.units == "inch" else 1.0

    def _length(self, number, letter, value) -> float:
        """Word ``letter``'s ``value`` (program units) as a length in mm, refused beyond the
        sanity bound (for the words that are lengths only for some codes: G5 and G64 P Q)."""
        mm = value * self.mm_per_unit()
        if abs(mm) > COORDINATE_LIMIT:
            raise GCodeError(number, f"word {letter}{value:g} is beyond the sanity bound of "
                                     f"{COORDINATE_LIMIT:g} mm")
        return mm

    def _target(self, axes: dict, line: int, machine_coords=False) -> np.ndarray:
        """Machine-coordinate end point (mm) for the axis words given."""
        if self.rotation and not machine_coords and ("X" in axes or "Y" in axes):
            prog = self.to_program(self.pos)          # X Y are in the rotated frame
            for letter, value in axes.items():
                i = self.axis_index(line, letter)
                v = value if letter in ROTARY else value * self.mm_per_unit()
                prog[i] = v if self.absolute else prog[i] + v
            target = self.to_machine(prog)
            self.check_travel(line, target[None, :])
            return target
        target = self.pos.tolist()          # floats: numpy's values, without its scalars
        off = [0.0] * self.width if machine_coords else self._offset().tolist()
        scale, absolute = self.mm_per_unit(), self.absolute or machine_coords
        for letter, value in axes.items():
            i = self.axis_index(line, letter)
            v = value if letter in ROTARY else value * scale
            target[i] = v + off[i] if absolute else target[i] + v
        target = np.array(target)
        self.check_travel(line, target[None, :])
        return target

    def check_travel(self, line: int, points: np.ndarray):
        """Refuse points (mm or deg, machine coordinates, shape (m, width)) outside the
        machine's travel or the sanity bound: a GCodeError naming program line ``line``."""
        if len(points) == 1 and self._inside(points[0]):
            return
        lo, hi = self.machine.travel_min, self.machine.travel_max
        if self._unbounded and float(np.abs(points).max()) <= COORDINATE_LIMIT:
            return
        for i, c in enumerate(self.layout.index):
            a, b = float(points[:, c].min()), float(points[:, c].max())
            unit = "deg" if LETTERS[c] in ROTARY else "mm"
            if a < lo[i] - 1e-9 or b > hi[i] + 1e-9:
                v = a if a < lo[i] - 1e-9 else b
                raise GCodeError(line, f"axis {LETTERS[c]} would move to {v:.10g} {unit}, "
                                       f"outside its travel [{lo[i]:g}, {hi[i]:g}] {unit}")
            if max(-a, b) > COORDINATE_LIMIT:
                raise GCodeError(line, f"axis {LETTERS[c]} would move to {max(-a, b):.10g} "
                                       f"{unit}, beyond the sanity bound of "
                                       f"{COORDINATE_LIMIT:g} {unit}")

    def _inside(self, point) -> bool:
        """Whether one point (mm, shape (width,)) is inside the travel and the sanity bound,
        the tests of ``check_travel`` on floats (its numpy reductions cost more than a line's
        other work)."""
        values = point.tolist()
        values = values[: self.n] if not self.layout.extra else [values[i] for i in
                                                                 self.layout.index]
        for v, lo, hi in zip(values, self.machine.travel_min.tolist(),
                             self.machine.travel_max.tolist()):
            if not (lo - 1e-9 <= v <= hi + 1e-9 and abs(v) <= COORDINATE_LIMIT):
                return False
        return True

    # -- one line ----------------------------------------------------------------------
    def run(self, lines, expanded=False):
        """Yield segments and stops for ``lines`` (iterable of (number, text)), expanded by
        the macro layer one line at a time (unless ``expanded``: the caller ran
        ``macro.expand`` with this interpreter's ``params`` itself); a final Stop closes
        the program."""
        if self.params is None:
            self.params = Parameters()
        if self.machine.parameters and hasattr(self.params, "provide"):
            self.params.provide(self.machine.parameters)
        self._write_parameters(everything=True)
        if not expanded:
            lines = expand(lines, self.params, self.program_dir, self.search_path,
                           self.block_delete)
        number = 0
        for number, text in lines:
            if self.ended:
                break
            yield from self.line(number, text)
        if self.nurbs is not None:
            raise GCodeError(self.nurbs.line, "NURBS block (G5.2) not closed with G5.3")
        yield from self.cutter.finish(number)
        yield Stop(line=number, reason="end")

    def line(self, number: int, text: str):
        """Segments and stops of one program line (mm), its macros already expanded."""
        block = read_block(number, text)
        if block is None or (block.delete and self.block_delete):
            return []
        steps = _steps(block)
        self._check_words(block, steps)
        items = self._execute(block, steps)
        self._write_parameters()
        return items

    def _check_words(self, block, steps):
        """Refuse codes and words this interpreter does not run, and values out of bounds."""
        number = block.line
        if steps.refused is not None:
            raise GCodeError(number, _unsupported(steps.refused))
        scale = (INCH if steps.units == "inch" else 1.0 if steps.units == "mm"
                 else self.mm_per_unit())
        takes_e = steps.takes_e
        for letter, value in block.words.items():
            if not math.isfinite(value):
                raise GCodeError(number, f"word {letter} has a non-finite value")
            if letter in "ABCUVW" and letter not in self.axis_letters:
                raise GCodeError(number, self.missing_axis(letter))
            if letter == "E" and not takes_e:
                raise GCodeError(number, "word E is not supported")
            if letter in _LENGTH_WORDS and abs(value) * (1.0 if letter in ROTARY else scale) \
                    > COORDINATE_LIMIT and not (letter == "R" and steps.path):  # G64 R: a scale
                raise GCodeError(number, f"word {letter}{value:g} is beyond the sanity bound "
                                         f"of {COORDINATE_LIMIT:g} "
                                         f"{'deg' if letter in ROTARY else 'mm'}")

    def _execute(self, block, steps):
        """One block in LinuxCNC's order of execution (``steps``: its ``_Steps``); returns
        its segments and stops."""
        number, words = block.line, block.words
        items = []
        if steps.feed_mode is not None:    # feed mode first: F is read in it
            self.feed_mode = steps.feed_mode
        self._settings(block)
        if steps.dwell:
            items.append(self._dwell(number, words))
        for attr, value in steps.modal:    # plane, units, path mode, distance modes
            setattr(self, attr, value)
        comp_block(self.cutter, self, block)
        if self.cutter.active and self.plane[:2] != (0, 1) and self.rotation:
            raise GCodeError(number, "cutter radius compensation in G18 in a rotated coordinate "
                                     "system (G10 L2 R) is not supported")
        axes = {k: v for k, v in words.items() if k in self.axis_letters}
        if steps.tool_length:
            self._tool_length(number, block.g, words, axes if "G43.1" in block.g else {})
        for code in steps.work:            # one at most (one modal group)
            self._select_work(number, code)
        if steps.path:
            self._path_control(number, block.g, words)
        consumed = steps.axis_codes and self._axis_codes(block, axes, items)
        self._moves(block, consumed, items, steps)
        blend = 0.0 if self.motion in _CYCLES else self._blend_tolerance()
        for item in items:
            if not isinstance(item, Stop):
                item.blend = blend
                item.merge = self.merge_tolerance if blend != 0.0 else 0.0
                item.jerk = self.jerk
        if self.path_mode == "G61.1" and any(not isinstance(i, Stop) for i in items):
            items.append(Stop(number, reason="exact stop"))
        for name in steps.stops:
            items.append(Stop(number, reason=name))
            self.ended = self.ended or name in _END_M
        return self.cutter.process(items)

    def _dwell(self, number, words):
        p = words.get("P")
        if p is None:
            raise GCodeError(number, "G4 dwell needs P (seconds)")
        return self.dwell(number, p)

    def dwell(self, number, p):
        """The Stop of a dwell of ``p`` s on line ``number`` (G4 and the cycles' P), refused
        when negative or beyond DWELL_LIMIT."""
        if p < 0:
            raise GCodeError(number, "negative dwell time")
        if not p <= DWELL_LIMIT:
            raise GCodeError(number, f"dwell P{p:g} is beyond the sanity bound of "
                                     f"{DWELL_LIMIT:g} s")
        return Stop(number, hold=float(p), reason="dwell")

    def _path_control(self, number, names, words):
        if "G64" in names and "P" in words:
            if words["P"] < 0:
                raise GCodeError(number, f"G64 P (path tolerance) must not be negative, got "
                                         f"P{words['P']:g}")
            self.path_tolerance = self._length(number, "P", words["P"])
            q = words.get("Q")
            if q is not None and q < 0:
                raise GCodeError(number, f"G64 Q (naive CAM tolerance) must not be negative, "
                                         f"got Q{q:g}")
            self.merge_tolerance = None if q is None else self._length(number, "Q", q)
        elif "G64" in names:
            self.path_tolerance = None
            self.merge_tolerance = None
        if "G64" in names and "R" in words:
            self._planner_mode(number, names, words)

    def _planner_mode(self, number, names, words):
        """G64 R as LinuxCNC 2.10 reads it (unitless): R <= 0 plans the following moves
        without the axes' jerk limits, R > 0 within them, its peak scale clamped to
        [PEAK_SCALE_MIN, 1]. Refused on a line where another code reads R too."""
        axes = any(a in words for a in AXES)
        motion = next((n for n in names if n in MOTION_CODES and n != "G80"),
                      self.motion if axes else None)
        other = "G10" if "G10" in names else motion if motion in _R_MOTIONS else None
        if other is not None:
            raise GCodeError(number, f"word R is ambiguous on a line with both G64 and {other}: "
                                     f"put them on separate lines")
        r = words["R"]
        self.jerk = r > 0
        self.peak_scale = min(max(r, PEAK_SCALE_MIN), 1.0) if r > 0 else None

    def _settings(self, block):
        """F, S, T and the event codes, in LinuxCNC's order of execution."""
        number, words = block.line, block.words
        if "F" in words:
            f = words["F"]
            if f < 0:
                raise GCodeError(number, f"negative feed F{f:g}")
            self.feed_word = f
        if "S" in words:
            if words["S"] < 0:
                raise GCodeError(number, f"negative spindle speed S{words['S']:g}")
            self.spindle_word = words["S"]
            self.events.append(Event(number, f"S{words['S']:g}"))
        if "T" in words:
            t = words["T"]
            if t < 0 or t != int(t):
                raise GCodeError(number, f"tool number T{t:g} must be a whole number >= 0")
            self.events.append(Event(number, f"T{t:g}"))
        for name in block.g + block.m:
            if name in ("G96", "G97") or name in _EVENTS_M:
                self.events.append(Event(number, _event_text(name, words)))
            if name in ("M3", "M4", "M5"):
                self.spindle = name
        if "T" in words:                  # T selects, M6 (after it on any line) changes
            self.selected_tool = int(words["T"])
        if "M6" in block.m:
            self.tool = self.selected_tool
        if "M61" in block.m:
            q = words.get("Q")
            if q is None or q < 0 or q != int(q):
                raise GCodeError(number, "M61 needs Q, a whole tool number >= 0")
            self.tool = int(q)

    def _axis_codes(self, block, axes, items) -> bool:
        """The codes other than motion that use axis words (G10, G28, G30, G52, G92,
        G43.1) and the offset codes without them. Returns True when one of them took this
        block's axis words."""
        number, names = block.line, block.g
        users = [n for n in _AXIS_USERS if n in names]
        motion = [n for n in names if n in MOTION_CODES and n != "G80"]
        if len(users) + len(motion) > 1:
            both = (users + motion)[:2]
            raise GCodeError(number, f"{both[0]} and {both[1]} both use the axis words")
        if "G10" in names:
            self._g10(number, block.words, axes)
        if _G92_FAMILY.intersection(names):
            self._g92_family(number, names, axes)
        self._store_home(names)
        for name in ("G28", "G30"):
            if name in names:
                items.extend(self._home(number, name, axes))
        return bool(users)

    def _moves(self, block, consumed, items, steps):
        number, words = block.line, block.words
        g53, motion_code = steps.g53, steps.motion
        args = {k: v for k, v in words.items() if k not in steps.taken}
        if consumed:
            args = {k: v for k, v in args.items() if k not in self.axis_letters}
        if motion_code == "G80":
            self.motion = None            # cancels the modal motion (and a canned cycle)
            self.cycle_initial = None
            motion_code = None
        if not POLAR.isdisjoint(args):    # @ and ^ -> X Y (polar.py)
            code = "G53" if g53 else None if consumed else motion_code or self.motion
            args = polar_words(number, code, args, self.program_position()[:2],
                               self.absolute)
        if self.nurbs is not None and motion_code not in (None, "G5.2", "G5.3"):
            raise GCodeError(number, f"{motion_code} inside a NURBS block: close it with G5.3 "
                                     f"first")
        if motion_code is not None:
            if self.motion != motion_code:
                self.cycle = {}
            self.motion = motion_code
            items.extend(self._motion(number, motion_code, args, g53))
        elif args:
            if g53 and self.motion not in ("G0", "G1"):
                raise GCodeError(number, "G53 needs G0 or G1")
            if self.motion is None:
                raise GCodeError(number, f"axis words without an active motion mode "
                                         f"({' '.join(sorted(args))})")
            items.extend(self._motion(number, self.motion, args, g53))
        if self.feed_mode == "G93":
            self._inverse_time(number, words, items)
        self._check_durations(number, items)

    def _inverse_time(self, number, words, items):
        """G93: each feed move of the block takes 1/F minutes (F needed on its line)."""
        feeds = [i for i in items if not isinstance(i, Stop) and not i.rapid]
        if feeds and "F" not in words:
            raise GCodeError(number, "inverse time feed (G93) needs F on every feed move")
        if feeds and words["F"] == 0:
            raise GCodeError(number, "inverse time feed (G93) with F0")
        for seg in feeds:       # all axes: the move takes 1/F min (seg.length: mm and deg)
            seg.feed = min(seg.length * words["F"] / 60.0, self.feed_ceiling)

    def _check_durations(self, number, items):
        """Refuse a feed move too slow for the planner (``feed_refusal``)."""
        for seg in items:
            if isinstance(seg, Stop) or seg.rapid or not seg.feed:
                continue
            reason = feed_refusal(seg)
            if reason is not None:
                mode = " (inverse time)" if self.feed_mode == "G93" else ""
                raise GCodeError(number, f"F{self.feed_word:g}{mode}: {reason}")

    def _blend_tolerance(self):
        """Corner tolerance in force (mm): 0 in G61/G61.1, G64 P's value, or None for G64
        without P (the command line's --tolerance then applies)."""
        if self.path_mode in ("G61", "G61.1"):
            return 0.0
        return self.path_tolerance

    # -- moves -------------------------------------------------------------------------
    def _home(self, number, name, axes):
        """G28/G30: rapid through the optional intermediate point to the home position."""
        home = (self.home if name == "G28" else self.home_g30).copy()
        items = []
        if axes:
            mid = self._target(axes, number)
            items.extend(self.straight_to(number, mid, rapid=True))
            end = self.pos.copy()
            for letter in axes:
                end[LETTERS.index(letter)] = home[LETTERS.index(letter)]
        else:
            end = home
        items.extend(self.straight_to(number, end, rapid=True))
        return items

    def _check_feed(self, number):
        if self.feed_mode == "G95" and not self.spindle_word:
            raise GCodeError(number, "feed per revolution (G95) needs a spindle speed S")
        if self.feed_word is None:
            raise GCodeError(number, "feed move with no feed rate set (F)")
        if self.feed == 0 and self.feed_mode != "G93":
            raise GCodeError(number, "feed move with a zero feed rate")
        if self.feed_mode != "G93" and self.feed * 60.0 < FEED_MIN:
            per_rev = f" at S{self.spindle_word:g}" if self.feed_mode == "G95" else ""
            raise GCodeError(number, f"feed F{self.feed_word:g}{per_rev} ({self.feed * 60.0:.3g} "
                                     f"mm/min) is below the least feed of {FEED_MIN:g} mm/min")

    def straight_to(self, number, target, rapid):
        """The straight move (G0 when ``rapid``, else G1 at the feed in force) of program line
        ``number`` from the current position to ``target`` (mm, machine coordinates, shape
        (width,), already checked against the travel): ``[Line]``, or ``[]`` when it does
        not move. The position becomes ``target``."""
        if not rapid:
            self._check_feed(number)
        start = self.pos.copy()
        self.pos = target
        if self.layout.extra:
            if float(np.max(np.abs(target - start))) <= 1e-12:
                return []
            seg = Line(start[self.cols], target[self.cols], self.feed or 0.0, number, rapid=rapid)
            if not rapid:               # a rapid carries the feed in force, as on XYZ
                seg.feed = self.feed_of(seg)
            return [seg]
        (x0, y0, z0), (x1, y1, z1) = start.tolist(), target.tolist()
        if max(abs(x0 - x1), abs(y0 - y1), abs(z0 - z1)) <= 1e-12:
            return []
        return [Line(start[: self.n], target[: self.n], self.feed or 0.0, number, rapid=rapid)]

    def _motion(self, number, code, args, machine_coords):
        if code in _CYCLES:
            if machine_coords:
                raise GCodeError(number, "G53 needs G0 or G1")
            return run_cycle(self, number, code, args)
        self.cycle_initial = None         # a motion that is not a cycle ends the series
        axes = {k: v for k, v in args.items() if k in self.axis_letters}
        if machine_coords and code not in ("G0", "G1"):
            raise GCodeError(number, "G53 needs G0 or G1")
        if machine_coords and not self.absolute:
            raise GCodeError(number, "G53 is not allowed with G91")
        other = sorted(set(axes) - set("XYZ"))
        if other and self.cutter.active:
            raise GCodeError(number, f"axis {other[0]} moving with cutter radius compensation "
                                     f"on is not supported")
        extra = set(args) - self.axis_letters
        if code in ("G0", "G1"):
            if extra:
                raise GCodeError(number, f"word {sorted(extra)[0]} has no meaning with {code}")
            target = self._target(axes, number, machine_coords)
            return self.straight_to(number, target, rapid=(code == "G0"))
        self._check_feed(number)
        if code in ("G5.2", "G5.3"):
            return self._nurbs(number, code, args)
        if code in ("G2", "G3"):
            return self._arc(number, code, args)
        return self._spline(number, code, args)

    def _arc(self, number, code, args):
        i0, i1, i2 = self.plane
        names = AXES[i0] + AXES[i1]
        offset_letters = {0: "I", 1: "J", 2: "K"}
        allowed = self.axis_letters | {"R", "P", offset_letters[i0], offset_letters[i1]}
        extra = set(args) - allowed
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code} "
                                     f"in this plane")
        axes = {k: v for k, v in args.items() if k in self.axis_letters}
        if not (self.has_axis(i0) and self.has_axis(i1)):
            raise GCodeError(number, f"arc plane {names} needs an axis this machine lacks")
        if self.rotation and self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} in the {names} plane in a rotated coordinate "
                                     f"system (G10 L2 R) is not supported: the rotation about Z "
                                     f"turns the arc out of the {names} plane")
        start = self.pos.copy()
        end = self._target(axes, number)
        turns = args.get("P", 1)
        if turns != int(turns) or turns < 1:
            raise GCodeError(number, f"P (turns) must be a positive integer, got {turns:g}")
        if turns > TURNS_LIMIT:
            raise GCodeError(number, f"P{turns:g} (turns) is beyond the sanity bound of "
                                     f"{TURNS_LIMIT:g} turns")
        scale = self.mm_per_unit()
        a0, b0, a1, b1 = start[i0], start[i1], end[i0], end[i1]
        ccw = code == "G3"
        if "R" in args:
            if offset_letters[i0] in args or offset_letters[i1] in args:
                raise GCodeError(number, "arc with both R and I/J/K")
            ca, cb = self._r_centre(number, args["R"] * scale, (a0, b0), (a1, b1), ccw)
        else:
            if offset_letters[i0] not in args and offset_letters[i1] not in args:
                raise GCodeError(number, f"{code} needs I/J/K or R")
            offsets = (args.get(offset_letters[i0], 0.0) * scale,
                       args.get(offset_letters[i1], 0.0) * scale)
            ca, cb = self._ijk_centre(number, offsets, (a0, b0), (a1, b1))
        t0 = pm.atan2(b0 - cb, a0 - ca)
        t1 = pm.atan2(b1 - cb, a1 - ca)
        if ccw:
            sweep = (t1 - t0) % (2 * math.pi)
        else:
            sweep = -((t0 - t1) % (2 * math.pi))
        if abs(sweep) < 1e-12 or pm.hypot(a1 - a0, b1 - b0) < 1e-9:
            sweep = 2 * math.pi if ccw else -2 * math.pi
            if "R" in args:
                raise GCodeError(number, "R-format arc cannot be a full circle")
        sweep += (turns - 1) * (2 * math.pi if ccw else -2 * math.pi)
        self.check_travel(number, _arc_extremes(start, end, self.plane, (ca, cb), t0, sweep))
        self.pos = end
        plane2 = (i0, i1)
        seg = Arc(start[self.cols], end[self.cols], plane2, (ca, cb), sweep, self.feed, number)
        if not self.has_axis(i2) and abs(end[i2] - start[i2]) > 0:
            raise GCodeError(number, "helical arc needs an axis this machine lacks")
        if self.layout.extra:
            seg.feed = self.feed_of(seg)
        return [seg]

    def _r_centre(self, number, r, p0, p1, ccw):
        """Centre (mm, in the plane) of an R-format arc of signed radius ``r`` (mm)."""
        (a0, b0), (a1, b1) = p0, p1
        chord = pm.hypot(a1 - a0, b1 - b0)
        if chord < 1e-12:
            raise GCodeError(number, "R-format arc with start equal to end "
                                     "(a full circle needs I/J/K)")
        half = chord / 2.0
        tol = RADIUS_TOLERANCE[self.units] * self.mm_per_unit()
        if half > abs(r) + tol:
            raise GCodeError(number, f"arc radius {abs(r):g} mm is too small for a "
                                     f"chord of {chord:g} mm")
        h = math.sqrt(max(r * r - half * half, 0.0))
        ma, mb = (a0 + a1) / 2.0, (b0 + b1) / 2.0
        ua, ub = (a1 - a0) / chord, (b1 - b0) / chord
        # Centre to the left of the chord for a short CCW arc (or a long CW one).
        side = 1.0 if (ccw == (r > 0)) else -1.0
        return ma - side * h * ub, mb + side * h * ua

    def _ijk_centre(self, number, offsets, p0, p1):
        """Centre (mm, in the plane) of a centre-format arc, checked against LinuxCNC's
        radius and spiral tolerances; ``offsets`` (mm) are I J K in the plane's order."""
        (a0, b0), (a1, b1) = p0, p1
        scale = self.mm_per_unit()
        i0, i1, _ = self.plane
        if self.arc_absolute:
            centre = self.to_program(self.pos)
            centre[i0], centre[i1] = offsets
            centre = self.to_machine(centre)
            ca, cb = centre[i0], centre[i1]
        else:
            offsets = self._rotated(offsets)
            ca, cb = a0 + offsets[0], b0 + offsets[1]
        r0 = pm.hypot(a0 - ca, b0 - cb)
        r1 = pm.hypot(a1 - ca, b1 - cb)
        if r0 < RADIUS_TOLERANCE[self.units] * scale:
            raise GCodeError(number, "arc radius is zero (centre at the start point)")
        spiral = SPIRAL_TOLERANCE[self.units] * scale
        err = abs(r1 - r0)
        if err > 100 * spiral or (err > spiral and err / max(r0, r1) > SPIRAL_RELATIVE):
            raise GCodeError(number, f"radius to end of arc ({r1:.6g} mm) differs from "
                                     f"radius to start ({r0:.6g} mm)")
        return ca, cb

    def _rotated(self, xy):
        """An XY vector (mm) of the program frame in machine axes (the active rotation)."""
        if not self.rotation:
            return np.asarray(xy, float)
        return rotate_xy(np.array([xy[0], xy[1], 0.0]), self.rotation)[:2]

    def _nurbs(self, number, code, args):
        """G5.2 collects control points (the plane's two axis words: X Y in G17, X Z in G18,
        Y Z in G19; weight P, order L on the first line); G5.3 closes the block into one
        :class:`nurbs.Nurbs` segment (mm) in that plane, as LinuxCNC master's convert_nurbs."""
        i0, i1, _ = self.plane
        first, second = AXES[i0], AXES[i1]
        if self.nurbs is not None and self.nurbs.plane != self.plane:
            raise GCodeError(number, "plane changed inside a NURBS block (G5.2)")
        if not (self.has_axis(i0) and self.has_axis(i1)):
            raise GCodeError(number, f"{code} in the {first}{second} plane needs an axis this "
                                     f"machine lacks")
        if self.rotation and self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} in the {first}{second} plane in a rotated "
                                     f"coordinate system (G10 L2 R) is not supported")
        if not self.absolute:
            raise GCodeError(number, "NURBS (G5.2) with incremental distances (G91) is not "
                                     "supported")
        extra = set(args) - ({first, second, "P", "L"} if code == "G5.2" else set())
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code}"
                                     + ("" if extra - set(AXES) else " in this plane"))
        if code == "G5.3":
            return self._close_nurbs(number)
        point = f"a NURBS control point needs both {first} and {second}"
        if (first in args) != (second in args):
            raise GCodeError(number, point)
        weight = args.get("P", 1.0)
        if weight <= 0:
            raise GCodeError(number, f"NURBS weight P must be positive, got P{weight:g}")
        if self.nurbs is None:
            order = args.get("L", 3)
            if order != int(order) or order < 2:
                raise GCodeError(number, f"NURBS order L must be a whole number >= 2, got "
                                         f"L{order:g}")
            start = self.program_position()[[i0, i1]]
            self.nurbs = NurbsBlock(number, start, weight if first not in args else 1.0,
                                    int(order), self.plane)
            if first not in args:
                return []
        elif "L" in args:
            raise GCodeError(number, "NURBS order L belongs on the G5.2 line")
        if first not in args:
            raise GCodeError(number, point)
        reason = weight_refusal(weight, self.nurbs.weights)
        if reason is not None:
            raise GCodeError(number, reason)
        self.nurbs.add(np.array([args[first], args[second]]), weight)
        return []

    def _close_nurbs(self, number):
        block, self.nurbs, self.motion = self.nurbs, None, None
        if block is None:
            raise GCodeError(number, "G5.3 without an open NURBS block (G5.2)")
        if len(block.points) < block.order:
            raise GCodeError(number, f"NURBS of order {block.order} needs at least "
                                     f"{block.order} control points, got {len(block.points)}")
        i0, i1, i2 = self.plane
        points = np.zeros((len(block.points), self.width))
        points[:, [i0, i1]] = np.array(block.points) * self.mm_per_unit()
        points = self.to_machine(points)[:, [i0, i1]]
        start = self.pos.copy()
        end = start.copy()
        end[[i0, i1]] = points[-1]
        reach = np.zeros((len(points), self.width))
        reach[:, [i0, i1]], reach[:, i2] = points, end[i2]
        self.check_travel(number, reach)
        self.pos = end
        return [Nurbs(start[self.cols], end[self.cols], (i0, i1), points, block.weights,
                      block.order, self.feed, number)]

    def _spline(self, number, code, args):
        if self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} is only defined in the XY plane (G17)")
        allowed = set("XY") | ({"I", "J", "P", "Q"} if code == "G5" else {"I", "J"})
        extra = set(args) - allowed
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code}")
        scale = self.mm_per_unit()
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
                c1 = p0 + self._rotated((args["I"] * scale, args["J"] * scale))
            elif self.last_spline_pq is not None:
                c1 = p0 - self.last_spline_pq
            else:
                raise GCodeError(number, "G5 needs I and J (no previous G5 to continue)")
            pq = self._rotated((self._length(number, "P", args["P"]),
                                self._length(number, "Q", args["Q"])))
            c2 = p3 + pq
            ctrl = np.array([p0, c1, c2, p3])
            self.last_spline_pq = pq
        else:
            if "I" not in args and "J" not in args:
                raise GCodeError(number, "G5.1 needs I and J")
            c1 = p0 + self._rotated((args.get("I", 0.0) * scale, args.get("J", 0.0) * scale))
            ctrl = np.array([p0, c1, p3])
        self.pos = end
        if np.allclose(ctrl, ctrl[0], atol=1e-12, rtol=0):
            return []
        return [Bezier(start[self.cols], end[self.cols], (0, 1), ctrl, self.feed, number)]


def _event_text(name, words):
    """An event code with the words it owns: ``M62 P1``, ``M66 P0 L3 Q5``, ``G96 D2000``."""
    letters = _CONSUMES.get(name, "")
    if name == "G96":
        letters = "SD"
    own = " ".join(f"{k}{words[k]:g}" for k in sorted(letters) if k in words)
    return f"{name} {own}" if own else name


def _arc_extremes(start, end, plane, center, t0, sweep):
    """Start, end and the points where an arc (angles in rad) is extreme along its plane's
    axes: the arc's bounding box (mm), shape (m, 3)."""
    i0, i1, _ = plane
    r = pm.hypot(start[i0] - center[0], start[i1] - center[1])
    lo, hi = sorted((t0, t0 + sweep))
    points = [start, end]
    for k in range(math.ceil(lo / (math.pi / 2)), math.floor(hi / (math.pi / 2)) + 1):
        p = start.copy()
        p[i0] = center[0] + r * pm.cos(k * math.pi / 2)
        p[i1] = center[1] + r * pm.sin(k * math.pi / 2)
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
