"""Expressions (expressions.py): LinuxCNC's operators, functions and precedence against
hand-computed values (angles in degrees)."""

import math

import pytest

from .expanding import error, value


@pytest.mark.parametrize("expr, expected", [
    ("[1+2]", 3.0), ("[5-7]", -2.0), ("[3*4]", 12.0), ("[7/2]", 3.5), ("[2**10]", 1024.0),
    ("[7 MOD 3]", 1.0), ("[-7 MOD 3]", 2.0), ("[7 MOD -3]", 1.0), ("[7.5 MOD 2]", 1.5),
    ("[1 EQ 1]", 1.0), ("[1 EQ 1.00001]", 1.0), ("[1 EQ 1.001]", 0.0), ("[1 NE 2]", 1.0),
    ("[2 GT 1]", 1.0), ("[1 GT 1]", 0.0), ("[1 GE 1]", 1.0), ("[1 LT 2]", 1.0),
    ("[2 LE 1]", 0.0), ("[1 AND 0]", 0.0), ("[2 AND 3]", 1.0), ("[0 OR 0]", 0.0),
    ("[0 OR 5]", 1.0), ("[1 XOR 1]", 0.0), ("[1 XOR 0]", 1.0),
    ("ABS[-2.5]", 2.5), ("ACOS[0.5]", 60.0), ("ASIN[0.5]", 30.0), ("ATAN[1]/[-1]", 135.0),
    ("COS[60]", 0.5), ("SIN[30]", 0.5), ("TAN[45]", 1.0), ("EXP[1]", math.e),
    ("LN[1]", 0.0), ("SQRT[16]", 4.0), ("FIX[-2.5]", -3.0), ("FIX[2.7]", 2.0),
    ("FUP[2.1]", 3.0), ("FUP[-2.7]", -2.0), ("ROUND[2.5]", 3.0), ("ROUND[-2.5]", -3.0),
    ("ROUND[2.4]", 2.0), ("-[1+1]", -2.0), ("+[2]", 2.0), ("[-SQRT[4]]", -2.0),
    ("[1.]", 1.0), ("[.5]", 0.5), ("[ 1 + 2 ]", 3.0), ("[sin[90]]", 1.0),
])
def test_operator_and_function_values(expr, expected):
    assert value(expr) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("expr, expected", [
    ("[2+3*4]", 14.0), ("[2*3**2]", 18.0), ("[2**3**2]", 64.0), ("[10-2-3]", 5.0),
    ("[8/2/2]", 2.0), ("[1+1 EQ 2]", 1.0), ("[1 LT 2 AND 3 LT 2]", 0.0),
    ("[1 OR 0 AND 0]", 0.0), ("[-2**2]", 4.0), ("[2*[3+4]]", 14.0), ("[12/3 MOD 3]", 1.0),
    ("[1+2 GT 2 OR 0]", 1.0),
])
def test_precedence_is_linuxcnc_s(expr, expected):
    """** > * / MOD > + - > comparisons > AND OR XOR, each level left to right."""
    assert value(expr) == expected


def test_powers_of_negative_bases_and_non_finite_exponents():
    """[-1 ** 100] is 1 (beyond 64, the exponent's parity gives the sign); a NaN exponent of
    a negative base is refused like a non-integral one, not a traceback."""
    assert value("[-1 ** 100]") == 1.0
    assert error("G1 X[-2 ** [exp[1000]-exp[1000]]]").message == \
        "Attempt to raise negative to non integer power"
