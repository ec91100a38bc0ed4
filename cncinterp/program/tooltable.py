"""LinuxCNC tool-table files (``--tool-table FILE``): tool offsets and diameters in mm.

    tools = read_tool_table("mill.tbl")          # {1: {"length": 10.0, "diameter": 6.0, ...}}
    machine = with_tool_table(machine, "mill.tbl")

One tool a line, as LinuxCNC writes its tool table: words of a letter and a number separated
by spaces, ``;`` to the end of the line a comment, blank lines skipped::

    T1 P1 Z10.0 D6.0 ;6 mm end mill
    T2 P2 X0.5 Z-3.25 D3.175

Letters (case ignored): T the tool number (required, a whole number >= 0), P the pocket (a
whole number >= 0: read, not used), Z the tool length and X, Y the tool's X and Y offsets
(G43 applies all three, as LinuxCNC's G43 applies the table's offsets), D the diameter
(>= 0; G41/G42 D), A B C U V W the other axes' offsets, I J (lathe angles) and Q (lathe
orientation): read and not used. Values are in mm, the machine's unit (A B C in degrees).
G43 applies an A..W offset on a machine with that axis, and refuses a tool whose offset on
an axis this machine lacks is not zero, since it could not be applied. A line that cannot
be read is an error ``FILE:LINE: what is wrong``.

Where a tool is in the machine file's ``[tools]`` (or ``[tool_lengths]``) table too, the file
wins, and the machine's ``notes`` say which tools it replaced.
"""

from __future__ import annotations

import dataclasses
import math
import re

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)")
_LETTERS = frozenset("TPXYZABCUVWDIJQ")
_OTHER_AXES = "ABCUVW"


class ToolTableError(ValueError):
    """A tool-table line that cannot be read: ``path``, ``line`` (1-based; 0 when the file
    cannot be opened), ``message``."""

    def __init__(self, path, line: int, message: str):
        super().__init__(f"{path}:{line}: {message}" if line else f"{path}: {message}")
        self.path, self.line, self.message = path, line, message


def _words(path, number: int, text: str) -> dict:
    """The words of one line: upper-case letter -> float."""
    words = {}
    for word in text.split():
        letter, value = word[0].upper(), word[1:]
        if letter not in _LETTERS:
            raise ToolTableError(path, number, f"word {word!r}: {letter!r} is not a "
                                               f"tool-table letter (T P X Y Z A B C U V W "
                                               f"D I J Q)")
        if _NUMBER.fullmatch(value) is None:
            raise ToolTableError(path, number, f"word {word!r}: {value!r} is not a number")
        if letter in words:
            raise ToolTableError(path, number, f"word {letter} appears twice")
        words[letter] = float(value)
    return words


def _whole(path, number, words, letter) -> int:
    value = words[letter]
    if value != int(value) or value < 0:
        raise ToolTableError(path, number, f"{letter}{value:g} must be a whole number >= 0")
    return int(value)


def tool_entry(path, number: int, text: str):
    """(tool number, entry) of one line, or None for a blank or comment line. The entry has
    ``length`` (Z), ``diameter`` (D), ``x`` and ``y`` (mm) and ``other`` (A..W offsets)."""
    words = _words(path, number, text.split(";", 1)[0])
    if not words:
        return None
    if "T" not in words:
        raise ToolTableError(path, number, "no tool number (T)")
    tool = _whole(path, number, words, "T")
    if "P" in words:
        _whole(path, number, words, "P")
    if words.get("D", 0.0) < 0:
        raise ToolTableError(path, number, f"diameter D{words['D']:g} must not be negative")
    if any(not math.isfinite(v) for v in words.values()):
        raise ToolTableError(path, number, "a value is too large")
    return tool, {"length": words.get("Z", 0.0), "diameter": words.get("D", 0.0),
                  "x": words.get("X", 0.0), "y": words.get("Y", 0.0),
                  "other": {a: words[a] for a in _OTHER_AXES if a in words}}


def read_tool_table(path) -> dict:
    """The tools of a tool-table file: tool number -> entry (see ``tool_entry``)."""
    tools, lines = {}, {}
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as exc:
        raise ToolTableError(path, 0, exc.strerror or str(exc)) from None
    for number, row in enumerate(text.splitlines(), start=1):
        entry = tool_entry(path, number, row)
        if entry is None:
            continue
        tool, values = entry
        if tool in tools:
            raise ToolTableError(path, number, f"tool {tool} is also on line {lines[tool]}")
        tools[tool], lines[tool] = values, number
    return tools


def with_tool_table(machine, path):
    """``machine`` with the tools of the tool-table file ``path`` added; where a tool is in
    the machine file too, the file's wins and a note in ``machine.notes`` says so."""
    tools = read_tool_table(path)
    both = sorted(set(tools) & (set(machine.tools) | set(machine.tool_lengths)))
    notes = machine.notes
    if both:
        which = ", ".join(str(t) for t in both)
        notes += (f"--tool-table {path}: tool{'s' if len(both) > 1 else ''} {which} "
                  f"replace{'' if len(both) > 1 else 's'} the machine file's entry",)
    lengths = {t: v for t, v in machine.tool_lengths.items() if t not in tools}
    return dataclasses.replace(machine, tools={**machine.tools, **tools},
                               tool_lengths=lengths, notes=notes)
