"""The line compiler (line_compiler.py): numbers written without exponent, lines of one shape
compiled once, and the parameters of active (DEBUG,...) comments with their format words."""

import pytest

from cncinterp.program import line_compiler
from cncinterp.program.line_compiler import format_number
from cncinterp.program.parameters import Parameters

from .expanding import error, texts, value


def test_numbers_are_written_without_exponent():
    assert format_number(1e-7) == "0.0000001"
    assert format_number(1.5e17) == "150000000000000000"
    assert float(format_number(0.1 + 0.2)) == 0.1 + 0.2
    assert value("[1/3]") == 1 / 3


def test_lines_differing_in_numbers_share_a_shape_and_keep_their_numbers():
    prog = "#1=2\nG1 X[1+2] Y-1.5 Z#1 F100 (a)\nG1 X[4+5] Y+.25 Z#1 F200 (b)\nN30 G1 X-[#1] Y1."
    assert texts(prog) == ["g1 x3.0 y-1.5 z2.0 f100 (a)", "g1 x9.0 y+.25 z2.0 f200 (b)",
                           "g1 x-2.0 y1."]
    line_compiler.compile_line("G1 X[7*3] Y#1")
    before = line_compiler._shape.cache_info().hits
    assert line_compiler.compile_line("G1 X[8*3] Y#1").fn(Parameters(), [0.0] * 5603)[0] == \
        "g1 x24.0 y0.0"
    assert line_compiler._shape.cache_info().hits == before + 1


def shown(body, setup="#1=1.123456789"):
    """The text of ``(DEBUG,body)`` after expansion, ``setup`` run before it."""
    (t,) = [t for t in texts(f"{setup}\n(DEBUG,{body})") if "(DEBUG," in t]
    return t[t.index("(DEBUG,") + 7:-1]


@pytest.mark.parametrize("body, setup, said", [
    # no format word: 6 decimals (printf's %lf)
    (" v=#1", "#1=1.123456789", " v=1.123457"),
    (" v=#1", "#1=-2", " v=-2.000000"),
    # %d: 0 decimals, rounded to nearest (ties to even on the binary value), not truncated
    (" %d#1", "#1=2.7", " 3"), (" %d#1", "#1=2.5", " 2"), (" %d#1", "#1=3.5", " 4"),
    (" %d#1", "#1=-0.6", " -1"), (" %d#1", "#1=1.4999", " 1"),
    # %f: 4 decimals
    (" %f#1", "#1=1.123456789", " 1.1235"), (" %f#1", "#1=2", " 2.0000"),
    # %.Nf: N (one digit) decimals
    (" %.7f#1", "#1=1.123456789", " 1.1234568"), (" %.2f#1", "#1=3.14159", " 3.14"),
    (" %.0f#1", "#1=3.6", " 4"), (" %.9f#1", "#1=[1/3]", " 0.333333333"),
    # a format word sets every value after it, until the next one; it need not touch them
    (" %f a=#1 b=#2 %d c=#1 d=#2", "#1=1.23456\n#2=2.5", "  a=1.2346 b=2.5000  c=1 d=2"),
    (" a=#1 %.1fb=#1", "#1=0.25", " a=0.250000 b=0.2"),
    # not format words: printed as LinuxCNC prints them
    (" %.12f#1", "#1=0.5", " .12f0.500000"),        # two digits: the '%' is dropped
    (" %.x", "", " .x"), (" %.f", "", " .f"), (" 50% %s %", "", " 50% %s %"),
    (" %%d#1", "#1=7", " %7"),
    # unset or unknown parameters
    (" #<nothing>", "", " ######"), (" #6000", "", " ######"), (" #0", "", " 0.000000"),
    (" %d#<_unset_global>", "", " ######"),
    # '#' before anything but a digit or '<' prints itself; no indirection
    (" # of holes: #1", "#1=3", " # of holes: 3.000000"), (" ##1", "#1=2", " #2.000000"),
    # names: blanks dropped, case ignored; globals and predefined names
    (" #< My Val >", "#<myval>=4", " 4.000000"), (" #<_g>", "#<_g>=-1.5", " -1.500000"),
    (" %d#<_call_level>", "", " 0"),
    # near zero prints 0 (no "-0.000000"); 30 characters or more print "######"
    (" #1", "#1=-0.0000001", " 0.000000"), (" %f#1", "#1=-0.0000001", " 0.0000"),
    (" #1", "#1=[10**22]", " ######"), (" %d#1", "#1=[10**22]", " 10000000000000000000000"),
    (" %.3f#1", "#1=[10**21]", " 1000000000000000000000.000"),
    # text without parameters or format words is unchanged
    (" plain text, 100 (mm)", "", " plain text, 100 (mm)"),
])
def test_debug_comment_formats(body, setup, said):
    if "(mm)" in body:          # a nested comment is refused: check the text on its own
        body, said = body.replace("(mm)", "mm"), said.replace("(mm)", "mm")
    assert shown(body, setup) == said


def test_which_comments_are_expanded():
    """(DEBUG,...), (PRINT,...) and (LOG,...) expand; (MSG,...) and plain comments, a
    keyword with a blank before its comma, and any comment but a line's last ( ) one stay
    as written (LinuxCNC acts on the last comment of a line only)."""
    got = texts("#1=2\n(PRINT, %d#1)\n(log,x=#1)\n(MSG, %d#1)\n(note #1 %d)\n"
                "(DEBUG , #1)\nG0 X1 (DEBUG, a=#1) (last)\nG0 X2 (first) (  debug,b=#1)\n"
                "G0 X3 (debug,c=#1) ; a semicolon comment is not active")
    assert got == ["(PRINT, 2)", "(log,x=2.000000)", "(MSG, %d#1)", "(note #1 %d)",
                   "(DEBUG , #1)", "G0 X1 (DEBUG, a=#1) (last)",
                   "g0 x2 (first) (  debug,b=2.000000)",
                   "g0 x3 (debug,c=2.000000) ; a semicolon comment is not active"]


@pytest.mark.parametrize("prog", ["G0 X0\n(DEBUG, count #)", "G0 X0\n(DEBUG, #<abc x=1)",
                                  "G0 X0\n(print,#<)"])
def test_debug_comment_with_an_unterminated_parameter_is_refused(prog):
    err = error(prog)
    assert (err.line, err.message) == (2, "Named parameter not terminated")
