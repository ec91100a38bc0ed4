"""The resampler's ramp table: the kernel and its numpy twin agree bit for bit."""

import numpy as np
import pytest

from cncinterp.timing.kinds import RAMP
from cncinterp.timing.ramps import _ramp_rows_numpy, ramp_rows


@pytest.mark.parametrize("at_rest", [True, False])
def test_ramp_rows_compiled_and_numpy_agree(at_rest):
    """The resampler's ramp table with stops and dwells and every ramp kind around exact
    corners (RAMP, EDGE_IN ... WIDE, with and without CURVED)."""
    rng = np.random.default_rng(17)
    m = 400
    dx = rng.normal(0.0, 0.01, (m, 3))
    dt = rng.uniform(2e-5, 6e-5, m)
    kind = rng.choice([RAMP, 4, 5, 6, 7, 8, 9, 10, 11], m, p=[0.6] + [0.05] * 8)
    rest = rng.random(m) < 0.02
    hold = np.where(rest, rng.choice([0.0, 0.01], m), 0.0)
    start_rest = np.concatenate([[at_rest], rest[:-1]])
    args = (dx, np.cumsum(dx, axis=0), dt, 3e-5, kind, rest, hold, start_rest,
            np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 0.0] if at_rest else [5.0, 1.0, 0.0]),
            0.0 if at_rest else 4e-5, RAMP if at_rest else 7, 0.125, 4e-5)
    got, want = ramp_rows(*args), _ramp_rows_numpy(*args)
    for a, b in zip(got, want):
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
