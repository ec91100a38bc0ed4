"""G-code front end: program text -> path segments and stops, in machine coordinates (mm).

    interp = Interpreter(machine)
    for item in interp.run(lines):      # lines: iterable of (line number, text)
        ...                             # segments.Segment or items.Stop

:mod:`cncinterp.program.words` reads each block into its words (LinuxCNC's syntax and modal groups);
this module keeps the modal state (units, distance modes, plane, feed, offsets, path mode)
and runs each block in LinuxCNC's order: :mod:`cncinterp.program.codes` says what its codes do,
:mod:`cncinterp.program.motion` turns its motion into Line, Arc, Bezier and Nurbs segments and
:mod:`cncinterp.program.offsets` keeps the coordinate systems. Inch programs (G20) are converted to
mm here. What a real controller refuses is refused, with its line: :class:`words.GCodeError`
carries the line number and a one-line message.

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
from .bounds import DWELL_LIMIT, feed_refusal
from .codes import (AXIS_USERS, CYCLES, END_M, EVENTS_M, G92_FAMILY, LENGTH_WORDS,
                    R_MOTIONS, event_text, steps_of, unsupported)
from .cutter import CutterComp, comp_block
from .motion import AXES, MotionCodes
from ..stream.items import Event, Stop
from ..stream.segments import Segment
from .offsets import OffsetCodes
from .oword import expand
from .parameters import Parameters
from .polar import POLAR, polar_words
from .words import MOTION_CODES, read_block
from ..stream.errors import GCodeError

INCH = 25.4
#: Largest coordinate, offset, radius or arc-centre distance accepted (mm).
COORDINATE_LIMIT = 1.0e6
#: Feeds above this (mm/min, 16.7 m/s) are read as ``Interpreter.feed_ceiling``.
FEED_LIMIT = 1.0e6
#: G64 R's peak scale is clamped to [PEAK_SCALE_MIN, 1] when R > 0 (LinuxCNC 2.10).
PEAK_SCALE_MIN = 0.1


class Interpreter(MotionCodes, OffsetCodes):
    """Modal G-code interpreter for a machine (config.Machine).

    Positions are kept in machine coordinates (mm) for X, Y, Z; the machine's own axes are
    the first ``machine.n_axes`` of them. ``events`` collects non-motion words,
    ``path_tolerance`` the last G64 P value (mm; None when not given); ``jerk`` whether the
    moves are planned within the axes' jerk limits (False after G64 R0 or less) and
    ``peak_scale`` G64 R's clamped value (None before an R and after R <= 0).

    The program first passes through the macro layer (:func:`oword.expand`: parameters,
    expressions, O-words) with ``params`` (a :class:`parameters.Parameters`, new when None), in
    which LinuxCNC's system parameters are kept current after each block (see
    :mod:`cncinterp.program.offsets`). ``program_dir`` and ``search_path`` are where ``O<name> call``
    looks for ``name.ngc``; with ``block_delete`` lines starting with ``/`` are skipped.
    """

    def __init__(self, machine, params=None, program_dir=None, search_path=(),
                 block_delete=False, exact=False, feed_scale=1.0):
        self.machine = machine
        self.exact = exact              # the run's --exact: G64 P/Q ignored, no corner rounded
        self.feed_scale = feed_scale    # the run's feed override (1.0 = 100 %; not rapids)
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

    def word_mm(self, number, letter, value) -> float:
        """Word ``letter``'s ``value`` (program units) as a length in mm, refused beyond the
        sanity bound (for the words that are lengths only for some codes: G5 and G64 P Q)."""
        mm = value * self.mm_per_unit()
        if abs(mm) > COORDINATE_LIMIT:
            raise GCodeError(number, f"word {letter}{value:g} is beyond the sanity bound of "
                                     f"{COORDINATE_LIMIT:g} mm")
        return mm

    def end_point(self, axes: dict, line: int, machine_coords=False) -> np.ndarray:
        """Machine-coordinate end point (mm) for the axis words given."""
        if self.rotation and not machine_coords and ("X" in axes or "Y" in axes):
            prog = self.to_program(self.pos)          # X Y are in the rotated frame
            for letter, value in axes.items():
                i = self.axis_index(line, letter)
                v = value if letter in ROTARY else value * self.mm_per_unit()
                prog[i] = (self.absolute_angle(line, letter, v, prog[i]) if self.absolute
                           else prog[i] + v)
            target = self.to_machine(prog)
            self.check_travel(line, target[None, :])
            return target
        target = self.pos.tolist()          # floats: numpy's values, without its scalars
        off = [0.0] * self.width if machine_coords else self._offset().tolist()
        scale, absolute = self.mm_per_unit(), self.absolute or machine_coords
        for letter, value in axes.items():
            i = self.axis_index(line, letter)
            v = value if letter in ROTARY else value * scale
            if absolute and self.wrapped:
                v = self.absolute_angle(line, letter, v, target[i] - off[i])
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
        ``oword.expand`` with this interpreter's ``params`` itself); a final Stop closes
        the program."""
        if self.params is None:
            self.params = Parameters()
        if self.machine.parameters and hasattr(self.params, "provide"):
            self.params.provide(self.machine.parameters)
        self._write_parameters(everything=True)
        if not expanded:
            lines = expand(lines, self.params, self.program_dir, self.search_path,
                           self.block_delete)
        yield from self._overridden(self._items(lines))

    def _items(self, lines):
        number = 0
        for number, text in lines:
            if self.ended:
                break
            yield from self.line(number, text)
        if self.nurbs is not None:
            raise GCodeError(self.nurbs.line, "NURBS block (G5.2) not closed with G5.3")
        yield from self.cutter.finish(number)
        yield Stop(line=number, reason="end")

    def _overridden(self, items):
        """``items`` with the run's overrides: G64 P/Q ignored (``exact``) and feeds scaled by
        ``feed_scale`` (rapids keep their speed), refused where the override leaves a feed
        the planner cannot take (bounds.feed_refusal)."""
        if not self.exact and self.feed_scale == 1.0:
            yield from items
            return
        for item in items:
            if isinstance(item, Segment):
                if self.exact:
                    item.blend, item.merge = 0.0, 0.0
                if self.feed_scale != 1.0 and not item.rapid:
                    item.feed *= self.feed_scale
                    reason = feed_refusal(item) if item.feed else None
                    if reason is not None:
                        raise GCodeError(item.line, f"at a feed override of "
                                                    f"{self.feed_scale * 100:g} %, {reason}")
            yield item

    def line(self, number: int, text: str):
        """Segments and stops of one program line (mm), its macros already expanded."""
        block = read_block(number, text)
        if block is None or (block.delete and self.block_delete):
            return []
        steps = steps_of(block)
        self._check_words(block, steps)
        items = self._execute(block, steps)
        self._write_parameters()
        return items

    def _check_words(self, block, steps):
        """Refuse codes and words this interpreter does not run, and values out of bounds."""
        number = block.line
        if steps.refused is not None:
            raise GCodeError(number, unsupported(steps.refused))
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
            if letter in LENGTH_WORDS and abs(value) * (1.0 if letter in ROTARY else scale) \
                    > COORDINATE_LIMIT and not (letter == "R" and steps.path):  # G64 R: a scale
                raise GCodeError(number, f"word {letter}{value:g} is beyond the sanity bound "
                                         f"of {COORDINATE_LIMIT:g} "
                                         f"{'deg' if letter in ROTARY else 'mm'}")

    def _execute(self, block, steps):
        """One block in LinuxCNC's order of execution (``steps``: its ``Steps``); returns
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
        blend = 0.0 if self.motion in CYCLES else self._blend_tolerance()
        for item in items:
            if not isinstance(item, Stop):
                item.blend = blend
                item.merge = self.merge_tolerance if blend != 0.0 else 0.0
                item.jerk = self.jerk
                if self.layout.extra:
                    item.machine_axes = self.layout.letters
        if self.path_mode == "G61.1" and any(not isinstance(i, Stop) for i in items):
            items.append(Stop(number, reason="exact stop"))
        for name in steps.stops:
            items.append(Stop(number, reason=name))
            self.ended = self.ended or name in END_M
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
            self.path_tolerance = self.word_mm(number, "P", words["P"])
            q = words.get("Q")
            if q is not None and q < 0:
                raise GCodeError(number, f"G64 Q (naive CAM tolerance) must not be negative, "
                                         f"got Q{q:g}")
            self.merge_tolerance = None if q is None else self.word_mm(number, "Q", q)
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
        other = "G10" if "G10" in names else motion if motion in R_MOTIONS else None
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
            if name in ("G96", "G97") or name in EVENTS_M:
                self.events.append(Event(number, event_text(name, words)))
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
        users = [n for n in AXIS_USERS if n in names]
        motion = [n for n in names if n in MOTION_CODES and n != "G80"]
        if len(users) + len(motion) > 1:
            both = (users + motion)[:2]
            raise GCodeError(number, f"{both[0]} and {both[1]} both use the axis words")
        if "G10" in names:
            self._g10(number, block.words, axes)
        if G92_FAMILY.intersection(names):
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


def read_lines(stream, name: str):
    """Yield (line number, text) from a binary stream of UTF-8 (or ASCII) lines.

    A byte-order mark at the start is dropped. Bytes that are not UTF-8 are kept as
    surrogates (``surrogateescape``): inside a comment they are text like any other, outside
    one the block reader refuses them by their byte value."""
    for number, raw in enumerate(stream, start=1):
        if number == 1 and raw.startswith(b"\xef\xbb\xbf"):
            raw = raw[3:]
        yield number, raw.decode("utf-8", errors="surrogateescape").rstrip("\r\n")
