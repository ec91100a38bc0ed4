"""Helpers of the interpreter's tests (test_interpreter, test_motion, test_offsets,
test_polar, test_cutter): a program's moves and their end points (mm), and tables of programs
the interpreter refuses."""

import pytest

from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter

from .conftest import lines_of, refusal, segments


def moves(text, machine):
    """The segments of a program (its stops left out)."""
    return [s for s in segments(text, machine) if not isinstance(s, Stop)]


def ends(text, machine, **kw):
    """(end points of the program's segments as lists, the Interpreter(machine, **kw) run)."""
    it = Interpreter(machine, **kw)
    return [s.end.tolist() for s in it.run(lines_of(text)) if not isinstance(s, Stop)], it


def refusal_table(machine, cases, whole=False):
    """A test that each program of ``cases`` is refused: (text, part of the message) on the
    program's last line, or (text, part of the message, line). ``machine``: a fixture's name
    or a machine; ``whole``: the message is the given text exactly."""
    rows = [(c[0], c[1], c[2] if len(c) > 2 else len(c[0].splitlines())) for c in cases]

    @pytest.mark.parametrize("text, needle, line", rows)
    def test(request, text, needle, line):
        exc = refusal(text, request.getfixturevalue(machine) if isinstance(machine, str)
                      else machine)
        assert (exc.message == needle if whole else needle in exc.message), exc.message
        assert exc.line == line
    return test
