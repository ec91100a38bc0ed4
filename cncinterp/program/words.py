"""One block of G-code text -> its words, read by pygcode and checked as LinuxCNC's reader checks.

    block = read_block(number, "N10 G1 X1.5 F600 (cut)")
    block.g, block.m, block.words        # ["G1"], [], {"X": 1.5, "F": 600.0}

Comments: ``( ... )`` anywhere (a ``;`` inside one is text) and ``;`` to the end of the line.
Outside comments spaces are ignored, every word is a letter (or LinuxCNC's polar ``@``
radius and ``^`` angle) and a number (``[+-]digits[.digits]``), a letter other than G and M
appears at most once, at most one code of each modal group (G80 beside another motion code is
dropped, as LinuxCNC's read_g drops it) and at most four M codes stand on a line. A block over
``MAX_BLOCK``
characters outside comments is refused at once. Numbers are in program units (mm or inch);
this module does not know units.

pygcode is the block parser: ``pygcode.words.text2words`` tokenises each line (once) into its
words, and pygcode's G-code classes give the modal groups (:data:`GROUP`). This module keeps
what pygcode lacks: LinuxCNC's checks above, the number syntax checked before pygcode reads
the line (pygcode skips what it cannot read: ``X1..2Y3`` would be X1 Y3), words pygcode's
value syntax cannot hold (``+`` signs, G and M codes with two decimals, fractional or negative
L, N and T: read here, see ``_READABLE``), and LinuxCNC's modal groups where pygcode's table
differs or lacks the code (``_LINUXCNC_GROUPS``). pygcode's ``words2gcodes``/``Line`` are not
used: they take ``M6 T1``'s T as M6's parameter and pair words in quadratic time.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from pygcode.gcodes import word_gcode_class
from pygcode.words import Word, text2words

from ..stream.errors import GCodeError

#: Longest block (characters outside comments, spaces removed) read; LinuxCNC's own line
#: limit is 256 characters, CAM output stays far below this.
MAX_BLOCK = 4096

_COMMENT = re.compile(r"\([^()]*\)|[();]")
_ALLOWED = re.compile(r"[A-Za-z0-9.+\-@^]*")
_WORD = re.compile(r"([A-Za-z@^])([+-]?(?:\d+(?:\.\d*)?|\.\d+))")
# One word as pygcode.words.WORD_MAP's value patterns read it exactly, the whole number up to
# the next letter: G and M \d+(\.\d)?, L N T \d+, the other letters -?(\d+\.?\d*|\.\d+)
# (no '+'). O (pygcode reads the rest of the line as a name) is refused here instead.
_PYGCODE_WORD = (r"(?:[GgMm]\d++(?:\.\d)?+|[LlNnTt]\d++"
                 r"|[A-FH-KP-SU-Za-fh-kp-su-z]-?+(?:\d++(?:\.\d*+)?+|\.\d++))")
_READABLE_WORD = re.compile(_PYGCODE_WORD, re.ASCII)      # ASCII: \d is 0-9 only
_READABLE = re.compile(f"{_PYGCODE_WORD}*+", re.ASCII)
_NUMBER_START = set("+-.0123456789")
_SPECIAL = {"#": "parameters (#) are not supported",
            "[": "expressions ([...]) are not supported",
            "]": "expressions ([...]) are not supported",
            "$": "grbl '$' settings lines are not G-code"}

# LinuxCNC's modal groups (RS274NGC, interp_array.cc) where pygcode's gcodes table differs:
# the codes it leaves ungrouped (group 0, the non-modal codes, at most one a line; G80 of
# group 1; M6 M61, M50-M53, M62-M68) and those it does not know (G52, G74, G84, G86-G88,
# M100-M199).
_LINUXCNC_GROUPS = {
    ("G", 0): "G4 G10 G28 G28.1 G30 G30.1 G52 G53 G92 G92.1 G92.2 G92.3",
    ("G", 1): "G74 G80 G84 G86 G87 G88",
    ("M", 5): "M62 M63 M64 M65 M66 M67 M68", ("M", 6): "M6 M61",
    ("M", 9): "M50 M51 M52 M53", ("M", 10): " ".join(f"M{n}" for n in range(100, 200)),
}


@dataclass
class Block:
    """The words of one line: G and M codes in order, the other letters' values (program
    units), and whether the line began with the block-delete ``/``."""

    line: int
    g: list = field(default_factory=list)
    m: list = field(default_factory=list)
    words: dict = field(default_factory=dict)
    delete: bool = False


def code_name(letter: str, value: float) -> str:
    """``G``/``M`` and the number as written by LinuxCNC's manual: G1, G59.1, M100."""
    value = round(value, 4)
    return f"{letter}{int(value)}" if value == int(value) else f"{letter}{value:g}"


def _pygcode_groups() -> dict:
    """{code name: (letter, group)} for every G code 0-99.9 and M code 0-199 to which
    pygcode's table gives a modal group (it numbers M groups 100 + LinuxCNC's number)."""
    groups = {}
    for letter, values in (("G", [k / 10 for k in range(1000)]), ("M", range(200))):
        for value in values:
            cls = word_gcode_class(Word(letter, value))
            if cls is not None and cls.modal_group is not None:
                groups[code_name(letter, value)] = (letter, cls.modal_group % 100)
    return groups


#: {code name: (letter, LinuxCNC modal group)}; a code not here is a group of its own.
GROUP = {**_pygcode_groups(),
         **{c: key for key, codes in _LINUXCNC_GROUPS.items() for c in codes.split()}}
_MOTION_GROUP = ("G", 1)
MOTION_CODES = frozenset(c for c, key in GROUP.items() if key == _MOTION_GROUP)


def strip_comments(number: int, text: str) -> str:
    """The text outside comments; unbalanced or nested parentheses are errors."""
    if "(" not in text and ")" not in text and ";" not in text:
        return text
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


def _is_letter(ch: str) -> bool:
    """Whether ``ch`` starts a word: a letter or the polar ``@`` and ``^``."""
    return ch.isalpha() or ch in "@^"


def _malformed(number, compact, pos, prev):
    if _is_letter(compact[pos]) and (pos + 1 == len(compact)
                                   or compact[pos + 1] not in _NUMBER_START):
        raise GCodeError(number, f"word {compact[pos].upper()} has no number")
    start, end = (pos if _is_letter(compact[pos]) else prev), pos + 1
    while end < len(compact) and not _is_letter(compact[end]):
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
    if _READABLE.fullmatch(compact) is not None:      # nearly every line: pygcode reads it all
        return _block(number, text2words(compact), delete)
    if _ALLOWED.fullmatch(compact) is None:
        _bad_character(number, compact)
    if compact[0] in "Oo":
        raise GCodeError(number, "O-words (subroutines, loops) are not supported")
    return _block(number, _checked_words(number, compact), delete)


class _Word:
    """A word pygcode's value syntax cannot hold, read here: ``letter``, ``value``."""

    __slots__ = ("letter", "value")

    def __init__(self, letter: str, value: float):
        self.letter, self.value = letter, value


def _checked_words(number, compact):
    """The words of a line pygcode cannot read whole, in order: each word checked here
    against LinuxCNC's syntax; runs of words pygcode reads exactly go to its tokenizer, the
    others (see ``_READABLE``) are read here. An error is raised when its word is reached."""
    start = pos = prev = 0
    while pos < len(compact):
        m = _WORD.match(compact, pos)
        if m is None:
            yield from _pygcode_run(compact[start:pos])
            _malformed(number, compact, pos, prev)
        if _READABLE_WORD.fullmatch(m.group().replace("+", "")) is None:
            yield from _pygcode_run(compact[start:pos])
            letter = m.group(1).upper()
            if letter == "O":
                raise GCodeError(number, "O-words (subroutines, loops) are not supported")
            yield _Word(letter, float(m.group(2)))
            start = m.end()
        prev, pos = pos, m.end()
    yield from _pygcode_run(compact[start:])


def _pygcode_run(text):
    """pygcode's words of a run of checked words it reads exactly, '+' signs dropped."""
    return text2words(text.replace("+", "")) if text else ()


_CODES: dict = {}       # (letter, value) -> (name, group key): G and M codes seen


def _code(number, letter, value):
    """Name and modal-group key of a G or M code (a code without a group is its own), kept
    in _CODES."""
    if not math.isfinite(value):
        raise GCodeError(number, f"word {letter} has a non-finite value")
    name = code_name(letter, value)
    code = (name, GROUP.get(name, (letter, name)))
    if len(_CODES) < 10_000:
        _CODES[(letter, value)] = code
    return code


def _block(number, words, delete):
    """The Block of ``words`` (pygcode Words, or _Word, in order), with LinuxCNC's checks."""
    block, groups = Block(number, delete=delete), {}
    for w in words:
        letter, value = w.letter, w.value
        if letter not in "GM":
            if letter in block.words:
                raise GCodeError(number, f"word {letter} appears twice")
            block.words[letter] = value if value.__class__ is float else _real(value)
            continue
        name, key = _CODES.get((letter, value)) or _code(number, letter, value)
        if key in groups:
            other = groups[key]
            if key == _MOTION_GROUP and "G80" in (name, other):     # LinuxCNC's read_g:
                if name != "G80":                                   # G80 beside another
                    block.g[block.g.index(other)] = name            # motion code is ignored
                    groups[key] = name
                continue
            kind = "motion codes" if name in MOTION_CODES else "codes of one modal group"
            raise GCodeError(number, f"two {kind} on one line ({other} and {name})")
        groups[key] = name
        (block.g if letter == "G" else block.m).append(name)
        if len(block.m) > 4:
            raise GCodeError(number, "more than four M codes on one line")
    return block


def _real(value) -> float:
    """pygcode's L and N (int) and T (digit string) values as floats; inf past 1e308."""
    try:
        return float(value)
    except OverflowError:
        return math.inf
