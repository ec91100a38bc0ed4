"""The feedrate stage: backtracking, streaming and optimality."""

import math

import numpy as np
import pytest

from cncinterp.timing.constraints import AxisAcceleration, GridTime
from cncinterp.timing.feedrate import FeedrateStage, _final_rows
from cncinterp.timing.kinds import MEAN, RAMP
from cncinterp.timing.records import ServoIncrements

A = 5000.0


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
