"""The corner oracle of benchmarks/corner_oracle.py (issues 21 and 22), tested on its own:
the closed form of the corner's square, and that the motions it returns meet every limit,
the band both ways and the end, sampled between the knots and re-integrated from the
accelerations. Coarse steps keep it to a few seconds; the figures live in
benchmarks/corner_limits.py."""

import math
import sys
from pathlib import Path

import pytest

pytest.importorskip("scipy.optimize")
sys.path.append(str(Path(__file__).resolve().parents[1] / "benchmarks"))

from corner_oracle import (band_problem, check, corner_time, fastest,  # noqa: E402
                           square_problem, square_time)

THESIS = dict(vmax=[120.0, 120.0], amax=[5000.0, 5000.0], feed=120.0)
CORNER = [[0.0, 0.0], [2.5, 0.0], [2.5, 2.5]]
STEPS = 60
LP_RTOL = 1e-6           # HiGHS feasibility (1e-7) on values of order 1, with room


def assert_meets(prob, res):
    c = check(prob, res.solution)
    for key in ("accel", "velocity", "speed", "jerk", "band", "visit"):
        if key in c:
            assert c[key] <= 1 + LP_RTOL, (key, c[key])
    assert c["region_excess_mm"] <= 1e-7
    assert c["end_mm"] <= 1e-9 and c["end_speed"] <= 1e-9
    assert c["integration_mm"] <= 1e-7 and c["integration_mm_s"] <= 1e-5


@pytest.mark.parametrize("tol", [0.1, 0.8])
def test_closed_form_of_the_corner_square(tol):
    """The LP's motion is feasible for the continuous problem (limits exact at the knots,
    regions between them), so it cannot beat the closed form; and the continuous optimum's
    switching instants fall inside steps whose accelerations the LP can set to any value, so
    it loses at most about one step h = T / N (1.7 % at 60 steps; it loses far less)."""
    prob = square_problem(2.5, tol, 5000.0, 120.0)
    res = fastest(prob, STEPS)
    exact = square_time(2.5, tol, 5000.0)
    assert exact * (1 - 1e-8) <= res.time_s <= exact + res.time_s / STEPS
    assert_meets(prob, res)


@pytest.mark.parametrize("case", [
    dict(tol=0.4),
    dict(tol=0.1, jmax=[1e6, 1e6]),
    dict(tol=0.05, turn=150.0, orient=45.0),
])
def test_motion_meets_limits_and_band(case):
    """Limits, feed, jerk and the band both ways hold between the knots too."""
    turn, orient = math.radians(case.get("turn", 90.0)), math.radians(case.get("orient", 0.0))
    b = [2.5 * math.cos(orient), 2.5 * math.sin(orient)]
    pts = [[0.0, 0.0], b, [b[0] + 2.5 * math.cos(orient + turn),
                           b[1] + 2.5 * math.sin(orient + turn)]]
    prob = band_problem(pts, case["tol"], jmax=case.get("jmax"), sides=32, **THESIS)
    res = fastest(prob, STEPS)
    assert_meets(prob, res)
    # a wider band holds the narrower one (the polygons nest), so it is never slower
    narrow = fastest(band_problem(pts, 1e-3, jmax=case.get("jmax"), sides=32, **THESIS), STEPS)
    assert res.time_s < narrow.time_s


def test_three_axis_corner():
    """A corner from X into Z: the band a polygonal prism, the visit a polyhedron."""
    prob = band_problem([[0, 0, 0], [2.5, 0, 0], [2.5, 0, 2.5]], 0.1, [120, 120, 60],
                        [5000, 5000, 2000], feed=120.0, sides=8)
    res = fastest(prob, 40)
    assert_meets(prob, res)


def ruckig_rest_to_rest(length, vmax, amax, jmax):
    """Ruckig's time-optimal rest-to-rest duration (s) of ``length`` mm on one axis."""
    ruckig = pytest.importorskip("ruckig")
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [length]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    return traj.duration


@pytest.mark.parametrize("points, jmax", [
    ([[0.0, 0.0], [2.5, 0.0]], 1e5),                      # one leg
    ([[0.0, 0.0], [1.25, 0.0], [2.5, 0.0]], 1e6),         # a corner that does not turn
])
def test_jerk_lp_matches_ruckig_on_a_straight_move(points, jmax):
    """The ramp model's motion is a continuous jerk-limited one, so it cannot beat Ruckig's
    time optimum; on 40 steps it comes within 1 % of it, and meets every limit."""
    want = ruckig_rest_to_rest(2.5, 120.0, 5000.0, jmax)
    prob = band_problem(points, 0.01, jmax=jmax, sides=16, **THESIS)
    res = fastest(prob, 40)
    assert want * (1 - 1e-7) <= res.time_s <= 1.01 * want
    assert_meets(prob, res)


def test_time_falls_as_jmax_grows():
    """A larger jerk limit never costs time, and no jerk limit is fastest (thesis corner,
    0.1 mm, 40 steps): 142.4 > 80.6 > 76.7 > 74.8 ms."""
    times = [corner_time(0.1, jmax, steps=40, sides=16) for jmax in (1e5, 1e6, 1e7, None)]
    assert all(a > b for a, b in zip(times, times[1:])), times


def test_infinite_jmax_is_the_jerk_free_lp():
    """jmax inf on every axis is the LP without jerk, to the bit; inf on one axis only lifts
    that axis's jerk rows, so the time lies between the two and the limits still hold."""
    free = fastest(band_problem(CORNER, 0.1, sides=16, **THESIS), 40)
    inf = fastest(band_problem(CORNER, 0.1, jmax=math.inf, sides=16, **THESIS), 40)
    assert inf.time_s == free.time_s and inf.switches == free.switches
    assert (inf.solution.a == free.solution.a).all()
    both = corner_time(0.1, 1e6, steps=40, sides=16)
    prob = band_problem(CORNER, 0.1, jmax=[math.inf, 1e6], sides=16, **THESIS)
    one = fastest(prob, 40)
    assert free.time_s < one.time_s < both
    assert_meets(prob, one)
