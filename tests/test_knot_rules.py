"""Chapter-4 rules one by one against hand-computed values (NOTES.md's corrected formulas), for
the thesis's windows and the ramp."""

import math

import numpy as np
import pytest

from cncinterp.timing.knot_rules import solve_knot
from cncinterp.timing.knot_windows import window
from cncinterp.timing.kinds import HALF_NEXT, HALF_PREV, MEAN, RAMP

A = 5000.0
INV = np.array([1 / A, 1 / A])


def accel(a, b, x0, x1, kind=MEAN):
    """Acceleration at the knot, per axis (4.7 for MEAN)."""
    return (np.asarray(x1) / b - np.asarray(x0) / a) / window(a, b, kind)


def notes_412(T, dx_i, dx_next, amax):
    """NOTES.md (4.12): dt_{i+1} with dt_i = T fixed, the axis accelerating."""
    c = T * T + 2 * abs(dx_i) / amax
    return (-c + math.sqrt(c * c + 8 * abs(dx_next) * T * T / amax)) / (2 * T)


def test_rule_2x_acceleration_matches_4_12():
    T, x0, x1 = 1e-4, 1e-3, 4e-3
    a, b = solve_knot(T, T, np.array([x0, 0.0]), np.array([x1, 0.0]), INV, MEAN)
    assert a == T
    assert b == pytest.approx(notes_412(T, x0, x1, A), rel=1e-12)
    assert accel(a, b, [x0, 0], [x1, 0])[0] == pytest.approx(A, rel=1e-9)


def test_rule_2xb_deceleration_is_4_12_swapped():
    T, x0, x1 = 1e-4, 4e-3, 1e-3
    a, b = solve_knot(T, T, np.array([x0, 0.0]), np.array([x1, 0.0]), INV, MEAN)
    assert b == T
    assert a == pytest.approx(notes_412(T, x1, x0, A), rel=1e-12)
    assert accel(a, b, [x0, 0], [x1, 0])[0] == pytest.approx(-A, rel=1e-9)


def test_rule_2xc_reversal_4_16():
    x0, x1 = 2e-3, -2e-3
    a, b = solve_knot(1e-5, 1e-5, np.array([x0, 0.0]), np.array([x1, 0.0]), INV, MEAN)
    t = math.sqrt(abs(x1 - x0) / A)
    assert a == pytest.approx(t) and b == pytest.approx(t)
    assert abs(accel(a, b, [x0, 0], [x1, 0])[0]) == pytest.approx(A, rel=1e-9)


def test_rule_2xy_two_axes_in_conflict_matches_the_closed_form():
    # X speeds up while Y slows down: neither time alone can satisfy both (Fig. 4.10).
    x0, x1 = np.array([1e-3, 4e-3]), np.array([4e-3, 1e-3])
    a, b = solve_knot(1e-5, 1e-5, x0, x1, INV, MEAN)
    p_i, p_n, q_i, q_n = x0[0] / A, x1[0] / A, x0[1] / A, x1[1] / A
    sx, sy = 1.0, -1.0
    rho = (sx * p_i - sy * q_i) / (sx * p_n - sy * q_n)
    b_notes = math.sqrt(2 * sx * (p_n - p_i / rho) / (1 + rho))
    assert b == pytest.approx(b_notes, rel=1e-6)
    assert a == pytest.approx(rho * b_notes, rel=1e-6)
    g = accel(a, b, x0, x1)
    assert g == pytest.approx([A, -A], rel=1e-6)


def test_feasible_knot_is_left_alone():
    x = np.array([1e-3, 0.0])
    assert solve_knot(1e-3, 1e-3, x, x, INV, MEAN) == (1e-3, 1e-3)


@pytest.mark.parametrize("kind", [MEAN, RAMP, HALF_PREV, HALF_NEXT])
@pytest.mark.parametrize("x0,x1", [([1e-3, 0], [4e-3, 0]), ([4e-3, 1e-3], [1e-3, 3e-3]),
                                   ([2e-3, -1e-3], [-2e-3, 1e-3]), ([3e-3, 0], [0, 3e-3])])
def test_every_kind_ends_on_or_inside_the_limit(kind, x0, x1):
    x0, x1 = np.array(x0, float), np.array(x1, float)
    a, b = solve_knot(2e-5, 3e-5, x0, x1, INV, kind)
    assert a >= 2e-5 and b >= 3e-5
    g = np.abs(accel(a, b, x0, x1, kind)) / A
    assert g.max() <= 1 + 1e-9
    assert g.max() >= 1 - 1e-6          # on the limit: no time was given away


def test_corner_with_ramp_window_takes_the_symmetric_solution():
    # A right-angle corner between two equal increments: equal times sqrt(l / A).
    x0, x1 = np.array([2.8e-3, 0.0]), np.array([0.0, 2.8e-3])
    a, b = solve_knot(1e-5, 1e-5, x0, x1, INV, RAMP)
    assert a == pytest.approx(math.sqrt(2.8e-3 / A)) and b == pytest.approx(a)
