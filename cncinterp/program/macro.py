"""RS274NGC macro layer: parameters, expressions and O-word control flow, as LinuxCNC 2.9 reads
them, expanded into plain G-code lines before pygcode parses each block.

    params = Parameters()
    for number, text in expand(lines, params, program_dir="parts/"):
        ...                              # plain G-code: no '#', '[', O-words, M98/M99

``lines`` iterates (line number, text). The stage is lazy: each output line is yielded before
the next source line is read or executed, so a consumer that writes system parameters into
``params`` after each block (the interpreter: 5420-5428 current position, 5221-5389 work
offsets, ...) has them current when a later line reads them. Lines without ``#``, ``[``,
``O``/``o``, M98/M99, ``%`` or a leading ``/`` pass through unchanged (the fast path).

Line numbers: every expanded line carries the number of its source line in the program. Lines
of a subroutine read from its own file (``O<name> call`` finding ``name.ngc``) carry the
number of the outermost call line in the program, and errors inside such a file name it:
``GCodeError(call_line, "name.ngc:7: Attempt to divide by zero")``.

Numbers are written without exponent (``format_number``); values in the program's units
(mm or inch: the layer does not know units) and angles in degrees.
"""

from __future__ import annotations

import math
import os
import re
import types
from functools import lru_cache, partial

import numpy as np

from .. import portable_math as pm
from ..stream.errors import GCodeError

MAX_PARAMETER = 5602            # numbered parameters #1..#5602 (LinuxCNC's RS274NGC_MAX_PARAMETERS)
SUB_PARAMS = 30                 # #1..#30 are local to a subroutine call (INTERP_SUB_PARAMS)
MAX_CALL_DEPTH = 9              # calls below the main program (INTERP_SUB_ROUTINE_LEVELS 10,
#                                 which counts the main program)
TOLERANCE_EQUAL = 0.0001        # EQ and NE compare with this slack (LinuxCNC's TOLERANCE_EQUAL)
MAX_IDLE_BLOCKS = 10_000_000    # blocks executed inside loops/calls without an axis word (X Y Z
#                                 A B C U V W) before the program is stopped as an endless loop


class ParameterError(LookupError):
    """A parameter that cannot be read or written; ``message`` is LinuxCNC's wording."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


# LinuxCNC's predefined named parameters that are numbered ones under another name
ALIASES = {"_x": 5420, "_y": 5421, "_z": 5422, "_a": 5423, "_b": 5424, "_c": 5425,
           "_u": 5426, "_v": 5427, "_w": 5428, "_current_tool": 5400,
           "_abs_x": 5021, "_abs_y": 5022, "_abs_z": 5023, "_abs_a": 5024, "_abs_b": 5025,
           "_abs_c": 5026, "_abs_u": 5027, "_abs_v": 5028, "_abs_w": 5029}


def is_read_only(name: str) -> bool:
    """Whether the normalised name is a HAL or INI value (``_hal[...]``, ``_ini[...]``)."""
    return name.startswith(("_hal[", "_ini["))


class Parameters:
    """RS274NGC parameters: ``params[5221]`` numbered (1..5602, unset reads 0.0),
    ``params["name"]`` named (case and spaces ignored; a leading ``_`` makes it global, else it
    is local to the current subroutine call). Reading an unset named parameter raises
    :class:`ParameterError`; ``key in params`` is EXISTS. Values are floats in program units.
    Predefined: ``#<_value>``, ``#<_value_returned>``, ``#<_call_level>``, ``#<_line>`` (the
    source line being expanded) and :data:`ALIASES` (``#<_x>`` is #5420, ...).

    ``#<_hal[NAME]>`` and ``#<_ini[SECTION]NAME>`` (LinuxCNC's HAL and INI values) are
    read-only: they read what :meth:`provide` gave (the machine file's ``[parameters]``,
    ``--param``), and reading one not given names both ways to give it.
    """

    def __init__(self):
        self.numbered = [0.0] * (MAX_PARAMETER + 1)
        self.globals = {"_value": 0.0, "_value_returned": 0.0, "_call_level": 0.0,
                        "_line": 0.0}
        self.locals: dict[str, float] = {}
        self.provided: dict[str, float] = {}
        self._saved: list = []

    def provide(self, values: dict):
        """Take the values (program units) of read-only names (``_hal[...]``,
        ``_ini[...]``), keyed by the name between ``#<`` and ``>`` (case and spaces
        ignored)."""
        self.provided.update({self._name(k): float(v) for k, v in values.items()})

    @staticmethod
    def _name(key: str) -> str:
        return "".join(key.split()).lower()

    def __getitem__(self, key):
        if isinstance(key, str):
            return self.named(self._name(key))
        return self.number(key)

    def __setitem__(self, key, value):
        if isinstance(key, str):
            self.set_named(self._name(key), value)
        else:
            self.numbered[self._index(key)] = float(value)

    def __contains__(self, key) -> bool:
        if isinstance(key, str):
            name = self._name(key)
            return self.exists_named(name) == 1.0
        return 1 <= key <= MAX_PARAMETER

    @staticmethod
    def _index(key) -> int:
        index = int(round(key))
        if abs(index - key) > 1e-6:
            raise ParameterError(f"Parameter number {key} is not an integer")
        if not 1 <= index <= MAX_PARAMETER:
            raise ParameterError("Parameter number out of range")
        return index

    def number(self, key) -> float:
        """Value of numbered parameter ``key`` (a float close to an integer is accepted)."""
        return self.numbered[self._index(key)]

    def named(self, name: str) -> float:
        """Value of the normalised (lower case, no spaces) named parameter ``name``."""
        table = self.globals if name.startswith("_") else self.locals
        try:
            return table[name]
        except KeyError:
            if name in ALIASES:
                return self.numbered[ALIASES[name]]
            if name in self.provided:
                return self.provided[name]
            message = f"Named parameter #<{name}> not defined"
            if is_read_only(name):
                message += (f": give it in the machine file's [parameters] table "
                            f"(\"{name}\" = VALUE) or with --param '{name}=VALUE'")
            raise ParameterError(message) from None

    def shown(self, name: str):
        """A named parameter's value for a (DEBUG,...) comment: None when it is unset."""
        try:
            return self.named(name)
        except ParameterError:
            return None

    def set_named(self, name: str, value: float):
        if is_read_only(name):
            raise ParameterError(f"Cannot assign to read-only parameter #<{name}>")
        (self.globals if name.startswith("_") else self.locals)[name] = float(value)

    def exists_number(self, key) -> float:
        """EXISTS of a numbered parameter: 1.0 inside 1..5602, else 0.0."""
        return 1.0 if 1 <= round(key) <= MAX_PARAMETER else 0.0

    def exists_named(self, name: str) -> float:
        table = self.globals if name.startswith("_") else self.locals
        return 1.0 if name in table or name in ALIASES or name in self.provided else 0.0

    @property
    def depth(self) -> int:
        """Subroutine calls below the main program."""
        return len(self._saved)

    def push(self, args=()):
        """Enter a subroutine call: save #1-#30 and the local named parameters, set #1.. to
        ``args`` and the rest of #1-#30 to 0 (as LinuxCNC)."""
        if len(args) > SUB_PARAMS:
            raise ParameterError(f"more than {SUB_PARAMS} subroutine arguments")
        self._saved.append((self.numbered[1:SUB_PARAMS + 1], self.locals))
        values = [float(a) for a in args]
        self.numbered[1:SUB_PARAMS + 1] = values + [0.0] * (SUB_PARAMS - len(values))
        self.locals = {}
        self.globals["_call_level"] = float(len(self._saved))

    def pop(self, value=None):
        """Leave a call: restore the caller's #1-#30 and locals; set #<_value> to ``value``
        (0 when None) and #<_value_returned> to 1 or 0."""
        saved, self.locals = self._saved.pop()
        self.numbered[1:SUB_PARAMS + 1] = saved
        self.globals["_value"] = 0.0 if value is None else float(value)
        self.globals["_value_returned"] = 0.0 if value is None else 1.0
        self.globals["_call_level"] = float(len(self._saved))


def format_number(value: float) -> str:
    """A float as G-code text without exponent notation, round-trip exact."""
    text = repr(value)
    if "e" in text or "n" in text:
        if not math.isfinite(value):
            raise OverflowError("number out of range")
        text = np.format_float_positional(value, trim="-")
    return text


# -- expressions: compiled to Python source over the helpers below -------------------------------

class MacroSyntaxError(ValueError):
    """A line the macro reader cannot parse (``message`` as LinuxCNC words it)."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


def _div(a, b):
    if b == 0.0:
        raise ParameterError("Attempt to divide by zero")
    return a / b


def _mod(a, b):
    if b == 0.0:
        raise ParameterError("Attempt to divide by zero")
    r = math.fmod(a, b)
    return r + abs(b) if r < 0.0 else r     # LinuxCNC: "always calculates a positive answer"


def _pow(a, b):
    if a < 0.0 and not (math.isfinite(b) and math.floor(b) == b):
        raise ParameterError("Attempt to raise negative to non integer power")
    if a == 0.0 and b < 0.0:
        raise ParameterError("Attempt to divide by zero")
    return pm.power(a, b)


def _sqrt(x):
    if x < 0.0:
        raise ParameterError("Negative argument to sqrt")
    return math.sqrt(x)


def _ln(x):
    if x <= 0.0:
        raise ParameterError("Zero or negative argument to ln")
    return pm.log.py_func(x)


def _acos(x):
    if not -1.0 <= x <= 1.0:
        raise ParameterError("Argument to acos out of range")
    return math.degrees(pm.acos(x))


def _asin(x):
    if not -1.0 <= x <= 1.0:
        raise ParameterError("Argument to asin out of range")
    return math.degrees(pm.asin(x))


def _round(x):
    return float(math.floor(x + 0.5)) if x >= 0.0 else -float(math.floor(-x + 0.5))


#: What expressions call as ``_m``: math's exact functions, portable_math's transcendental
#: ones (the same bits on every CPU).
_MATH = types.SimpleNamespace(
    cos=pm.cos, sin=pm.sin, tan=pm.tan, exp=pm.exp.py_func, atan2=pm.atan2,
    radians=math.radians, degrees=math.degrees, floor=math.floor, ceil=math.ceil)
_HELPERS = {
    "_div": _div, "_mod": _mod, "_pow": _pow, "_sqrt": _sqrt, "_ln": _ln, "_acos": _acos,
    "_asin": _asin, "_round": _round, "_m": _MATH, "_tol": TOLERANCE_EQUAL,
}
_UNARY = {
    "abs": "abs({})", "acos": "_acos({})", "asin": "_asin({})",
    "cos": "_m.cos(_m.radians({}))", "sin": "_m.sin(_m.radians({}))",
    "tan": "_m.tan(_m.radians({}))", "exp": "_m.exp({})", "fix": "float(_m.floor({}))",
    "fup": "float(_m.ceil({}))", "ln": "_ln({})", "round": "_round({})", "sqrt": "_sqrt({})",
}
_FUNCTION = re.compile(r"atan|exists|" + "|".join(sorted(_UNARY, key=len, reverse=True)))
# LinuxCNC's precedence (interp_read.cc): ** > * / MOD > + - > comparisons > AND OR XOR; all
# left-associative.
_BINARY = re.compile(r"\*\*|\*|/|\+|-|mod|eq|ne|gt|ge|lt|le|and|or|xor")
_PRECEDENCE = {"**": 6, "*": 5, "/": 5, "mod": 5, "+": 4, "-": 4, "eq": 3, "ne": 3,
               "gt": 3, "ge": 3, "lt": 3, "le": 3, "and": 2, "or": 2, "xor": 2}
_BINARY_SOURCE = {
    "**": "_pow({}, {})", "*": "({} * {})", "/": "_div({}, {})", "mod": "_mod({}, {})",
    "+": "({} + {})", "-": "({} - {})",
    "eq": "(1.0 if abs({} - {}) < _tol else 0.0)", "ne": "(1.0 if abs({} - {}) >= _tol else 0.0)",
    "gt": "(1.0 if {} > {} else 0.0)", "ge": "(1.0 if {} >= {} else 0.0)",
    "lt": "(1.0 if {} < {} else 0.0)", "le": "(1.0 if {} <= {} else 0.0)",
    "and": "(1.0 if ({} != 0.0 and {} != 0.0) else 0.0)",
    "or": "(1.0 if ({} != 0.0 or {} != 0.0) else 0.0)",
    "xor": "(1.0 if (({} != 0.0) != ({} != 0.0)) else 0.0)",
}
_NUMBER = re.compile(r"[0-9]+\.?[0-9]*|\.[0-9]+")


class _Reader:
    """Recursive-descent reader of one line's code (lower case, no spaces, no comments); each
    ``read_*`` returns Python source of a float expression over P (Parameters)."""

    def __init__(self, code: str):
        self.s = code
        self.i = 0
        self.k = 0                  # constants (the line's numbers, K[k]) read so far

    def take_constant(self) -> int:
        self.k += 1
        return self.k - 1

    def peek(self, k=0) -> str:
        j = self.i + k
        return self.s[j] if j < len(self.s) else ""

    def expect(self, ch: str, message: str):
        if self.peek() != ch:
            raise MacroSyntaxError(message)
        self.i += 1

    def read_number(self) -> str:
        if self.peek() == _CONST:
            self.i += 1
            return f"K[{self.take_constant()}]"
        m = _NUMBER.match(self.s, self.i)
        if m is None:
            tail = self.s[self.i:self.i + 10]
            raise MacroSyntaxError(f"Bad number format (conversion failed) parsing '{tail}'")
        self.i = m.end()
        return repr(float(m.group()))

    def read_value(self) -> str:
        """A real value: number, [expression], #parameter, function, or a signed value."""
        c = self.peek()
        if c == "[":
            return self.read_expression()
        if c == "#":
            return self.read_parameter()
        if c in "+-" and self.peek(1) and self.peek(1) not in _DIGITISH:
            self.i += 1
            value = self.read_value()
            return f"(-{value})" if c == "-" else value
        if c.isalpha():
            return self.read_function()
        if c in "+-":
            self.i += 1
            number = self.read_number()
            return f"(-{number})" if c == "-" else number
        return self.read_number()

    def read_expression(self) -> str:
        self.expect("[", "Expected [ starting expression")
        values, ops = [self.read_value()], []
        while True:
            if self.peek() == "]":
                self.i += 1
                break
            m = _BINARY.match(self.s, self.i)
            if m is None:
                if not self.peek():
                    raise MacroSyntaxError("Unclosed expression")
                raise MacroSyntaxError(f"Unknown operation starting with {self.peek()}")
            op = m.group()
            self.i = m.end()
            while ops and _PRECEDENCE[ops[-1]] >= _PRECEDENCE[op]:
                right, left = values.pop(), values.pop()
                values.append(_BINARY_SOURCE[ops.pop()].format(left, right))
            ops.append(op)
            values.append(self.read_value())
        while ops:
            right, left = values.pop(), values.pop()
            values.append(_BINARY_SOURCE[ops.pop()].format(left, right))
        return values[0]

    def read_function(self) -> str:
        m = _FUNCTION.match(self.s, self.i)
        if m is None:
            raise MacroSyntaxError(f"Unknown word starting with {self.peek()}")
        name = m.group()
        self.i = m.end()
        if self.peek() != "[":
            raise MacroSyntaxError("Left bracket missing after unary operation name")
        if name == "exists":
            return self.read_exists()
        arg = self.read_expression()
        if name != "atan":
            return _UNARY[name].format(arg)
        self.expect("/", "Slash missing after first atan argument")
        if self.peek() != "[":
            raise MacroSyntaxError("Left bracket missing after slash with atan")
        return f"_m.degrees(_m.atan2({arg}, {self.read_expression()}))"

    def read_exists(self) -> str:
        self.i += 1
        if self.peek() != "#":
            raise MacroSyntaxError("Expected # reading parameter")
        self.i += 1
        if self.peek() == "<":
            source = f"P.exists_named({self.read_name()!r})"
        else:
            source = f"P.exists_number({self.read_value()})"
        self.expect("]", "Expected ] reading bracketed parameter")
        return source

    def read_name(self) -> str:
        end = self.s.find(">", self.i)
        if end < 0:
            raise MacroSyntaxError("Named parameter not terminated")
        name = self.s[self.i + 1:end]
        if not name:
            raise MacroSyntaxError("Named parameter is empty")
        self.i = end + 1
        return name

    def read_target(self):
        """After '#': ('n', index source) or ('s', name)."""
        if self.peek() == "<":
            return "s", self.read_name()
        if not self.peek():
            raise MacroSyntaxError("Bad number format (conversion failed) parsing ''")
        value = self.read_value()
        try:                                   # a literal index is checked once, here
            index = Parameters._index(float(eval(value, {}, {})))
            return "n", repr(index)
        except NameError:
            return "n", value
        except ParameterError as exc:
            raise MacroSyntaxError(exc.message) from None

    def read_parameter(self) -> str:
        self.i += 1
        kind, target = self.read_target()
        if kind == "s":
            return f"P.named({target!r})"
        if target.isdigit():
            return f"N[{target}]"
        return f"P.number({target})"


# -- one source line -> a compiled _Line ----------------------------------------------------------

_KEYWORD = re.compile(r"endsub|endwhile|endrepeat|endif|elseif|else|sub|call|return|if|while|"
                      r"do|repeat|break|continue")
_OPTIONAL_VALUE = {"return", "endsub"}
_ONE_VALUE = {"if", "elseif", "while", "repeat"}
_MOTION_LETTERS = frozenset("xyzabcuvw")
_FORMAT_HELPERS = dict(_HELPERS, _fmt=format_number, _idx=Parameters._index)


class _Line:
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
_CONST = "\x01"


@lru_cache(maxsize=4096)
def compile_line(text: str) -> _Line:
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
        return _CONST

    template = _TOKEN.sub(constant, code[m.end():] if m else code)
    shape = _shape(template, _active(comments))
    if shape.plain is not None:
        line = _Line()
        line.plain, line.motion = text, shape.motion
        return line
    bound = {"K": tuple(float(c) for c in consts), "S": tuple(consts), "C": tuple(comments)}
    line = _Line()
    line.keyword, line.key, line.m99, line.motion = \
        shape.keyword, shape.key, shape.m99, shape.motion
    line.fn = partial(shape.fn, **bound)
    line.m98 = partial(shape.m98, **bound) if shape.m98 else False
    return line


@lru_cache(maxsize=4096)
def _shape(template: str, printed: tuple) -> _Line:
    """The compiled shape of a line: functions of (P, N, K, S, C), K/S the line's numbers as
    floats/text, C its comments; ``printed`` holds the active comment to expand (see
    _active; None for the others, taken from C)."""
    r = _Reader(template)
    line = _Line()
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
_DIGITISH = frozenset("0123456789." + _CONST)


def _literal_word(r: _Reader, letter: str):
    """(letter, value source, text source, static text or None) of a word with a number."""
    m = _LITERAL.match(r.s, r.i)
    r.i = m.end()
    text = m.group()
    if _CONST not in text:
        return letter, repr(float(text)) if text.strip("+-") else "0.0", repr(text), text
    k = r.take_constant()
    sign = text[:-1]
    return letter, f"({'-' if sign == '-' else ''}K[{k}])", f"{sign!r} + S[{k}]", None


def _read_words(r: _Reader):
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
                    nxt in "+-" and nxt and after and after not in _DIGITISH):
                value = r.read_value()
                words.append((c, value, None, None))
                dynamic = True
            else:
                words.append(_literal_word(r, c))
        else:                          # not RS274NGC: left for the block parser to refuse
            words.append(("", None, repr(c), c))
            r.i += 1
    return words, assigns, dynamic


def _compile_oword(r: _Reader, line: _Line) -> _Line:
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


# -- cursors over line sequences -------------------------------------------------------------------

class _Stream:
    """The program's lines, read lazily. Lines from the oldest held position on are kept so
    that loops can jump back; only the last line read is kept while nothing is held."""

    def __init__(self, lines):
        self.it = iter(lines)
        self.buf: list = []
        self.base = self.pos = 0
        self.holds: list[int] = []

    def next(self):
        k = self.pos - self.base
        if k < len(self.buf):
            item = self.buf[k]
        else:
            item = next(self.it, None)
            if item is None:
                return None
            if self.holds:
                self.buf.append(item)
            else:                       # keep only the line just read (a loop may hold it)
                self.buf, self.base = [item], self.pos
        self.pos += 1
        return item

    def seek(self, pos: int):
        self.pos = pos

    def hold(self, pos: int):
        self.holds.append(pos)

    def release(self, pos: int):
        self.holds.remove(pos)
        keep = min(self.holds + [self.pos - 1])
        if keep > self.base:
            del self.buf[:keep - self.base]
            self.base = keep


class _List:
    """A recorded subroutine body."""

    def __init__(self, lines):
        self.lines = lines
        self.pos = 0

    def next(self):
        if self.pos >= len(self.lines):
            return None
        self.pos += 1
        return self.lines[self.pos - 1]

    def seek(self, pos: int):
        self.pos = pos

    def hold(self, pos: int):
        pass

    def release(self, pos: int):
        pass


class _Sub:
    __slots__ = ("kind", "lines", "origin")

    def __init__(self, kind, lines, origin):
        self.kind, self.lines, self.origin = kind, lines, origin


class _Frame:
    """One level of execution: main program, O-word subroutine ("sub") or M98 ("fanuc")."""

    __slots__ = ("cur", "kind", "key", "blocks", "origin", "line", "count")

    def __init__(self, cur, kind, key=None, origin=None, line=0, count=1):
        self.cur, self.kind, self.key, self.origin = cur, kind, key, origin
        self.blocks: list = []          # open if/while/do/repeat: [kind, key, pos, count, line]
        self.line, self.count = line, count


class _Exit(Exception):
    """Top-level M99 or a second '%': the program ends here."""


_M98_M99 = re.compile(r"[mM]\s*0*9\s*[89]")


def _is_plain(text: str) -> bool:
    """True for a line the macro layer passes unchanged: no '#', '[', O, '%', '/', M98/M99
    (substring tests, about 0.1 us a line)."""
    return not ("#" in text or "[" in text or "o" in text or "O" in text or "%" in text
                or "/" in text or (("M" in text or "m" in text) and _M98_M99.search(text)))


_OLINE = re.compile(r"\s*/?\s*(?:[nN]\s*[0-9.]+\s*)?[oO]")
_LOOP_END = {"while": "endwhile", "do": "while", "repeat": "endrepeat"}


def expand(lines, params: Parameters, program_dir=None, search_path=(), block_delete=False):
    """Yield (line number, plain G-code text) for the (line number, text) pairs of ``lines``,
    executing parameter settings and O-words as LinuxCNC does. ``program_dir`` and
    ``search_path`` (folders) are searched for ``name.ngc`` when ``O<name> call`` names a
    subroutine the program does not define; ``block_delete`` skips lines that start with '/'
    (else the slash is dropped and the line runs). Raises gcode.GCodeError."""
    return _Expander(lines, params, program_dir, search_path, block_delete).run()


class _Expander:
    def __init__(self, lines, params, program_dir, search_path, block_delete):
        self.p = params
        self.main = _Stream(lines)
        self.frames = [_Frame(self.main, "main")]
        self.dirs = ([program_dir] if program_dir is not None else []) + list(search_path)
        self.block_delete = block_delete
        self.subs: dict[str, _Sub] = {}
        self.percent = False
        self.idle = 0

    def run(self):
        frames = self.frames
        while frames:
            f = frames[-1]
            item = f.cur.next()
            if item is None:
                self._frame_end(f)
                continue
            n, text = item
            deep = len(frames) > 1 or f.blocks
            if not deep and _is_plain(text):
                yield item
                continue
            try:
                out, motion = self._block(f, n, text)
            except (ParameterError, MacroSyntaxError) as exc:
                line, where = self._where(f, n)
                raise GCodeError(line, where + exc.message) from None
            except OverflowError:
                line, where = self._where(f, n)
                raise GCodeError(line, where + "number out of range") from None
            except _Exit:
                return
            if deep:
                self.idle = 0 if motion else self.idle + 1
                if self.idle > MAX_IDLE_BLOCKS:
                    raise GCodeError(self._where(f, n)[0], f"{MAX_IDLE_BLOCKS} blocks in "
                                     "loops or subroutines without an axis word: endless loop")
            if out:
                yield (f.line if f.origin else n), out

    def _where(self, f, n):
        if f.origin is None:
            return n, ""
        return f.line, f"{os.path.basename(f.origin)}:{n}: "

    def _frame_end(self, f):
        if f.blocks:
            kind, key, _pos, _count, line = f.blocks[-1]
            raise GCodeError(self._where(f, line)[0],
                             f"missing O{key} {_LOOP_END.get(kind, 'endif')}")
        if f.kind == "main":
            self.frames.pop()
        else:
            self._return(f, None)

    def _block(self, f, n, text):
        """Execute one line of frame ``f``: (text to yield or None, has an axis word)."""
        s = text.lstrip()
        if s.startswith("/"):
            if self.block_delete:
                return None, False
            text = s[1:]
            s = text.lstrip()
        if s.startswith("%"):
            if self.percent or len(self.frames) > 1:
                raise _Exit
            self.percent = True
            return None, False
        line = compile_line(text)
        if line.plain is not None:
            return line.plain, line.motion
        self.p.globals["_line"] = float(n)
        if line.keyword is not None:
            self._oword(f, n, line)
            return None, False
        out, assigns = line.fn(self.p, self.p.numbered)
        if line.m98:
            target, loops = line.m98(self.p, self.p.numbered)
        for kind, target_, value in assigns:
            if kind:
                self.p.set_named(target_, value)
            else:
                self.p.numbered[target_] = value
        if line.m98:
            self._m98(f, n, target, loops)
        elif line.m99:
            self._m99(f, n)
        return out, line.motion

    # -- O-words ---------------------------------------------------------------------------
    def _oword(self, f, n, line):
        key, args = line.fn(self.p, self.p.numbered)
        kw = line.keyword
        if kw == "sub":
            if f.kind != "main":
                raise MacroSyntaxError("Nested subroutine definition")
            self._register(key, self._record(f.cur, key, n, "sub"), f.origin)
        elif kw == "":
            if f.kind != "main" or f.blocks:
                raise MacroSyntaxError(f"O{key} without a keyword inside a subroutine or loop")
            # at the top of the main program a bare O-word is its title (Fanuc O1 ... M30)
        elif kw in ("endsub", "return"):
            if f.kind != "sub":
                raise MacroSyntaxError(f"O{key} {kw} outside a subroutine")
            self._return(f, args[0] if args else None)
        elif kw == "call":
            sub = self._find(key, n)
            if sub.kind != "sub":
                raise MacroSyntaxError("Fanuc 'O....' subroutine must be called with 'M98'")
            self._call(f, n, key, sub)
            self.p.push(args)
        else:
            self._flow(f, n, key, kw, args)

    def _call(self, f, n, key, sub, count=1):
        if len(self.frames) > MAX_CALL_DEPTH:
            raise MacroSyntaxError(f"Too many nested subroutine calls (LinuxCNC allows "
                                   f"{MAX_CALL_DEPTH} below the main program)")
        line = f.line if f.origin else n
        self.frames.append(_Frame(_List(sub.lines), sub.kind, key, sub.origin, line, count))

    def _return(self, f, value):
        if f.kind == "fanuc":
            f.count -= 1
            if f.count > 0:
                f.cur.seek(0)
                return
        self.frames.pop()
        if f.kind == "sub":
            self.p.pop(value)

    def _m98(self, f, n, target, loops):
        if target is None:
            raise MacroSyntaxError("Found 'm98' code with no P-word")
        key = str(Parameters._index(target)) if target >= 1 else str(int(target))
        sub = self._find(key, n)
        if sub.kind != "fanuc":
            raise MacroSyntaxError("RS274NGC 'O... sub' subroutine must be called with "
                                   "'O... call', not 'M98'")
        count = int(round(loops))
        if count > 0:
            self._call(f, n, key, sub, count)

    def _m99(self, f, n):
        if f.kind == "fanuc":
            self._return(f, None)
        elif f.kind == "main":
            raise _Exit          # M99 in the main program ends it (LinuxCNC's rs274 does)
        else:
            raise MacroSyntaxError("RS274NGC 'O... sub' subroutine must end with "
                                   "'O... endsub', not 'M99'")

    def _flow(self, f, n, key, kw, args):
        """if/elseif/else/endif, while/endwhile, do/while, repeat/endrepeat, break, continue."""
        cur, top = f.cur, (f.blocks[-1] if f.blocks else None)
        is_top = top is not None and top[1] == key
        if kw == "if":
            if args[0] != 0.0:
                f.blocks.append(["if", key, 0, 0, n])
            else:
                self._skip_if(f, key, n)
        elif kw in ("elseif", "else", "endif"):
            if not (is_top and top[0] == "if"):
                raise MacroSyntaxError(f"O{key} {kw} without a matching O{key} if")
            f.blocks.pop()
            if kw != "endif":
                self._skip(f, key, ("endif",), n)
        elif kw == "while" and is_top and top[0] == "do":
            self._loop_end(f, top, args[0] != 0.0)
        elif kw == "while":
            if args[0] != 0.0:
                f.blocks.append(["while", key, cur.pos - 1, 0, n])
                cur.hold(cur.pos - 1)
            else:
                self._skip(f, key, ("endwhile",), n)
        elif kw == "do":
            f.blocks.append(["do", key, cur.pos, 0, n])
            cur.hold(cur.pos)
        elif kw == "repeat":
            count = _round(args[0])
            if count > 0:
                f.blocks.append(["repeat", key, cur.pos, count, n])
                cur.hold(cur.pos)
            else:
                self._skip(f, key, ("endrepeat",), n)
        elif kw in ("endwhile", "endrepeat"):
            kind = kw[3:]
            if not (is_top and top[0] == kind):
                raise MacroSyntaxError(f"O{key} {kw} without a matching O{key} {kind}")
            self._loop_end(f, top, kind == "while" or top[3] > 1)
        else:
            self._break(f, n, key, kw)

    def _loop_end(self, f, block, again):
        """At a loop's end: jump back (a while re-reads its condition line) or leave it."""
        if block[0] == "repeat":
            block[3] -= 1
        if again:
            f.cur.seek(block[2])
            if block[0] == "while":
                f.blocks.pop()
                f.cur.release(block[2])
        else:
            f.blocks.pop()
            f.cur.release(block[2])

    def _break(self, f, n, key, kw):
        loops = [b for b in f.blocks if b[1] == key and b[0] in _LOOP_END]
        if not loops:
            raise MacroSyntaxError(f"O{key} {kw} outside an O{key} loop")
        block = loops[-1]
        while f.blocks[-1] is not block:
            f.blocks.pop()
        end = _LOOP_END[block[0]]
        if kw == "continue" and block[0] == "while":
            self._loop_end(f, block, True)
            return
        line = self._skip(f, key, (end,), n)
        if kw == "continue":
            args = line.fn(self.p, self.p.numbered)[1]
            self._loop_end(f, block, args[0] != 0.0 if block[0] == "do" else block[3] > 1)
        else:
            f.blocks.pop()
            f.cur.release(block[2])

    # -- skipping, recording and finding subroutines ---------------------------------------
    def _okey(self, line):
        if line.key is not None:
            return line.key
        try:
            return line.fn(self.p, self.p.numbered)[0]
        except (ParameterError, OverflowError):
            return None

    @staticmethod
    def _oword_line(text):
        """The compiled O-word line of ``text``, or None for any other line."""
        if _OLINE.match(text) is None:
            return None
        s = text.lstrip()
        try:
            line = compile_line(s[1:] if s.startswith("/") else text)
        except MacroSyntaxError:
            return None
        return line if line.keyword is not None else None

    def _skip(self, f, key, kinds, n):
        """Read past lines of ``f`` without running them, up to O``key`` with a keyword in
        ``kinds``; returns that compiled line."""
        while True:
            item = f.cur.next()
            if item is None:
                raise MacroSyntaxError(f"missing O{key} {' or '.join(kinds)}")
            line = self._oword_line(item[1])
            if line is not None and line.keyword in kinds and self._okey(line) == key:
                return line

    def _skip_if(self, f, key, n):
        while True:
            line = self._skip(f, key, ("elseif", "else", "endif"), n)
            if line.keyword == "endif":
                return
            if line.keyword == "else" or line.fn(self.p, self.p.numbered)[1][0] != 0.0:
                f.blocks.append(["if", key, 0, 0, n])
                return

    def _record(self, cur, key, n, kind, origin=None):
        """The body of subroutine ``key`` (its lines up to and including O``key`` endsub, or
        the M99 line of a Fanuc subprogram), read from ``cur`` after its first line ``n``."""
        lines = []
        while True:
            item = cur.next()
            if item is None:
                end = "endsub" if kind == "sub" else "M99"
                self._record_error(origin, n, f"missing {end} of O{key}")
            lines.append(item)
            m, text = item
            line = self._oword_line(text)
            if line is not None:
                same = self._okey(line) == key
                if line.keyword in ("sub", "") and not (kind == "fanuc" and line.keyword == ""
                                                       and not same):
                    self._record_error(origin, m, "Nested subroutine definition")
                if line.keyword == "endsub" and same:
                    if kind == "sub":
                        return lines
                    self._record_error(origin, m, "Fanuc 'O....' subroutine definition must "
                                       "end with 'M99'")
            elif _M98_M99.search(text):
                try:
                    m99 = compile_line(text.lstrip().lstrip("/")).m99
                except MacroSyntaxError:
                    m99 = False
                if m99 and kind == "fanuc":
                    return lines
                if m99:
                    self._record_error(origin, m, "RS274NGC 'O... sub' subroutine must end "
                                       "with 'O... endsub', not 'M99'")

    @staticmethod
    def _record_error(origin, line, message):
        if origin is None:
            raise GCodeError(line, message)
        raise MacroSyntaxError(f"{os.path.basename(origin)}:{line}: {message}")

    def _register(self, key, lines, origin, kind="sub"):
        self.subs.setdefault(key, _Sub(kind, lines, origin))

    def _find(self, key, n):
        """The subroutine ``key``: defined already, later in the program (read ahead and
        kept), or (named ones) in ``name.ngc`` in the program's folder or the search path."""
        if key in self.subs:
            return self.subs[key]
        main = self.main
        start = main.pos
        main.hold(start)
        refused = None
        try:
            while key not in self.subs:
                item = main.next()
                if item is None or (self.percent and item[1].lstrip().startswith("%")):
                    break
                line = self._oword_line(item[1])
                if line is None or line.keyword not in ("sub", ""):
                    continue
                kind, k = ("sub" if line.keyword else "fanuc"), self._okey(line)
                try:
                    self._register(k, self._record(main, k, item[0], kind), None, kind)
                except GCodeError as exc:
                    if kind == "sub":
                        raise
                    if k == key:    # else a bare O-word may be a program title
                        refused = exc
        finally:
            main.seek(start)
            main.release(start)
        if key not in self.subs and refused is not None:
            raise refused
        if key not in self.subs and key.startswith("<"):
            self._load_file(key)
        if key not in self.subs:
            raise MacroSyntaxError(f"Unknown subroutine O{key}" + (
                f" (no {key[1:-1]}.ngc in {', '.join(map(str, self.dirs)) or 'no folder'})"
                if key.startswith("<") else ""))
        return self.subs[key]

    def _load_file(self, key):
        for folder in self.dirs:
            path = os.path.join(folder, key[1:-1] + ".ngc")
            if not os.path.isfile(path):
                continue
            try:
                with open(path, "rb") as fh:
                    raw = fh.read().decode("ascii")
            except (OSError, UnicodeDecodeError) as exc:
                raise MacroSyntaxError(f"{path}: cannot read ({exc})") from None
            cur = _List([(i, t) for i, t in enumerate(raw.splitlines(), start=1)])
            while (item := cur.next()) is not None:
                line = self._oword_line(item[1])
                if line is not None and line.keyword == "sub" and self._okey(line) == key:
                    self._register(key, self._record(cur, key, item[0], "sub", path), path)
                    return
            raise MacroSyntaxError(f"{path} does not define O{key} sub")
