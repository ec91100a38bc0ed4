"""Chapter-4 rules one by one against hand-computed values (NOTES.md's corrected formulas),
then backtracking, streaming and optimality."""

import math

import numpy as np
import pytest

from cncinterp.timing.constraints import AxisAcceleration, GridTime
from cncinterp.timing.feedrate import (CURVED_EDGE_SHARE, EDGE_SHARE, FeedrateStage,
                                       _final_rows, ramp_widths, solve_knot, window)
from cncinterp.timing.kinds import (CURVED, EDGE, EDGE_IN, EDGE_OUT, HALF_NEXT, HALF_PREV,
                                    MEAN, RAMP, WIDE)
from cncinterp.timing.records import ServoIncrements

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


@pytest.mark.parametrize("kind", [EDGE_IN, EDGE_OUT, EDGE, WIDE, WIDE + CURVED])
@pytest.mark.parametrize("x0,x1", [([1e-3, 0], [4e-3, 0]), ([4e-3, 1e-3], [1e-3, 3e-3]),
                                   ([2e-3, -1e-3], [-2e-3, 1e-3]), ([3e-3, 0], [0, 3e-3]),
                                   ([2e-3, 2e-3], [-2e-3, 2e-3]), ([1e-3, 0], [1e-5, 1e-5])])
@pytest.mark.parametrize("a0,b0", [(2e-5, 3e-5), (1e-3, 1e-6), (1e-6, 1e-3)])
def test_corner_kinds_end_on_the_limit(kind, x0, x1, a0, b0):
    """The windows around an exact corner are piecewise in the times: their search still
    ends on the limit, no sample time lowered."""
    x0, x1 = np.array(x0, float), np.array(x1, float)
    a, b = solve_knot(a0, b0, x0, x1, INV, kind)
    assert a >= a0 and b >= b0
    g = np.abs(accel(a, b, x0, x1, kind)) / A
    assert g.max() <= 1 + 1e-9
    assert g.max() >= 1 - 1e-6 or (a, b) == (a0, b0)


def test_edge_knot_matches_the_speed_of_a_sliver():
    """Out of a flank at 44.6 mm/s into a 75 nm sliver: the least change is the sliver's
    time making its speed the flank's (within A W), not a slower flank, although that
    interval of feasible times is narrow (a stepped search would jump over it)."""
    a, x0, x1 = 0.97e-3, np.array([0.04330, 0.0]), np.array([7.5e-5, 0.0])
    na, nb = solve_knot(a, 1e-6, x0, x1, INV, EDGE_OUT)
    assert na == a
    assert nb == pytest.approx(7.5e-5 / (0.04330 / a), rel=1e-3)
    assert np.abs(accel(na, nb, x0, x1, EDGE_OUT)).max() <= A * (1 + 1e-9)


@pytest.mark.parametrize("curved", [0, CURVED])
def test_corner_windows_share_the_flanks(curved):
    """A flank's outer ramp takes at most its share s of it, the corner's the rest; on a
    curve the share is larger."""
    s = CURVED_EDGE_SHARE if curved else EDGE_SHARE
    a, b = 1e-3, 2e-3
    assert window(a, b, EDGE_IN + curved) == pytest.approx(min(a, s * b))
    assert window(a, b, EDGE_OUT + curved) == pytest.approx(s * a)
    assert window(a, b, EDGE + curved) == pytest.approx(s * a)
    assert window(a, b, WIDE + curved) == pytest.approx((2 - s) * a)
    kinds = np.array([RAMP, EDGE_IN, EDGE_OUT, EDGE, WIDE]) + np.array([0, 1, 1, 1, 1]) * curved
    widths = ramp_widths(np.full(5, a), np.full(5, b), kinds)
    assert np.allclose(widths, [window(a, b, k) for k in kinds])
    # scalars too: the resampler asks for the first ramp of a chunk that way
    assert [float(ramp_widths(a, b, k)) for k in kinds] == pytest.approx(widths)


def test_corner_with_ramp_window_takes_the_symmetric_solution():
    # A right-angle corner between two equal increments: equal times sqrt(l / A).
    x0, x1 = np.array([2.8e-3, 0.0]), np.array([0.0, 2.8e-3])
    a, b = solve_knot(1e-5, 1e-5, x0, x1, INV, RAMP)
    assert a == pytest.approx(math.sqrt(2.8e-3 / A)) and b == pytest.approx(a)


def line_increments(length, feed, period=4e-5, vmax=120.0):
    n = int(math.ceil(length / (feed * period)))
    dx = np.zeros((n, 2))
    dx[:, 0] = length / n
    dt0 = np.maximum(dx[:, 0] / feed, dx[:, 0] / vmax)
    rest = np.zeros(n, bool)
    rest[-1] = True
    return dx, dt0, rest


def servo_record(dx, dt0, rest):
    """A records.ServoIncrements of ``dx`` (n, d) mm with grid times ``dt0`` (n,) s."""
    n = len(dx)
    return ServoIncrements(dx=dx, pos=np.cumsum(dx, axis=0), rest_after=rest,
                           hold=np.zeros(n), line=np.ones(n, np.int64),
                           feed=np.full(n, np.inf), dt_grid=dt0, kind=np.full(n, RAMP))


def run(dx, dt0, rest, kind, chunk=None, window_mm=3.0):
    opt = FeedrateStage((GridTime(),), AxisAcceleration([A, A]), window_mm, kind=kind)
    rec = servo_record(dx, dt0, rest)
    chunk = chunk or len(dx)
    out = [opt.push(rec[i:i + chunk]) for i in range(0, len(dx), chunk)]
    out.append(opt.finish())
    assert opt.overflow == 0
    return np.concatenate([o.dt for o in out if o is not None])


@pytest.mark.parametrize("kind", [MEAN, RAMP])
@pytest.mark.parametrize("chunk", [7, 100, 1000])
def test_streaming_in_chunks_equals_one_pass(kind, chunk):
    dx, dt0, rest = line_increments(12.0, 120.0)
    whole = run(dx, dt0, rest, kind)
    parts = run(dx, dt0, rest, kind, chunk=chunk)
    assert np.array_equal(whole, parts)


def test_backtracking_stays_within_the_stopping_distance():
    dx, dt0, rest = line_increments(20.0, 120.0)
    dt = run(dx, dt0, rest, MEAN)
    changed = np.flatnonzero(dt > dt0 * (1 + 1e-12))
    end_part = changed[changed > len(dt) // 2]
    stop_len = 120.0**2 / (2 * A)                       # 1.44 mm
    assert (len(dt) - end_part.min()) * dx[0, 0] <= stop_len * 1.01


@pytest.mark.parametrize("length", [0.05, 2.5, 10.0])
def test_rest_to_rest_line_is_time_optimal(length):
    dx, dt0, rest = line_increments(length, 120.0)
    dt = run(dx, dt0, rest, MEAN)
    v = 120.0
    best = length / v + v / A if length >= v * v / A else 2 * math.sqrt(length / A)
    assert dt.sum() == pytest.approx(best, rel=2e-3)


def _cut_by_numpy(length, dt_start, rest_after, done, window_mm, inv_amax_max):
    """FeedrateStage._cut's rule in numpy, as it was written before _final_rows."""
    stops = np.flatnonzero(rest_after[:done])
    cut = int(stops[-1]) + 1 if len(stops) else 0
    v = float(np.max(length / dt_start))
    reach = min(window_mm, 1.5 * v * v * inv_amax_max / 2.0 + 1e-6)
    tail = np.cumsum(length[::-1])[::-1]
    far = np.flatnonzero(tail[:done] > reach)
    far = far[far < done - 16]
    return max(cut, int(far[-1]) + 1) if len(far) else cut


def test_final_rows_is_the_cut_rule():
    rng = np.random.default_rng(11)
    for _ in range(300):
        n = int(rng.integers(1, 200))
        length = rng.uniform(0.0, 0.01, n)
        dt_start = rng.uniform(2e-5, 1e-4, n)
        rest = rng.random(n) < rng.choice([0.0, 0.02])
        done = int(rng.integers(0, n + 1))
        reach_mm, inv = float(rng.uniform(0.05, 2.0)), float(rng.uniform(1e-4, 1e-3))
        assert _final_rows(length, dt_start, rest, done, reach_mm, inv) == \
            _cut_by_numpy(length, dt_start, rest, done, reach_mm, inv)


def _grid_least(a, b, x0, x1, kind, n=500):
    """Brute force: the cheapest a' + b' over a log grid of (a', b') >= (a, b) within the
    limit."""
    sa = a * np.logspace(0, 4, n)[:, None]
    sb = b * np.logspace(0, 4, n)[None, :]
    w = np.vectorize(window)(sa, sb, kind)
    g = np.max([np.abs((x1[j] / sb - x0[j] / sa) / w) for j in range(len(x0))], axis=0) / A
    cost = np.where(g <= 1.0, sa + sb, np.inf)
    return cost.min()


@pytest.mark.parametrize("kind", [EDGE_IN + CURVED, EDGE_OUT + CURVED, WIDE])
def test_two_axes_in_conflict_at_a_corner_kind_take_the_cheapest_ray(kind):
    """Rule 2xy for the corner kinds: with two axes almost collinear (a flank into a sliver)
    neither time alone nor both in proportion is the cheapest change; the search over rays
    a = r b (these windows are homogeneous) is, within the brute force's grid. Found in
    review: the four directions alone gave 26x the cost here."""
    a, b = 1.4766e-5, 1.8576e-6
    x0, x1 = np.array([-1.43186e-3, 4.14863e-4]), np.array([-1.19198e-4, 3.45134e-5])
    na, nb = solve_knot(a, b, x0, x1, INV, kind)
    assert na >= a and nb >= b
    assert np.abs(accel(na, nb, x0, x1, kind)).max() <= A * (1 + 1e-9)
    assert na + nb <= _grid_least(a, b, x0, x1, kind) * 1.01
