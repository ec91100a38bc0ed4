"""Records slice and join as a whole, nested records included."""

import math

import numpy as np

from cncinterp.timing.kinds import RAMP
from cncinterp.timing.records import ServoIncrements, Timed
from cncinterp.portable_math import row_norms


def record(n, first=0):
    k = np.arange(first, first + n)
    return ServoIncrements(dx=np.ones((n, 2)) * k[:, None], pos=np.zeros((n, 2)),
                           rest_after=k % 3 == 0, hold=k * 0.1, line=k, feed=np.full(n, 5.0),
                           dt_grid=np.full(n, 1e-3), kind=np.full(n, RAMP))


def test_slice_then_concat_gives_back_the_record():
    rec = Timed(record(10), np.arange(10.0), np.arange(10.0) / 2)
    back = Timed.concat([rec[:3], None, rec[3:7], rec[7:]])
    assert len(back) == 10 and isinstance(back.inc, ServoIncrements)
    assert np.array_equal(back.inc.dx, rec.inc.dx)
    assert np.array_equal(back.inc.line, np.arange(10))
    assert np.array_equal(back.dt_min, rec.dt_min)
    assert rec[4:6].inc.hold.tolist() == [0.4, 0.5]
    assert Timed.concat([None]) is None


def test_row_norms_add_the_squares_in_order():
    """numpy's values below 8 columns (where numpy adds in order too), and for any number of
    columns the squares added from the first column on."""
    rng = np.random.default_rng(7)
    for d in (1, 2, 3, 6, 9):
        x = rng.standard_normal((2000, d)) * rng.uniform(1e-7, 1e3, (2000, 1))
        x[::4, 0] = 0.0
        in_order = [math.sqrt(sum((v * v for v in row), start=0.0)) for row in x.tolist()]
        assert row_norms(x).tolist() == in_order
        if d < 8:
            assert np.array_equal(row_norms(x), np.linalg.norm(x, axis=1))
    assert row_norms(np.zeros((0, 3))).shape == (0,)
