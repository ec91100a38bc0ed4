"""RS274NGC expressions as LinuxCNC 2.9 reads them (interp_read.cc): ``[...]`` with its
operators and precedence, the functions (ABS ... SQRT, ATAN[y]/[x], EXISTS[#...]) and
parameter values, read by :class:`ExpressionReader` into Python source that
:mod:`cncinterp.program.line_compiler` compiles once per line shape. The source calls the checked
arithmetic in :data:`RUNTIME` (LinuxCNC's wording for a division by zero, a negative sqrt,
...); transcendental functions are portable_math's (the same bits on every CPU). Angles in
degrees.
"""

from __future__ import annotations

import math
import re
import types

from .. import portable_math as pm
from .parameters import ParameterError, Parameters

TOLERANCE_EQUAL = 0.0001        # EQ and NE compare with this slack (LinuxCNC's TOLERANCE_EQUAL)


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


def round_half_away(x):
    """ROUND as LinuxCNC's: to the nearest whole number, halves away from zero."""
    return float(math.floor(x + 0.5)) if x >= 0.0 else -float(math.floor(-x + 0.5))


#: What expressions call as ``_m``: math's exact functions, portable_math's transcendental
#: ones (the same bits on every CPU).
_MATH = types.SimpleNamespace(
    cos=pm.cos, sin=pm.sin, tan=pm.tan, exp=pm.exp.py_func, atan2=pm.atan2,
    radians=math.radians, degrees=math.degrees, floor=math.floor, ceil=math.ceil)
#: The names the compiled source of an expression calls (its globals).
RUNTIME = {
    "_div": _div, "_mod": _mod, "_pow": _pow, "_sqrt": _sqrt, "_ln": _ln, "_acos": _acos,
    "_asin": _asin, "_round": round_half_away, "_m": _MATH, "_tol": TOLERANCE_EQUAL,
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
#: Stands in a line's code for one of its numbers (a constant of the line's compiled shape).
CONSTANT = "\x01"
#: The characters a number starts with (after its sign).
NUMBER_CHARS = frozenset("0123456789." + CONSTANT)


class ExpressionReader:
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
        if self.peek() == CONSTANT:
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
        if c in "+-" and self.peek(1) and self.peek(1) not in NUMBER_CHARS:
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
            index = Parameters.index_of(float(eval(value, {}, {})))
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

