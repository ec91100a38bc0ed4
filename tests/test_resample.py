"""The time law and the servo-rate resampler: streaming in chunks gives the same result as one
pass, and the ramp construction keeps positions exact (no drift) and limits at the servo rate."""

import numpy as np
import pytest

from cncinterp.feedrate import RAMP, FeedrateOptimizer
from cncinterp.interpolate import nominal_increments
from cncinterp.planner import plan_positions
from cncinterp.resample import ServoResampler

from .conftest import segments

PROGRAM = "G1 X3 F7200\nG2 X5 Y2 I0 J2\nG1 Y4 F3000\nG4 P0.01\nG1 X0 Y0 F9000\nM2"


def test_planner_in_small_chunks_equals_one_pass(monkeypatch, xy):
    items = segments(PROGRAM, xy)
    whole = np.concatenate([p for p, _ in plan_positions(iter(items), xy)])
    import cncinterp.interpolate as interp
    monkeypatch.setattr(interp, "CHUNK", 97)
    parts = np.concatenate([p for p, _ in plan_positions(iter(segments(PROGRAM, xy)), xy)])
    assert parts.shape == whole.shape
    assert np.allclose(parts, whole, atol=1e-9, rtol=0)


def test_dwell_holds_position(xy):
    pos = np.concatenate([p for p, _ in plan_positions(iter(segments(
        "G1 X1 F600\nG4 P0.02\nG1 X2\nM2", xy)), xy)])
    at_stop = np.all(pos == [1.0, 0.0], axis=1)
    # 0.02 s of dwell is 500 servo periods at the stop
    assert 500 <= at_stop.sum() <= 502


def guarded(dx, dt0, rest):
    opt = FeedrateOptimizer([5000.0, 5000.0], 3.0)
    out = [opt.push(dx, dt0, rest, np.full(len(dx), RAMP), pos=np.cumsum(dx, axis=0),
                    line=np.ones(len(dx), np.int64), hold=np.zeros(len(dx)))]
    out.append(opt.finish())
    out = [o for o in out if o]
    return {k: np.concatenate([o[k] for o in out]) for k in out[0]}


@pytest.mark.parametrize("chunk", [1, 5, 64])
def test_resampler_chunks_exact_knots_and_limits(chunk):
    rng = np.random.default_rng(3)
    dx = rng.normal(0, 2e-3, size=(300, 2))
    rest = np.zeros(300, bool)
    rest[[149, 299]] = True
    f = guarded(dx, np.full(300, 4e-5), rest)
    f["hold"][149] = 1e-3
    res = ServoResampler(4e-5, np.zeros(2))
    pos = []
    for i in range(0, 300, chunk):
        r = res.push({k: v[i:i + chunk] for k, v in f.items()})
        if r:
            pos.append(r[0])
    r = res.push(None, final=True)
    if r:
        pos.append(r[0])
    pos = np.concatenate(pos)
    one = ServoResampler(4e-5, np.zeros(2))
    ref = [x[0] for x in (one.push(f), one.push(None, final=True)) if x]
    assert np.allclose(pos, np.concatenate(ref), atol=1e-12, rtol=0)
    assert np.array_equal(pos[-1], f["pos"][-1])
    a = np.diff(pos, 2, axis=0) / 4e-5**2
    assert np.abs(a).max() <= 5000.0 * (1 + 1e-9)
    # the stop in the middle is reached exactly and held for the dwell
    assert np.any(np.all(pos == f["pos"][149], axis=1))


def test_nominal_increments_hit_segment_ends_and_sum_exactly(xy):
    items = segments(PROGRAM, xy)
    chunks = [c for c in nominal_increments(iter(items), xy, {}) if "dx" in c]
    pos = np.concatenate([c["pos"] for c in chunks])
    dx = np.concatenate([c["dx"] for c in chunks])
    ends = [s.end for s in items if hasattr(s, "end")]
    for e in ends:
        assert np.min(np.linalg.norm(pos - e, axis=1)) == 0.0
    assert np.allclose(np.cumsum(dx, axis=0), pos, atol=1e-12)
