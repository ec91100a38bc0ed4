"""Coordinate systems, tool table and LinuxCNC's system parameters, for the interpreter.

Machine position = program position x units + work offset (G54..G59.3, set by the machine
file or G10 L2/L20) + G92/G52 offset + tool offset (G43 H from the tool table, G43.1 given
directly; G10 L1/L10/L11 write the table). Everything here is kept in mm, in machine axes
X Y Z; the system parameters are written in program units (mm or inch) after each block:

    5161-5169  G28 home          5181-5189  G30 home          5210  G92 applied (1/0)
    5211-5219  G92/G52 offset    5220  coordinate system (1 = G54 .. 9 = G59.3)
    5221-5389  G54..G59.3 offsets, 20 apart                  5400  current tool
    5401-5409  its tool offsets  5410  its diameter           5420-5428  current position

Selecting a coordinate system reads its offsets back from the parameters (a program may
write ``#5221`` itself), as LinuxCNC does.
"""

from __future__ import annotations

import numpy as np

from .config import WORK_OFFSET_CODES
from .words import GCodeError

AXES = "XYZ"


class Tool:
    """A tool-table entry: ``offset`` (mm, X Y Z; Z is the length) and ``diameter`` (mm)."""

    def __init__(self, offset=None, diameter=0.0):
        self.offset = np.zeros(3) if offset is None else np.asarray(offset, float)
        self.diameter = float(diameter)


def tool_table(machine) -> dict:
    """The machine file's tools: number -> Tool (lengths along Z, diameters in mm)."""
    table = {}
    for number, length in machine.tool_lengths.items():
        table[number] = Tool(np.array([0.0, 0.0, length]))
    for number, entry in getattr(machine, "tools", {}).items():
        table[number] = Tool(np.array([0.0, 0.0, entry.get("length", 0.0)]),
                             entry.get("diameter", 0.0))
    return table


class OffsetCodes:
    """Mixin of :class:`gcode.Interpreter`: G10, G43/G43.1/G49, G52, G92 family, G5x
    selection, G28.1/G30.1 and the system parameters. Needs ``pos``, ``n``, ``_scale()``,
    ``params`` (a macro.Parameters or dict-like, or None)."""

    def _init_offsets(self, machine):
        self.work = "G54"
        self.work_offsets = {code: np.zeros(3) for code in WORK_OFFSET_CODES}
        for code, value in machine.work_offsets.items():
            self.work_offsets[code][: self.n] = value
        self.g92 = np.zeros(3)            # applied G92/G52 offset (mm)
        self.g92_saved = np.zeros(3)      # parameters 5211-5213 (G92.2 keeps them)
        self.g92_on = False
        self.tool_offset = np.zeros(3)
        self.tools = tool_table(machine)
        self.home = np.zeros(3)
        self.home[: self.n] = machine.home
        self.home_g30 = np.zeros(3)
        self.home_g30[: self.n] = machine.home_g30

    def _offset(self) -> np.ndarray:
        """Machine minus program position (mm), per axis X Y Z."""
        return self.work_offsets[self.work] + self.g92 + self.tool_offset

    def program_position(self) -> np.ndarray:
        """The current position in program coordinates and units (as #5420-5422)."""
        return (self.pos - self._offset()) / self._scale()

    # -- system parameters ----------------------------------------------------------
    def _write_parameters(self, everything=False):
        p = self.params
        if p is None:
            return
        s = self._scale()
        fast = getattr(p, "numbered", None)       # macro.Parameters: its list directly
        if fast is None:
            fast = p
        x, y, z = self.program_position().tolist()
        fast[5420], fast[5421], fast[5422] = x, y, z
        fast[5400] = float(self.tool)
        if not (everything or self._offsets_changed):
            return
        self._offsets_changed = False
        for k, code in enumerate(WORK_OFFSET_CODES):
            for i in range(3):
                p[5221 + 20 * k + i] = float(self.work_offsets[code][i] / s)
        for i in range(3):
            p[5161 + i] = float(self.home[i] / s)
            p[5181 + i] = float(self.home_g30[i] / s)
            p[5211 + i] = float(self.g92_saved[i] / s)
            p[5401 + i] = float(self.tool_offset[i] / s)
        p[5210] = 1.0 if self.g92_on else 0.0
        p[5220] = float(WORK_OFFSET_CODES.index(self.work) + 1)

    def _select_work(self, code):
        """G54..G59.3: offsets read back from the parameters when a program keeps them."""
        self.work = code
        p = self.params
        if p is not None:
            k = WORK_OFFSET_CODES.index(code)
            self.work_offsets[code] = np.array(
                [p[5221 + 20 * k + i] for i in range(3)]) * self._scale()
        self._offsets_changed = True

    # -- G92, G52 ---------------------------------------------------------------------
    def _g92_family(self, number, names, axes):
        if "G92" in names or "G52" in names:
            code = "G92" if "G92" in names else "G52"
            if not axes:
                raise GCodeError(number, f"{code} needs at least one axis word")
            for letter, value in axes.items():
                i = self._axis(number, letter)
                if code == "G92":    # the current point then reads `value`
                    base = self.work_offsets[self.work][i] + self.tool_offset[i]
                    self.g92[i] = self.pos[i] - base - value * self._scale()
                else:
                    self.g92[i] = value * self._scale()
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

    def _axis(self, number, letter) -> int:
        i = AXES.index(letter)
        if i >= self.n:
            raise GCodeError(number, f"axis {letter} is not on this machine "
                                     f"(add [axes.{letter.lower()}] to the machine file)")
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
        if not 0 <= p_word <= 9:
            raise GCodeError(number, f"G10 L{l_word} P{p_word}: P must be 0 (current) to 9")
        if words.get("R", 0.0) != 0.0:
            raise GCodeError(number, "coordinate system rotation (G10 L2 R) is not supported")
        code = self.work if p_word == 0 else WORK_OFFSET_CODES[p_word - 1]
        table = self.work_offsets[code].copy()
        for letter, value in axes.items():
            i = self._axis(number, letter)
            v = value * self._scale()
            # L20: the current point reads `value` in that system (G92 and tool kept)
            table[i] = v if l_word == 2 else \
                self.pos[i] - self.g92[i] - self.tool_offset[i] - v
        self.work_offsets[code] = table

    def _g10_tool(self, number, l_word, p_word, words, axes):
        if p_word < 0:
            raise GCodeError(number, f"G10 L{l_word}: tool number P{p_word} is negative")
        tool = self.tools.setdefault(p_word, Tool())
        offset = tool.offset.copy()
        for letter, value in axes.items():
            i = self._axis(number, letter)
            v = value * self._scale()
            if l_word == 1:
                offset[i] = v
            elif l_word == 10:        # the current point would read `value` with it
                offset[i] = self.pos[i] - self.work_offsets[self.work][i] - self.g92[i] - v
            else:                     # L11: as if in G59.3 without G92
                offset[i] = self.pos[i] - self.work_offsets["G59.3"][i] - v
        tool.offset = offset
        if "R" in words:
            tool.diameter = 2.0 * words["R"] * self._scale()

    # -- G43, G43.1, G49 --------------------------------------------------------------
    def _tool_length(self, number, names, words, axes):
        if "G43" in names:
            h = words.get("H", self.tool)
            if h != int(h) or h < 0:
                raise GCodeError(number, f"G43 H{h:g}: H must be a whole tool number")
            entry = self.tools.get(int(h))
            self.tool_offset = entry.offset.copy() if entry is not None else np.zeros(3)
        if "G43.1" in names:
            if not axes:
                raise GCodeError(number, "G43.1 needs an axis word (the tool offset)")
            offset = np.zeros(3)
            for letter, value in axes.items():
                offset[self._axis(number, letter)] = value * self._scale()
            self.tool_offset = offset
        if "G49" in names:
            self.tool_offset = np.zeros(3)
        self._offsets_changed = self._offsets_changed or bool(
            {"G43", "G43.1", "G49"} & set(names))

    # -- G28.1, G30.1 -----------------------------------------------------------------
    def _store_home(self, names):
        if "G28.1" in names:
            self.home = self.pos.copy()
            self._offsets_changed = True
        if "G30.1" in names:
            self.home_g30 = self.pos.copy()
            self._offsets_changed = True
