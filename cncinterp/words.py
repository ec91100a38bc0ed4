"""One block of G-code text -> its words, checked as LinuxCNC's reader checks them.

    block = read_block(number, "N10 G1 X1.5 F600 (cut)")
    block.g, block.m, block.words        # ["G1"], [], {"X": 1.5, "F": 600.0}

Comments: ``( ... )`` anywhere (a ``;`` inside one is text) and ``;`` to the end of the line.
Outside comments spaces are ignored, every word is a letter and a number
(``[+-]digits[.digits]``), a letter other than G and M appears at most once, at most one code
of each modal group and at most four M codes stand on a line. The checks run in time linear
in the line's length; a block over ``MAX_BLOCK`` characters outside comments is refused at once.
Numbers are in program units (mm or inch); this module does not know units.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

#: Longest block (characters outside comments, spaces removed) read; LinuxCNC's own line
#: limit is 256 characters, CAM output stays far below this.
MAX_BLOCK = 4096

_COMMENT = re.compile(r"\([^()]*\)|[();]")
_ALLOWED = re.compile(r"[A-Za-z0-9.+\-]*")
_WORD = re.compile(r"([A-Za-z])([+-]?(?:\d+(?:\.\d*)?|\.\d+))")
_NUMBER_START = set("+-.0123456789")
_SPECIAL = {"#": "parameters (#) are not supported",
            "[": "expressions ([...]) are not supported",
            "]": "expressions ([...]) are not supported",
            "$": "grbl '$' settings lines are not G-code"}

# LinuxCNC's modal groups (RS274NGC, interp_array.cc). Group 0 holds the non-modal codes.
_G_GROUPS = {
    1: "G0 G1 G2 G3 G5 G5.1 G5.2 G5.3 G33 G33.1 G38.2 G38.3 G38.4 G38.5 G73 G74 G76 G80 "
       "G81 G82 G83 G84 G85 G86 G87 G88 G89",
    2: "G17 G18 G19 G17.1 G18.1 G19.1", 3: "G90 G91", 4: "G90.1 G91.1", 5: "G93 G94 G95",
    6: "G20 G21", 7: "G40 G41 G42 G41.1 G42.1", 8: "G43 G43.1 G43.2 G49", 10: "G98 G99",
    12: "G54 G55 G56 G57 G58 G59 G59.1 G59.2 G59.3", 13: "G61 G61.1 G64", 14: "G96 G97",
    15: "G7 G8",
    0: "G4 G10 G28 G28.1 G30 G30.1 G52 G53 G92 G92.1 G92.2 G92.3",
}
_M_GROUPS = {4: "M0 M1 M2 M30 M60", 6: "M6 M61", 7: "M3 M4 M5", 8: "M7 M8 M9",
             9: "M48 M49 M50 M51 M52 M53", 5: "M62 M63 M64 M65 M66 M67 M68",
             10: " ".join(f"M{n}" for n in range(100, 200))}
GROUP = {**{c: ("G", g) for g, codes in _G_GROUPS.items() for c in codes.split()},
         **{c: ("M", g) for g, codes in _M_GROUPS.items() for c in codes.split()}}
MOTION_CODES = frozenset(_G_GROUPS[1].split())


class GCodeError(ValueError):
    """A program line that cannot be run: ``line`` (1-based) and ``message``."""

    def __init__(self, line: int, message: str):
        super().__init__(message)
        self.line = line
        self.message = message


@dataclass
class Block:
    """The words of one line: G and M codes in order, the other letters' values (program
    units), and whether the line began with the block-delete ``/``."""

    line: int
    g: list = field(default_factory=list)
    m: list = field(default_factory=list)
    words: dict = field(default_factory=dict)
    delete: bool = False


def strip_comments(number: int, text: str) -> str:
    """The text outside comments; unbalanced or nested parentheses are errors."""
    out, pos = [], 0
    for m in _COMMENT.finditer(text):
        token = m.group()
        out.append(text[pos:m.start()])
        if token == ";":
            return "".join(out)
        if token in "()":
            what = "nested comment" if token == "(" and ")" in text[m.end():] \
                else "unbalanced parenthesis in comment"
            raise GCodeError(number, what)
        out.append(" ")
        pos = m.end()
    out.append(text[pos:])
    return "".join(out)


def code_name(letter: str, value: float) -> str:
    """``G``/``M`` and the number as written by LinuxCNC's manual: G1, G59.1, M100."""
    value = round(value, 4)
    return f"{letter}{int(value)}" if value == int(value) else f"{letter}{value:g}"


def _bad_character(number, text):
    ch = next(c for c in text if _ALLOWED.fullmatch(c) is None)
    what = _SPECIAL.get(ch)
    if what is None:
        if "\udc80" <= ch <= "\udcff":
            what = f"byte {ord(ch) - 0xdc00:#04x} is not valid G-code"
        elif ch.isprintable() and ord(ch) < 128:
            what = f"character {ch!r} is not valid G-code"
        elif ord(ch) >= 128:
            shown = f"{ch!r} " if ch.isprintable() else ""
            what = f"character {shown}(U+{ord(ch):04X}) is not valid G-code outside a comment"
        else:
            what = f"byte {ord(ch):#04x} is not valid G-code"
    raise GCodeError(number, what)


def _malformed(number, compact, pos, prev):
    if compact[pos].isalpha() and (pos + 1 == len(compact)
                                   or compact[pos + 1] not in _NUMBER_START):
        raise GCodeError(number, f"word {compact[pos].upper()} has no number")
    start, end = (pos if compact[pos].isalpha() else prev), pos + 1
    while end < len(compact) and not compact[end].isalpha():
        end += 1
    raise GCodeError(number, f"malformed number {compact[start:end]!r}")


def read_block(number: int, text: str) -> Block | None:
    """The block on one line, or None for a blank, comment-only or ``%`` line."""
    if "\x00" in text:
        raise GCodeError(number, "line contains a NUL byte: not a G-code program")
    stripped = text.lstrip()
    if stripped.startswith("%"):
        return None
    delete = stripped.startswith("/")
    compact = "".join(strip_comments(number, stripped[1:] if delete else stripped).split())
    if not compact:
        return None
    if len(compact) > MAX_BLOCK:
        raise GCodeError(number, f"line too long ({len(compact)} characters outside comments; "
                                f"at most {MAX_BLOCK})")
    if _ALLOWED.fullmatch(compact) is None:
        _bad_character(number, compact)
    if compact[0] in "Oo":
        raise GCodeError(number, "O-words (subroutines, loops) are not supported")
    return _words(number, compact, delete)


def _words(number, compact, delete):
    block, groups, pos, prev = Block(number, delete=delete), {}, 0, 0
    while pos < len(compact):
        m = _WORD.match(compact, pos)
        if m is None:
            _malformed(number, compact, pos, prev)
        prev, pos = pos, m.end()
        letter, value = m.group(1).upper(), float(m.group(2))
        if letter == "O":
            raise GCodeError(number, "O-words (subroutines, loops) are not supported")
        if letter not in "GM":
            if letter in block.words:
                raise GCodeError(number, f"word {letter} appears twice")
            block.words[letter] = value
            continue
        name = code_name(letter, value)
        key = GROUP.get(name, (letter, name))
        if key in groups:
            other = groups[key]
            kind = "motion codes" if name in MOTION_CODES else "codes of one modal group"
            raise GCodeError(number, f"two {kind} on one line ({other} and {name})")
        groups[key] = name
        (block.g if letter == "G" else block.m).append(name)
        if len(block.m) > 4:
            raise GCodeError(number, "more than four M codes on one line")
    return block
