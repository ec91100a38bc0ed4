"""The time law's nodes: the kernel and its numpy twin agree bit for bit."""

import numpy as np
import pytest

from cncinterp.portable_math import row_norms
from cncinterp.timing.speed_law import _law_nodes_numpy, law_nodes


@pytest.mark.parametrize("d", [1, 3, 9])
@pytest.mark.parametrize("closes", [True, False])
def test_law_nodes_compiled_and_numpy_agree(d, closes):
    """The path speeds from the increments' lengths, summed in the kernel in order as
    portable_math.row_norms sums them, for any number of axes."""
    rng = np.random.default_rng(19 + d)
    m = 300
    dx = rng.normal(0.0, 0.01, (m, d))
    dt = rng.uniform(2e-5, 6e-5, m)
    exact = rng.random(m) < 0.05
    k = int(exact.sum())
    s_end = np.cumsum(row_norms(dx))
    s_start = s_end - row_norms(dx)
    args = (dt, dx, exact, rng.uniform(0.0, 1e-5, k), rng.uniform(0.0, 1e-5, k),
            s_start, s_end, 0.5, 10.0, s_start[0] - 1e-3, closes)
    got, want = law_nodes(*args), _law_nodes_numpy(*args)
    for a, b in zip(got, want):
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
