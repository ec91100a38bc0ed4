"""One source line of the macro layer -> a compiled line (:func:`compile_line`): the plain
G-code text its block expands to (computed words written by :func:`format_number`, the
parameters of an active (DEBUG,...), (PRINT,...) or (LOG,...) comment filled in), its
parameter settings, or an O-word's key and values. Lines that differ only in their numbers
share one compiled shape. Values in program units, angles in degrees.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache, partial

import numpy as np

from .expressions import (CONSTANT, NUMBER_CHARS, RUNTIME, TOLERANCE_EQUAL,
                          ExpressionReader, MacroSyntaxError)
from .parameters import MAX_PARAMETER, Parameters


def format_number(value: float) -> str:
    """A float as G-code text without exponent notation, round-trip exact."""
    text = repr(value)
    if "e" in text or "n" in text:
        if not math.isfinite(value):
            raise OverflowError("number out of range")
        text = np.format_float_positional(value, trim="-")
    return text


_KEYWORD = re.compile(r"endsub|endwhile|endrepeat|endif|elseif|else|sub|call|return|if|while|"
                      r"do|repeat|break|continue")
_OPTIONAL_VALUE = {"return", "endsub"}
_ONE_VALUE = {"if", "elseif", "while", "repeat"}
_MOTION_LETTERS = frozenset("xyzabcuvw")
_FORMAT_HELPERS = dict(RUNTIME, _fmt=format_number, _idx=Parameters.index_of)


class CompiledLine:
    """A compiled source line. ``fn(P, N)`` returns (text, assignments) for a block, or
    (O-word key, argument values) for an O-word line (``keyword`` is then set, "" for a bare
    Fanuc ``O1``). ``plain`` is the unchanged text of a line without macro content."""

    __slots__ = ("fn", "plain", "keyword", "key", "m98", "m99", "motion")

    def __init__(self):
        self.fn = self.plain = self.keyword = self.key = None
        self.m98 = self.m99 = self.motion = False


def _split_comments(text: str):
    """(code, comments) of a line: code lower case without spaces (as LinuxCNC reads it)."""
    code, comments, i = [], [], 0
    while i < len(text):
        c = text[i]
        if c == "(":
            end = text.find(")", i)
            inner = text.find("(", i + 1)
            if end < 0:
                raise MacroSyntaxError("Unclosed comment found")
            if 0 <= inner < end:
                raise MacroSyntaxError("Nested comment found")
            comments.append(text[i:end + 1])
            i = end + 1
        elif c == ";":
            comments.append(text[i:])
            break
        else:
            code.append(c)
            i += 1
    return "".join("".join(code).split()).lower(), comments


def _function(body: str, result: str):
    namespace = dict(_FORMAT_HELPERS)
    exec(f"def _f(P, N, K, S, C):\n    {body}\n    return {result}\n", namespace)
    return namespace["_f"]


_LEADING_N = re.compile(r"n[0-9.]*")
# numbers become constants of a line's shape, except G/M/O numbers and literal #indexes
_TOKEN = re.compile(r"<[^>]*>|[#gmo][0-9.]*|[0-9]+\.?[0-9]*|\.[0-9]+")


@lru_cache(maxsize=4096)
def compile_line(text: str) -> CompiledLine:
    """Compile one source line (without its block-delete slash). Lines that differ only in
    their numbers (and plain comments) share one compiled shape. Raises MacroSyntaxError."""
    code, comments = _split_comments(text)
    m = _LEADING_N.match(code)                 # a line number N... is dropped
    consts = []

    def constant(tok):
        t = tok.group()
        if t[0] in "<#gmo":
            return t
        consts.append(t)
        return CONSTANT

    template = _TOKEN.sub(constant, code[m.end():] if m else code)
    shape = _shape(template, _active(comments))
    if shape.plain is not None:
        line = CompiledLine()
        line.plain, line.motion = text, shape.motion
        return line
    bound = {"K": tuple(float(c) for c in consts), "S": tuple(consts), "C": tuple(comments)}
    line = CompiledLine()
    line.keyword, line.key, line.m99, line.motion = \
        shape.keyword, shape.key, shape.m99, shape.motion
    line.fn = partial(shape.fn, **bound)
    line.m98 = partial(shape.m98, **bound) if shape.m98 else False
    return line


@lru_cache(maxsize=4096)
def _shape(template: str, printed: tuple) -> CompiledLine:
    """The compiled shape of a line: functions of (P, N, K, S, C), K/S the line's numbers as
    floats/text, C its comments; ``printed`` holds the active comment to expand (see
    _active; None for the others, taken from C)."""
    r = ExpressionReader(template)
    line = CompiledLine()
    if r.peek() == "o":
        return _compile_oword(r, line)
    words, assigns, dynamic = _read_words(r)
    line.m98 = any(_is_m(w, 98) for w in words)
    line.m99 = any(_is_m(w, 99) for w in words)
    line.motion = any(w[0] in _MOTION_LETTERS for w in words)
    if not (dynamic or assigns or line.m98 or line.m99 or any(printed)):
        line.plain = template
        return line
    if line.m98:
        p = [w[1] for w in words if w[0] == "p"]
        loops = [w[1] for w in words if w[0] == "l"]
        words = [w for w in words if w[0] not in "pl" and not _is_m(w, 98)]
        line.m98 = _function("pass", f"({p[0] if p else None}, {loops[0] if loops else 1.0})")
    words = [w for w in words if not _is_m(w, 99)]
    pieces = [f"{w[0]!r} + {w[2]}" if w[2] is not None else f"{w[0]!r} + _fmt({w[1]})"
              for w in words]
    pieces += [_comment_source(c) if c else f"C[{k}]" for k, c in enumerate(printed)]
    out = " + ' ' + ".join(pieces) if pieces else "''"
    line.fn = _function("pass", f"({out}, ({''.join(a + ', ' for a in assigns)}))")
    return line


# Active comments whose parameters LinuxCNC expands (Interp::convert_comment): the keyword after
# optional blanks, then the comma at once. (MSG,...) is printed as written.
_PRINTED = re.compile(r"\(\s*(debug|print|log),", re.IGNORECASE)
_FORMAT = re.compile(r"%(?:(d)|(f)|\.([0-9])f|(\.))?")
_NAME_END = re.compile(r"[^>)]*")
_DIGITS = re.compile(r"[0-9]+")
SHOWN_WIDTH = 30                # a value printed this long or longer shows as "######"


def _shown(value, fmt: str) -> str:
    """A parameter's text in a (DEBUG,...) comment: ``fmt`` applied to ``value`` (a value
    within TOLERANCE_EQUAL of 0 prints as 0), "######" for an unset one or a text of
    SHOWN_WIDTH characters or more (LinuxCNC's 30-character buffer)."""
    if value is None:
        return "######"
    text = fmt % (0.0 if abs(value) < TOLERANCE_EQUAL else value)
    return "######" if len(text) >= SHOWN_WIDTH else text


_FORMAT_HELPERS["_shown"] = _shown


def _comment_pieces(body: str) -> list:
    """The text after ``DEBUG,`` as LinuxCNC's Interp::convert_param_comment reads it: literal
    strings and (source of a parameter's value, format) pairs. ``%d`` (0 decimals), ``%f``
    (4) and ``%.Nf`` (N = 0-9) set the format of every parameter after them (6 decimals
    before the first); they print nothing. Any other ``%`` prints, except that ``%.`` not
    followed by a digit and ``f`` prints only its ``.``. ``#n`` and ``#<name>`` (blanks in the
    name dropped, case ignored) are values; a ``#`` before anything else prints itself.
    Raises MacroSyntaxError for a ``#`` ending the text or a ``#<`` without ``>``."""
    pieces, fmt, i = [], "%f", 0
    while i < len(body):
        c = body[i]
        if c == "%":
            m = _FORMAT.match(body, i)
            d, f, digits, dot = m.groups()
            if d or f or digits:
                fmt = "%.0f" if d else "%.4f" if f else f"%.{digits}f"
            else:
                pieces.append("." if dot else "%")
            i = m.end()
        elif c == "#":
            i += 1
            if i == len(body):
                raise MacroSyntaxError("Named parameter not terminated")
            if body[i].isdigit():
                m = _DIGITS.match(body, i)
                index = int(m.group())
                pieces.append((f"N[{index}]" if index <= MAX_PARAMETER else "None", fmt))
                i = m.end()
            elif body[i] == "<":
                m = _NAME_END.match(body, i + 1)
                if m.end() == len(body) or body[m.end()] != ">":
                    raise MacroSyntaxError("Named parameter not terminated")
                name = "".join(m.group().split()).lower()
                pieces.append((f"P.shown({name!r})", fmt))
                i = m.end() + 1
            else:
                pieces.append("#")
        else:
            pieces.append(c)
            i += 1
    return pieces


def _active(comments) -> tuple:
    """Per comment of a line, its text if it is the active one with parameters or format
    words to expand, else None. LinuxCNC acts on the last ( ) comment of a line only."""
    last = max((k for k, c in enumerate(comments) if c.startswith("(")), default=-1)
    return tuple(c if k == last and _PRINTED.match(c) and ("#" in c or "%" in c) else None
                 for k, c in enumerate(comments))


def _comment_source(comment: str) -> str:
    """Source of an active comment's text (see _comment_pieces): the parameters' values with
    their formats, the format words dropped; other comments as written."""
    m = _PRINTED.match(comment)
    if not m:
        return repr(comment)
    out, text = [repr(comment[:m.end()])], []
    for piece in _comment_pieces(comment[m.end():-1]):
        if isinstance(piece, str):
            text.append(piece)
            continue
        if text:
            out.append(repr("".join(text)))
            text = []
        out.append(f"_shown({piece[0]}, {piece[1]!r})")
    out.append(repr("".join(text) + ")"))
    return "(" + " + ".join(out) + ")"


def _is_m(word, number: int) -> bool:
    if word[0] != "m" or not word[3]:
        return False
    try:
        return float(word[3]) == number
    except ValueError:
        return False


_LITERAL = re.compile(r"[+-]?(\x01|[0-9]+\.?[0-9]*|\.[0-9]+)?")


def _literal_word(r: ExpressionReader, letter: str):
    """(letter, value source, text source, static text or None) of a word with a number."""
    m = _LITERAL.match(r.s, r.i)
    r.i = m.end()
    text = m.group()
    if CONSTANT not in text:
        return letter, repr(float(text)) if text.strip("+-") else "0.0", repr(text), text
    k = r.take_constant()
    sign = text[:-1]
    return letter, f"({'-' if sign == '-' else ''}K[{k}])", f"{sign!r} + S[{k}]", None


def _read_words(r: ExpressionReader):
    """Words of a block: [(letter, value source, text source or None, static text or None)],
    the assignments as source of (0, index, value) / (1, name, value) tuples, and whether any
    value is computed."""
    words, assigns, dynamic = [], [], False
    while r.i < len(r.s):
        c = r.peek()
        if c == "#":
            r.i += 1
            kind, target = r.read_target()
            r.expect("=", "Equal sign missing in parameter setting")
            value = r.read_value()
            if kind == "s":
                assigns.append(f"(1, {target!r}, {value})")
            else:
                index = target if target.isdigit() else f"_idx({target})"
                assigns.append(f"(0, {index}, {value})")
        elif c.isalpha() or c in "@^":          # a letter, or a polar word
            r.i += 1
            nxt, after = r.peek(), r.peek(1)
            if nxt in "#[" and nxt or nxt.isalpha() or (
                    nxt in "+-" and nxt and after and after not in NUMBER_CHARS):
                value = r.read_value()
                words.append((c, value, None, None))
                dynamic = True
            else:
                words.append(_literal_word(r, c))
        else:                          # not RS274NGC: left for the block parser to refuse
            words.append(("", None, repr(c), c))
            r.i += 1
    return words, assigns, dynamic


def _compile_oword(r: ExpressionReader, line: CompiledLine) -> CompiledLine:
    r.i += 1
    if r.peek() == "<":
        key = repr("<" + r.read_name() + ">")
    elif r.peek().isdigit():
        m = re.compile(r"[0-9]+").match(r.s, r.i)
        r.i = m.end()
        key = repr(str(int(m.group())))
    elif r.peek() in ("#", "["):
        key = f"str(_idx({r.read_value()}))"
    else:
        raise MacroSyntaxError("Bad O-word: expected a number, <name> or expression after O")
    m = _KEYWORD.match(r.s, r.i)
    keyword = m.group() if m else ""
    r.i = m.end() if m else r.i
    args = []
    if keyword == "call":
        while r.i < len(r.s):
            args.append(r.read_value())
    elif keyword in _ONE_VALUE or (keyword in _OPTIONAL_VALUE and r.i < len(r.s)):
        if r.i >= len(r.s):
            raise MacroSyntaxError(f"O-word {keyword} needs a value")
        args.append(r.read_value())
    if r.i < len(r.s):
        raise MacroSyntaxError(f"Unexpected text after O-word {keyword or 'number'}: "
                               f"'{r.s[r.i:]}'")
    line.keyword = keyword
    line.key = eval(key) if key.startswith("'") else None
    line.fn = _function("pass", f"({key}, ({''.join(a + ', ' for a in args)}))")
    return line


#: M98 or M99 in a line (what compiling it would find, as a quick test on its text).
M98_M99 = re.compile(r"[mM]\s*0*9\s*[89]")


def is_plain(text: str) -> bool:
    """True for a line the macro layer passes unchanged: no '#', '[', O, '%', '/', M98/M99
    (substring tests, about 0.1 us a line)."""
    return not ("#" in text or "[" in text or "o" in text or "O" in text or "%" in text
                or "/" in text or (("M" in text or "m" in text) and M98_M99.search(text)))


_OWORD = re.compile(r"\s*/?\s*(?:[nN]\s*[0-9.]+\s*)?[oO]")


def oword_line(text):
    """The compiled O-word line of ``text``, or None for any other line."""
    if _OWORD.match(text) is None:
        return None
    s = text.lstrip()
    try:
        line = compile_line(s[1:] if s.startswith("/") else text)
    except MacroSyntaxError:
        return None
    return line if line.keyword is not None else None
