"""The windows around an exact corner: their widths share the flanks, and the search for their
least sample times ends on the limit, at the cheapest change."""

import numpy as np
import pytest

from cncinterp.timing.knot_rules import solve_knot
from cncinterp.timing.knot_windows import CURVED_EDGE_SHARE, EDGE_SHARE, ramp_widths, window
from cncinterp.timing.kinds import CURVED, EDGE, EDGE_IN, EDGE_OUT, RAMP, WIDE

from .test_knot_rules import INV, A, accel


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
