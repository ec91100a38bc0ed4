"""Constraints give least sample times one by one, and a feedrate stage takes the largest: a
new limit is one more object in the stage's tuple."""

import numpy as np

from cncinterp.timing.constraints import (AxisAcceleration, AxisVelocity, GridTime, PathSpeed,
                                          least_times)
from cncinterp.timing.feedrate import FeedrateStage
from cncinterp.timing.kinds import RAMP
from cncinterp.timing.records import ServoIncrements


def record(dx, feed, dt_grid):
    n = len(dx)
    return ServoIncrements(dx=np.asarray(dx, float), pos=np.cumsum(dx, axis=0),
                           rest_after=np.arange(n) == n - 1, hold=np.zeros(n),
                           line=np.ones(n, np.int64), feed=np.full(n, feed),
                           dt_grid=np.full(n, dt_grid), kind=np.full(n, RAMP))


def test_each_constraint_and_their_maximum():
    rec = record([[3e-3, 4e-3], [6e-3, 0.0]], feed=100.0, dt_grid=1e-5)
    length = np.linalg.norm(rec.dx, axis=1)
    assert np.allclose(AxisVelocity([100.0, 50.0]).least_times(rec, length), [8e-5, 6e-5])
    assert np.allclose(PathSpeed().least_times(rec, length), length / (100.0 * (1 - 1e-7)))
    # the rounding slack lowers the feed by itself where the feed is over twice the slack
    assert np.allclose(PathSpeed(40.0).least_times(rec, length), length / (100 * (1 - 1e-7) - 40))
    # below, by what it exceeds the CSV's rounding allowance, and to half the feed at most
    assert np.allclose(PathSpeed(60.0, 30.0).least_times(rec, length),
                       length / (100 * (1 - 1e-7) - 30))
    assert np.allclose(PathSpeed(60.0, 80.0).least_times(rec, length), length / (100 * (1 - 1e-7)))
    assert np.allclose(PathSpeed(200.0).least_times(rec, length), length / 50.0)
    both = least_times((AxisVelocity([100.0, 50.0]), PathSpeed(), GridTime()), rec, length)
    assert np.allclose(both, [8e-5, 6e-5 * (1 + 1e-7)], rtol=1e-6)


class HalfFeed:
    """A feed override of 50 %: twice the time of the programmed feed."""

    def least_times(self, rec, length):
        return 2.0 * length / rec.feed


def test_a_new_velocity_constraint_is_one_more_object():
    rec = record(np.tile([[1e-3, 0.0]], (50, 1)), feed=100.0, dt_grid=1e-6)
    acc = AxisAcceleration([1e9, 1e9])
    plain = FeedrateStage((PathSpeed(),), acc, 1.0, kind=RAMP)
    slow = FeedrateStage((PathSpeed(), HalfFeed()), acc, 1.0, kind=RAMP)
    a = plain.push(rec) or plain.finish()
    b = slow.push(rec) or slow.finish()
    assert np.allclose(b.dt_min, 2e-5) and np.allclose(a.dt_min, 1e-5 * (1 + 1e-7))


def test_axis_velocity_is_numpys_largest_ratio():
    rng = np.random.default_rng(5)
    dx = rng.standard_normal((500, 3)) * 1e-3
    dx[::7, 1] = 0.0
    vmax = np.array([200.0, 150.0, 100.0])
    rec = record(dx, feed=100.0, dt_grid=1e-6)
    got = AxisVelocity(vmax).least_times(rec, None)
    assert np.array_equal(got, np.max(np.abs(dx) / vmax, axis=1))
    dx[3, 2] = np.nan
    assert np.isnan(AxisVelocity(vmax).least_times(record(dx, 100.0, 1e-6), None)[3])


def test_a_feed_below_the_rounding_runs_near_its_feed():
    """Issue 19: 0.5 um at F0.001 on the 1 kHz router (feed 1.7e-5 mm/s, the rounding's speed
    1e-3 mm/s) took 4504.5 s, a hundredth of the feed; now within 1.6 times length / feed, and
    the written steps keep the feed to the CSV's rounding."""
    from cncinterp.machine.config import preset
    from cncinterp.stream.segments import Segment

    from .conftest import run_plan, segments
    from .guarantees import check_trajectory

    text = "G21 G90\nG1 X0.0005 F0.001\nM2\n"
    m = preset("router1k")
    summary, cols = run_plan(text, m)
    segs = [s for s in segments(text, m) if isinstance(s, Segment)]
    check_trajectory(cols, m, segs, {s.line: s.feed for s in segs})
    assert summary["cycle_time_s"] <= 1.6 * 0.0005 / (0.001 / 60.0)
