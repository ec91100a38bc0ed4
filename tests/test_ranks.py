"""The merged ranks are np.searchsorted's counts."""

import numpy as np

from cncinterp.timing.ranks import rank


def test_rank_is_searchsorted():
    rng = np.random.default_rng(3)
    for _ in range(100):
        edges = np.sort(rng.integers(0, 50, rng.integers(0, 40)).astype(float))
        keys = np.sort(rng.integers(-5, 60, rng.integers(0, 40)).astype(float))
        for side in ("left", "right"):
            assert np.array_equal(rank(edges, keys, side), np.searchsorted(edges, keys, side))
    unsorted = rng.random(30)                       # the fallback
    assert np.array_equal(rank(unsorted, keys), np.searchsorted(unsorted, keys, side="right"))
