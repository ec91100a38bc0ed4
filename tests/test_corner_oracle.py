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

from corner_oracle import band_problem, check, fastest, square_problem, square_time  # noqa: E402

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
