"""The time law: streaming in chunks gives the same result as one pass, the knots at the stops
are the planned ones, and its kernels agree with their numpy twins."""

import numpy as np
import pytest

from cncinterp import jit
from cncinterp.timing.constraints import AxisAcceleration, AxisVelocity, PathSpeed
from cncinterp.timing.feedrate import FeedrateStage
from cncinterp.stream.segments import Line
from cncinterp.timing.interpolate import NominalInterpolator
from cncinterp.timing.records import ServoIncrements, Timed
from cncinterp.timing.timelaw import (TimeLaw, _increasing, _increasing_numpy, _line_points,
                                      _sample_runs, _sample_runs_numpy)

from .conftest import segments

PROGRAM = "G1 X3 F7200\nG2 X5 Y2 I0 J2\nG1 Y4 F3000\nG4 P0.01\nG1 X0 Y0 F9000\nM2"


def stage1_output(machine):
    """The stage-1 records.Timed of PROGRAM, as one record."""
    interp = NominalInterpolator(machine)
    stage = FeedrateStage((AxisVelocity(machine.vmax), PathSpeed()),
                          AxisAcceleration(machine.amax), 1.5 * machine.stopping_distance)
    out = [stage.push(interp.push(item)) for item in segments(PROGRAM, machine)]
    out += [stage.push(interp.finish()), stage.finish()]
    return Timed.concat(out)


def time_law(timed, start, period, chunk):
    law = TimeLaw(period, start)
    out = [law.push(timed[i:i + chunk]) for i in range(0, len(timed), chunk)]
    out.append(law.finish())
    assert law.buffered == 0
    return ServoIncrements.concat(out)


@pytest.mark.parametrize("chunk", [3, 40, 500])
def test_time_law_in_chunks_equals_one_pass(xy, chunk):
    timed = stage1_output(xy)
    start = timed.inc.pos[0] - timed.inc.dx[0]
    whole = time_law(timed, start, xy.servo_period, len(timed))
    parts = time_law(timed, start, xy.servo_period, chunk)
    assert len(parts) == len(whole)
    assert np.allclose(parts.pos, whole.pos, atol=1e-9, rtol=0)
    assert np.allclose(parts.dt_grid, whole.dt_grid, atol=1e-12, rtol=0)
    assert np.array_equal(parts.rest_after, whole.rest_after)
    assert np.array_equal(parts.line, whole.line)
    # the knots at the stops are the planned ones, exactly
    stops = timed.inc.pos[timed.inc.rest_after]
    assert np.array_equal(parts.pos[parts.rest_after], stops)
    # one servo period per increment, but where the samples are graded onto a fixed knot
    # or an exact increment is crossed in one
    assert np.median(parts.dt_grid) == pytest.approx(xy.servo_period, rel=1e-12)


@pytest.mark.parametrize("compiled", [True, False])
def test_line_points_of_many_are_each_ones_points_bit_for_bit(monkeypatch, compiled):
    monkeypatch.setattr(jit._State, "compiled", compiled)
    monkeypatch.setattr(jit._State, "pinned", True)
    rng = np.random.default_rng(5)
    lines = [Line(*rng.normal(0.0, 3.0, (2, 3)), 10.0, 1) for _ in range(30)]
    count = rng.integers(1, 20, len(lines))
    s = [np.sort(rng.uniform(-0.1, 1.1, c) * g.length) for g, c in zip(lines, count)]
    s[0][0], s[1][-1] = 0.0, lines[1].length
    flat = np.concatenate(s)
    rows = np.sort(rng.choice(len(flat) + 20, len(flat), replace=False))
    out = np.full((len(flat) + 20, 3), np.nan)
    _line_points(lines, count, flat, out, rows)
    expect = np.concatenate([g.points(x) for g, x in zip(lines, s)])
    assert np.array_equal(out[rows].view(np.int64), expect.view(np.int64))
    assert np.isnan(np.delete(out, rows, axis=0)).all()


def test_sample_runs_compiled_and_numpy_agree():
    """Runs of samples on one segment, fixed samples left out (the first, some inside a run
    and the last), as the kernel and its numpy twin find them."""
    rng = np.random.default_rng(11)
    seg = np.repeat(np.arange(40), rng.integers(1, 6, 40))
    k_all = np.sort(rng.integers(0, len(seg), 300))
    fixed = rng.random(300) < 0.1
    fixed[[0, -1]] = True
    s_all = np.sort(rng.uniform(0.0, 50.0, 300))
    seg_s0 = np.sort(rng.uniform(0.0, 50.0, 40))[seg]
    got = _sample_runs(k_all, fixed, s_all, seg, seg_s0)
    want = _sample_runs_numpy(k_all, fixed, s_all, seg, seg_s0)
    samp, local, run_k, count = got
    assert np.array_equal(samp, np.flatnonzero(~fixed)) and count.sum() == len(samp)
    assert np.all(np.diff(seg[run_k]) > 0)
    for a, b in zip(got, want):
        assert a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def test_increasing_compiled_and_numpy_agree():
    """Samples that fall back, or reach or pass the next fixed knot, are dropped; fixed ones
    stay, even out of order."""
    rng = np.random.default_rng(13)
    for _ in range(20):
        s = np.cumsum(rng.choice([-1e-13, 0.0, 1e-13, 0.3], 200))
        fixed = rng.random(200) < 0.05
        s[fixed] += rng.choice([-0.5, 0.0, 0.5], fixed.sum())
        want, got = np.empty(200, bool), np.empty(200, bool)
        every = _increasing_numpy(s, fixed, s[0] - 0.2, want)
        assert _increasing(s, fixed, s[0] - 0.2, got) == every
        assert np.array_equal(got, want) and not every
    keep = np.empty(3, bool)
    assert _increasing(np.array([1.0, 2.0, 3.0]), np.zeros(3, bool), 0.0, keep) and keep.all()
