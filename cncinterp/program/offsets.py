"""Coordinate systems, tool table and LinuxCNC's system parameters, for the interpreter.

In LinuxCNC's order (emccanon.cc): machine position = Rz(rotation) (program position x
units + G92/G52 offset) + work offset + tool offset. The work offset and the rotation about Z
(degrees, counter-clockwise, around the system's origin) belong to the coordinate system
(G54..G59.3, set by the machine file or G10 L2/L20 with R); the tool offset (G43 H from the
tool table, G43.1 given directly; G10 L1/L10/L11 write the table) is not rotated. Everything
here is kept in mm (A B C in degrees), in machine axes X Y Z, or X Y Z A B C U V W on a machine
with an axis beyond Z (axes.AxisLayout.width); the system parameters are written in program
units (mm or inch; A B C and rotations in degrees) after each block, one per axis of that
width (the last digit of each block counts the axes X = 1 .. W = 9):

    5021-5029  machine position (the G53 coordinates; #<_abs_x> .. #<_abs_w>)
    5161-5169  G28 home          5181-5189  G30 home          5210  G92 applied (1/0)
    5211-5219  G92/G52 offset    5220  coordinate system (1 = G54 .. 9 = G59.3)
    5221-5389  G54..G59.3 offsets, 20 apart (5230, 5250, .. their rotations)
    5400  current tool   5401-5409  its tool-table offsets (not G43's)   5410  its diameter
    5420-5428  current position

Selecting a coordinate system reads its offsets and rotation back from the parameters (a
program may write ``#5221`` itself), as LinuxCNC does.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.axes import LETTERS, AxisLayout
from ..machine.config import PRESETS, WORK_OFFSET_CODES
from ..stream.errors import GCodeError

#: Parameter of G54's X offset; system k (0 = G54) is 20 further on per k, its rotation at +9.
G54_PARAMETER = 5221
ROTATION_SLOT = 9


def wrap_angle(degrees: float) -> float:
    """``degrees`` taken modulo 360, in [0, 360): what a wrapped rotary axis shows."""
    wrapped = degrees % 360.0
    return 0.0 if wrapped >= 360.0 else wrapped


def unwrap_angle(word: float, current: float) -> float:
    """The end (deg) of a G90 move of a wrapped rotary axis from ``current`` (deg, unwrapped)
    for the axis word ``word`` (-360 < word < 360), as LinuxCNC's unwrap_rotary: the angle
    ``|word|`` modulo 360 reached in the direction of the word's sign (A-10 turns the negative
    way to 350), at most one turn; where the axis already is, it does not move."""
    end = math.floor(current / 360.0) * 360.0 + abs(word)
    if math.copysign(1.0, word) > 0.0:
        return end + 360.0 if end < current else end
    return end - 360.0 if end > current else end


def rotate_xy(v: np.ndarray, degrees: float) -> np.ndarray:
    """``v`` (shape (3,) or (m, 3), mm) turned by ``degrees`` about Z (counter-clockwise);
    ``v`` itself when ``degrees`` is 0, so an unrotated system costs no rounding."""
    if degrees == 0.0:
        return v
    s, c = pm.sin_cos(math.radians(degrees))
    out = np.array(v, float)
    x, y = out[..., 0].copy(), out[..., 1].copy()
    out[..., 0], out[..., 1] = c * x - s * y, s * x + c * y
    return out


class Tool:
    """A tool-table entry: ``offset`` (mm, X Y Z[ A B C U V W], ``width`` long; Z is the
    length), ``diameter`` (mm) and ``other``, the offsets of axes beyond Z that the vector
    lacks ({"A": value, ...}, from --tool-table)."""

    def __init__(self, offset=None, diameter=0.0, other=None, width=3):
        self.offset = np.zeros(width) if offset is None else np.asarray(offset, float)
        self.diameter = float(diameter)
        self.other = dict(other or {})


def tool_table(machine) -> dict:
    """The machine's tools: number -> Tool (lengths along Z, X Y offsets and diameters in
    mm; the X Y and other axes' offsets come from --tool-table, tooltable.py: those of the
    machine's axes in the offset vector, the rest in ``other``)."""
    layout = AxisLayout(machine)
    table = {}
    for number, length in machine.tool_lengths.items():
        offset = np.zeros(layout.width)
        offset[2] = length
        table[number] = Tool(offset)
    for number, entry in getattr(machine, "tools", {}).items():
        offset = np.zeros(layout.width)
        offset[:3] = entry.get("x", 0.0), entry.get("y", 0.0), entry.get("length", 0.0)
        other = dict(entry.get("other") or {})
        for letter in [k for k in other if k in layout.letters]:
            offset[LETTERS.index(letter)] = other.pop(letter)
        table[number] = Tool(offset, entry.get("diameter", 0.0), other)
    return table


class OffsetCodes:
    """Mixin of :class:`interpreter.Interpreter`: G10, G43/G43.1/G49, G52, G92 family, G5x
    selection, G28.1/G30.1 and the system parameters. Needs ``pos``, ``n``, ``mm_per_unit()``,
    ``params`` (a parameters.Parameters or dict-like, or None)."""

    def _init_offsets(self, machine):
        w, cols = self.width, self.cols
        self.work = "G54"
        self.work_offsets = {code: np.zeros(w) for code in WORK_OFFSET_CODES}
        self.rotations = {code: 0.0 for code in WORK_OFFSET_CODES}    # degrees about Z
        for code, value in machine.work_offsets.items():
            self.work_offsets[code][cols] = value
        self.g92 = np.zeros(w)            # applied G92/G52 offset (mm)
        self.g92_saved = np.zeros(w)      # parameters 5211-5219 (G92.2 keeps them)
        self.g92_on = False
        self.tool_offset = np.zeros(w)
        self.tools = tool_table(machine)
        self._params_tool = 0             # the tool whose entry #5401-#5410 show
        self.home = np.zeros(w)
        self.home[cols] = machine.home
        self.home_g30 = np.zeros(w)
        self.home_g30[cols] = machine.home_g30
        #: The indices (of LETTERS) of the wrapped rotary axes (config.Machine.wrapped).
        self.wrapped = tuple(LETTERS.index(a.upper()) for a, on in
                             zip(machine.axes, machine.wrapped) if on)

    def axis_scales(self):
        """Machine units per program unit of each axis (axes.AxisLayout.scales): a float
        on an XYZ machine, else an array with 1 for A B C."""
        return self.layout.scales(self.mm_per_unit())

    def word_scale(self, i) -> float:
        """Machine units (mm, or deg for A B C) per program unit of the axis at index ``i``."""
        return 1.0 if 3 <= i < 6 else self.mm_per_unit()

    def has_axis(self, i) -> bool:
        """Whether the machine has the axis at index ``i`` (of LETTERS)."""
        return i in self.layout.index

    def missing_axis(self, letter) -> str:
        """The message for a word of axis ``letter`` that the machine lacks, naming the
        machine (its preset or file)."""
        name = self.machine.name
        low = letter.lower()
        if name in PRESETS:
            return (f"axis {letter} is not on this machine (preset {name}): give a machine "
                    f"file with [axes.{low}]")
        where = f"machine file {name}" if name else "this machine"
        return f"axis {letter} is not on {where} (add [axes.{low}] to it)"

    def _offset(self) -> np.ndarray:
        """Machine minus program position (mm), per axis X Y Z, of an unrotated system."""
        return self.work_offsets[self.work] + self.g92 + self.tool_offset

    @property
    def rotation(self) -> float:
        """Rotation of the active coordinate system about Z (degrees)."""
        return self.rotations[self.work]

    def to_machine(self, prog: np.ndarray) -> np.ndarray:
        """Program coordinates (mm; shape (3,) or (m, 3)) -> machine coordinates (mm)."""
        if self.rotations[self.work] == 0.0:
            return prog + self._offset()
        return (rotate_xy(prog + self.g92, self.rotations[self.work])
                + self.work_offsets[self.work] + self.tool_offset)

    def to_program(self, machine: np.ndarray) -> np.ndarray:
        """Machine coordinates (mm) -> program coordinates (mm), the inverse of to_machine."""
        if self.rotations[self.work] == 0.0:
            return machine - self._offset()
        return rotate_xy(machine - self.work_offsets[self.work] - self.tool_offset,
                         -self.rotations[self.work]) - self.g92

    def _in_system(self, code, tool=True) -> np.ndarray:
        """The current point in system ``code``'s rotated frame before G92 (mm): what the
        program position plus the G92 offset would be there (LinuxCNC's
        find_current_in_system, with G92 added back; ``tool=False``: the spindle nose,
        find_current_in_system_without_tlo)."""
        base = self.work_offsets[code] + self.tool_offset if tool else self.work_offsets[code]
        return rotate_xy(self.pos - base, -self.rotations[code])

    def program_position(self) -> np.ndarray:
        """The current position in program coordinates and units (as #5420-5422[-5428])."""
        return self.to_program(self.pos) / self.axis_scales()

    # -- system parameters ----------------------------------------------------------
    def _write_parameters(self, everything=False):
        p = self.params
        if p is None:
            return
        s = self.mm_per_unit()
        fast = getattr(p, "numbered", None)       # parameters.Parameters: its list directly
        if fast is None:
            fast = p
        pos = self.pos.tolist()
        if self.layout.extra:
            self._write_all_axes(fast)
        else:
            if self.rotations[self.work] == 0.0:     # program_position's values, on floats
                off = self._offset().tolist()
                x, y, z = [(q - o) / s for q, o in zip(pos, off)]
            else:
                x, y, z = self.program_position().tolist()
            fast[5420], fast[5421], fast[5422] = x, y, z
            fast[5021], fast[5022], fast[5023] = [q / s for q in pos]
        fast[5400] = float(self.tool)
        if not (everything or self._offsets_changed or self.tool != self._params_tool):
            return
        self._offsets_changed, self._params_tool = False, self.tool
        scales = self.axis_scales().tolist() if self.layout.extra else [s] * self.width
        for k, code in enumerate(WORK_OFFSET_CODES):
            for i, si in enumerate(scales):
                p[G54_PARAMETER + 20 * k + i] = float(self.work_offsets[code][i] / si)
            p[G54_PARAMETER + 20 * k + ROTATION_SLOT] = float(self.rotations[code])
        loaded = self.tools.get(self.tool) or Tool(width=self.width)   # as LinuxCNC
        for i, si in enumerate(scales):
            p[5161 + i] = float(self.home[i] / si)
            p[5181 + i] = float(self.home_g30[i] / si)
            p[5211 + i] = float(self.g92_saved[i] / si)
            p[5401 + i] = float(loaded.offset[i] / si)
        p[5410] = float(loaded.diameter / s)
        p[5210] = 1.0 if self.g92_on else 0.0
        p[5220] = float(WORK_OFFSET_CODES.index(self.work) + 1)

    def _write_all_axes(self, fast):
        """#5420-#5428 (program position) and #5021-#5029 (machine position) of every axis,
        in program units (A B C in degrees)."""
        s = self.axis_scales()
        for i, (prog, here) in enumerate(zip(self.shown(self.program_position().tolist()),
                                             self.shown((self.pos / s).tolist()))):
            fast[5420 + i], fast[5021 + i] = prog, here

    def _select_work(self, number, code):
        """G54..G59.3: offsets and rotation read back from the parameters when a program
        keeps them."""
        if code != self.work and self.cutter.active:
            raise GCodeError(number, "Cannot change coordinate systems with cutter radius "
                                     "compensation on")
        self.work = code
        p = self.params
        if p is not None:
            first = G54_PARAMETER + 20 * WORK_OFFSET_CODES.index(code)
            self.work_offsets[code] = np.array(
                [p[first + i] for i in range(self.width)]) * self.axis_scales()
            self.rotations[code] = float(p[first + ROTATION_SLOT])
        self._offsets_changed = True

    # -- G92, G52 ---------------------------------------------------------------------
    def _g92_family(self, number, names, axes):
        if "G92" in names or "G52" in names:
            code = "G92" if "G92" in names else "G52"
            if not axes:
                raise GCodeError(number, f"{code} needs at least one axis word")
            here = self._in_system(self.work)
            for letter, value in axes.items():
                i = self.axis_index(number, letter)
                if code == "G92":    # the current point then reads `value`
                    self.g92[i] = here[i] - value * self.word_scale(i)
                else:
                    self.g92[i] = value * self.word_scale(i)
            self.g92_saved, self.g92_on = self.g92.copy(), True
        if "G92.1" in names:
            self.g92[:] = self.g92_saved[:] = 0.0
            self.g92_on = False
        if "G92.2" in names:
            self.g92[:] = 0.0
            self.g92_on = False
        if "G92.3" in names:
            self.g92, self.g92_on = self.g92_saved.copy(), True
        self._offsets_changed = self._offsets_changed or bool(
            {"G92", "G52", "G92.1", "G92.2", "G92.3"} & set(names))

    def absolute_angle(self, number, letter, word, current) -> float:
        """The end (deg) of axis ``letter`` for its G90 word ``word`` (deg) from ``current``
        (deg, in the same coordinates): ``word`` itself, or on a wrapped axis
        ``unwrap_angle``'s, refused with program line ``number`` unless -360 < word < 360."""
        if LETTERS.index(letter) not in self.wrapped:
            return word
        if not -360.0 < word < 360.0:
            raise GCodeError(number, f"invalid absolute position {letter}{word:g} for wrapped "
                                     f"rotary axis {letter} (give -360 < {letter} < 360; its "
                                     f"sign is the direction)")
        return unwrap_angle(word, current)

    def shown(self, values: list) -> list:
        """``values`` (one per axis of LETTERS' width) with the wrapped axes modulo 360: the
        positions a program reads (#5420-#5428, #5021-#5029, G28.1/G30.1)."""
        for i in self.wrapped:
            values[i] = wrap_angle(values[i])
        return values

    def axis_index(self, number, letter) -> int:
        """Index (0 .. 8, of LETTERS) of axis ``letter``; a GCodeError naming program line
        ``number`` and the machine if this machine lacks the axis."""
        i = LETTERS.index(letter)
        if not self.has_axis(i):
            raise GCodeError(number, self.missing_axis(letter))
        return i

    # -- G10 ------------------------------------------------------------------------
    def _g10(self, number, words, axes):
        l_word, p_word = words.get("L"), words.get("P")
        if l_word not in (1, 2, 10, 11, 20):
            raise GCodeError(number, "G10 needs L1, L2, L10, L11 or L20")
        if p_word is None or p_word != int(p_word):
            raise GCodeError(number, f"G10 L{l_word:g} needs a whole-number P")
        if l_word in (2, 20):
            self._g10_work(number, int(l_word), int(p_word), words, axes)
        else:
            self._g10_tool(number, int(l_word), int(p_word), words, axes)
        self._offsets_changed = True

    def _g10_work(self, number, l_word, p_word, words, axes):
        """G10 L2 (origin X Y Z, rotation R in degrees) and L20 (origin such that the current
        point reads X Y Z there; R refused, as LinuxCNC) of system P (0: the active one)."""
        if not 0 <= p_word <= 9:
            raise GCodeError(number, f"G10 L{l_word} P{p_word:g}: P must be 0 (current) to 9")
        code = self.work if p_word == 0 else WORK_OFFSET_CODES[p_word - 1]
        if code == self.work and self.cutter.active:
            raise GCodeError(number, "Cannot change the active coordinate system with cutter "
                                     "radius compensation on")
        if "R" in words and l_word == 20:
            raise GCodeError(number, "R not allowed in G10 L20")
        table = self.work_offsets[code].copy()
        given = {i: v * self.word_scale(i) for i, v in
                 ((self.axis_index(number, k), v) for k, v in axes.items())}
        if l_word == 2:
            for i, v in given.items():
                table[i] = v
            if "R" in words:
                self.rotations[code] = float(words["R"])
        else:
            table = self._l20_origin(code, table, given)
        self.work_offsets[code] = table

    def _l20_origin(self, code, table, given):
        """G10 L20: system ``code``'s new origin (mm) from ``given`` (axis index -> value,
        mm). Under rotation X and Y are solved together in the system's rotated frame."""
        rot = self.rotations[code]
        if rot != 0.0 and (0 in given or 1 in given):
            want = self._in_system(code) - self.g92      # unprogrammed axes keep reading
            for i, v in given.items():
                want[i] = v
            table[:2] = (self.pos - self.tool_offset
                         - rotate_xy(want + self.g92, rot))[:2]
            given = {i: v for i, v in given.items() if i >= 2}
        for i, v in given.items():
            # the current point reads `v` in that system (G92 and tool kept)
            table[i] = self.pos[i] - self.g92[i] - self.tool_offset[i] - v
        return table

    def _g10_tool(self, number, l_word, p_word, words, axes):
        """G10 L1 (tool offsets given), L10 (the current point would read X Y Z with it) and
        L11 (the same as if in G59.3 without G92); R is the tool radius."""
        if p_word < 0:
            raise GCodeError(number, f"G10 L{l_word}: tool number P{p_word:g} is negative")
        tool = self.tools.setdefault(p_word, Tool(width=self.width))
        given = {i: v * self.word_scale(i) for i, v in
                 ((self.axis_index(number, k), v) for k, v in axes.items())}
        if l_word == 1:
            offset = tool.offset.copy()
            for i, v in given.items():
                offset[i] = v
        else:
            offset = self._touch_off(tool.offset, l_word, given)
        tool.offset = offset
        if "R" in words:
            tool.diameter = 2.0 * words["R"] * self.mm_per_unit()

    def _touch_off(self, old, l_word, given):
        """Tool offsets (mm) for G10 L10/L11 as LinuxCNC's convert_setup_tool: the spindle
        nose in the active system (L10, less G92) or G59.3 (L11), minus the values, turned
        into machine axes by that system's rotation. With only one of X Y given, the old
        offset's component along the other rotated axis is kept."""
        code = "G59.3" if l_word == 11 else self.work
        rot = self.rotations[code]
        here = self._in_system(code, tool=False)
        if l_word == 10:
            here = here - self.g92
        offset = old.copy()
        if 0 in given or 1 in given:
            kept = np.array(rotate_xy(old, -rot))     # a copy: it is changed below
            delta = np.zeros(self.width)
            for i in (0, 1):
                if i in given:
                    kept[i] = 0.0
                    delta[i] = here[i] - given[i]
            if 0 in given and 1 in given:
                offset[:2] = rotate_xy(delta, rot)[:2]
            else:
                kept[2:] = 0.0
                offset[:2] = (rotate_xy(delta, rot) + rotate_xy(kept, rot))[:2]
        for i in [i for i in given if i >= 2]:
            offset[i] = here[i] - given[i]
        return offset

    # -- G43, G43.1, G49 --------------------------------------------------------------
    def _tool_length(self, number, names, words, axes):
        if "G43" in names:
            h = words.get("H", self.tool)
            if h != int(h) or h < 0:
                raise GCodeError(number, f"G43 H{h:g}: H must be a whole tool number")
            entry = self.tools.get(int(h))
            lacking = {k: v for k, v in (entry.other if entry else {}).items() if v != 0.0}
            if lacking:
                axis = sorted(lacking)[0]
                raise GCodeError(number, f"G43 H{h:g}: tool {int(h)}'s {axis} offset "
                                         f"({lacking[axis]:g}) is on an axis this machine "
                                         f"lacks")
            self.tool_offset = entry.offset.copy() if entry is not None else \
                np.zeros(self.width)
        if "G43.1" in names:
            if not axes:
                raise GCodeError(number, "G43.1 needs an axis word (the tool offset)")
            offset = np.zeros(self.width)
            for letter, value in axes.items():
                i = self.axis_index(number, letter)
                offset[i] = value * self.word_scale(i)
            self.tool_offset = offset
        if "G49" in names:
            self.tool_offset = np.zeros(self.width)
        self._offsets_changed = self._offsets_changed or bool(
            {"G43", "G43.1", "G49"} & set(names))

    # -- G28.1, G30.1 -----------------------------------------------------------------
    def _store_home(self, names):
        if "G28.1" in names:
            self.home = np.array(self.shown(self.pos.tolist()))
            self._offsets_changed = True
        if "G30.1" in names:
            self.home_g30 = np.array(self.shown(self.pos.tolist()))
            self._offsets_changed = True
