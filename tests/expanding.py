"""Helpers of the macro layer's tests (test_parameters, test_expressions, test_line_compiler,
test_oword): a program text through oword.expand, and what it expands to or the error it
raises."""

import re

import pytest

from cncinterp.program.oword import expand
from cncinterp.program.parameters import Parameters
from cncinterp.stream.errors import GCodeError

from .conftest import lines_of

_END = re.compile(r"^\s*m0*(2|30)\b", re.IGNORECASE)


def run(text, params=None, **kw):
    """Expanded (line, text) pairs of a program up to M2/M30 (where the interpreter stops
    reading), blank lines dropped."""
    out = []
    for n, t in expand(lines_of(text), params or Parameters(), **kw):
        if t.strip():
            out.append((n, t))
        if _END.match(t):
            break
    return out


def texts(text, **kw):
    """The expanded texts of a program (see run)."""
    return [t for _, t in run(text, **kw)]


def value(expression, params=None):
    """The number an expression expands to."""
    (_, t), = run(f"G1 X{expression}", params)
    return float(t.split("x")[1])


def error(text, **kw):
    """The GCodeError expanding ``text`` raises (the test fails if it raises none)."""
    with pytest.raises(GCodeError) as info:
        run(text, **kw)
    return info.value
