"""The servo-rate resampler: streaming in chunks gives the same result as one pass, and the
ramp construction keeps positions exact (no drift) and limits at the servo rate."""

import numpy as np
import pytest

from cncinterp.timing.constraints import AxisAcceleration, GridTime
from cncinterp.timing.feedrate import FeedrateStage
from cncinterp.timing.kinds import RAMP
from cncinterp.timing.records import ServoIncrements, Timed
from cncinterp.timing.resample import ServoResampler
from cncinterp.pipeline.stages import plan_positions

from .conftest import run_plan, segments
from .guarantees import check_trajectory
from .test_timelaw import PROGRAM


def test_planner_in_small_chunks_equals_one_pass(monkeypatch, xy):
    items = segments(PROGRAM, xy)
    whole = np.concatenate([p for p, _ in plan_positions(iter(items), xy)])
    import cncinterp.timing.interpolate as interp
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
    """Servo increments through the servo-rate guard (ramp windows), as one records.Timed."""
    n = len(dx)
    rec = ServoIncrements(dx=dx, pos=np.cumsum(dx, axis=0), rest_after=rest, hold=np.zeros(n),
                          line=np.ones(n, np.int64), feed=np.full(n, np.inf), dt_grid=dt0,
                          kind=np.full(n, RAMP))
    opt = FeedrateStage((GridTime(),), AxisAcceleration([5000.0, 5000.0]), 3.0, kind=RAMP)
    return Timed.concat([opt.push(rec), opt.finish()])


def resample(f, chunk):
    res = ServoResampler(4e-5, np.zeros(2))
    out = [res.push(f[i:i + chunk]) for i in range(0, len(f), chunk)] + [res.finish()]
    return np.concatenate([t.pos for t in out if t is not None])


def two_stops(seed, hold):
    """300 random guarded servo increments with stops after the 150th (a dwell of ``hold``
    s) and the last."""
    rng = np.random.default_rng(seed)
    dx = rng.normal(0, 2e-3, size=(300, 2))
    rest = np.zeros(300, bool)
    rest[[149, 299]] = True
    f = guarded(dx, np.full(300, 4e-5), rest)
    f.inc.hold[149] = hold
    return f


@pytest.mark.parametrize("chunk", [1, 5, 64])
def test_resampler_chunks_exact_knots_and_limits(chunk):
    f = two_stops(3, 1e-3)
    pos = resample(f, chunk)
    assert np.allclose(pos, resample(f, len(f)), atol=1e-12, rtol=0)
    assert np.array_equal(pos[-1], f.inc.pos[-1])
    a = np.diff(pos, 2, axis=0) / 4e-5**2
    assert np.abs(a).max() <= 5000.0 * (1 + 1e-9)
    # the stop in the middle is reached exactly and held for the dwell
    assert np.any(np.all(pos == f.inc.pos[149], axis=1))
    assert np.sum(np.all(pos == f.inc.pos[149], axis=1)) >= 1e-3 / 4e-5


def _pieces(f, chunk):
    """resample's ticks, each push's and the finish's followed by ServoResampler.more until
    None: the list of records.Ticks."""
    res = ServoResampler(4e-5, np.zeros(2))
    out = []
    for call in [lambda i=i: res.push(f[i:i + chunk]) for i in range(0, len(f), chunk)] + \
            [res.finish]:
        out.append(call())
        while (piece := res.more()) is not None:
            out.append(piece)
    return [t for t in out if t is not None]


@pytest.mark.parametrize("chunk", [1, 5, 300])
def test_many_ticks_come_in_pieces_of_the_same_values(monkeypatch, chunk):
    """Where a push knows more than interpolate.LONG_SEGMENT ticks (here a dwell of 2 ms, 50
    ticks, in the middle and motion around it), they come out interpolate.CHUNK at a time:
    the same positions and lines, bit for bit."""
    import cncinterp.timing.interpolate as interp
    f = two_stops(5, 2e-3)
    whole = _pieces(f, chunk)
    monkeypatch.setattr(interp, "LONG_SEGMENT", 8)
    monkeypatch.setattr(interp, "CHUNK", 5)
    parts = _pieces(f, chunk)
    assert max(len(t) for t in parts) <= 8 and len(parts) > len(whole)
    for name in ("pos", "line"):
        assert np.array_equal(np.concatenate([getattr(t, name) for t in parts]),
                              np.concatenate([getattr(t, name) for t in whole])), name
    res = ServoResampler(4e-5, np.zeros(2))
    assert len(res.push(f[:200])) == 5
    with pytest.raises(RuntimeError, match="more"):    # pieces left: a push would lose them
        res.push(f[200:])


DWELLS = {"between moves": "G1 X1 F600\nG4 P{p}\nG1 X2\nM2",
          "before the first move": "G4 P{p}\nG1 X1 F600\nM2",
          "at the end": "G1 X1 F600\nG4 P{p}\nM2",
          "a [times] pause": "G1 X1 F600\nM0\nG1 X2\nM2"}


@pytest.mark.parametrize("where", DWELLS)
def test_a_long_dwell_is_written_in_pieces_that_do_not_grow_with_it(monkeypatch, where):
    """A dwell's ticks at rest (a G4, the lead hold, a [times] rest) leave the resampler
    interpolate.CHUNK at a time once there are over interpolate.LONG_SEGMENT: the written
    chunks do not grow with the dwell, and the CSV bytes are those of one piece."""
    import dataclasses
    import io

    import cncinterp.timing.interpolate as interp
    from cncinterp.machine.config import preset
    from cncinterp.pipeline.planner import plan_program

    from .conftest import lines_of

    def plan(p):
        machine = dataclasses.replace(preset("router1k"), times={"pause": float(p)})
        buf, sizes = io.BytesIO(), []
        plan_program(lines_of(DWELLS[where].format(p=p)), machine, buf, processes=1,
                     text_thread=False, observer=lambda pos, line: sizes.append(len(pos)))
        return buf.getvalue(), max(sizes)

    whole = plan(3)                                   # 3000 ticks at rest, at 1 kHz
    monkeypatch.setattr(interp, "LONG_SEGMENT", 1024)
    monkeypatch.setattr(interp, "CHUNK", 256)
    parts, longer = plan(3), plan(12)
    assert parts[0] == whole[0]
    assert whole[1] > 3000 and parts[1] <= 1024 and longer[1] <= 1024


def test_tick_just_before_a_chunks_first_ramp_is_on_the_incoming_line(xy):
    """A chunk's first tick may fall a rounding error before its first ramp (the previous
    chunk stopped one tick short of that ramp's start): it lies on the incoming straight
    motion, not at the knot. Found by the property test: this arc got one step of 30 mm/s
    and one of 10 mm/s at 20 mm/s, 98 times the acceleration limit."""
    text = ("G21 G90 G17\nG0 X0 Y0\nG2 X-5.165969 Y-0.269254 I-2.590000 J-0.000026 F1200\n"
            "G1 X-5.166 Y-0.269 F300\nM2")
    summary, cols = run_plan(text, xy)
    segs = [s for s in segments(text, xy) if hasattr(s, "length")]
    check_trajectory(cols, xy, segs, {s.line: s.feed for s in segs})


CHUNK_AFTER_A_CORNER = """G21 G90 G17 G1 X-0.13818 Y-0.04552 F6000
X0.61358 Y-0.59559\nX0.16425 Y-0.48440\nX0.31423 Y-0.20766\nX0.86197 Y-0.46226
X0.86551 Y-0.51131\nX0.84100 Y-0.45138\nX0.77403 Y-0.40437\nX0.80791 Y-0.40174
X0.68233 Y-0.26919\nX0.63091 Y-0.07034\nX0.63607 Y-0.07112\nX0.68281 Y-0.01622
X0.74284 Y-0.20011\nX1.56441 Y-0.64479\nX1.53153 Y-0.68742\nX1.62317 Y-0.82264
X1.48624 Y-0.07334\nX1.44994 Y-0.11263\nX0.70005 Y-0.34609\nX0.63469 Y-0.42665
X0.59608 Y-0.45882\nX0.57832 Y-0.43613\nX0.54039 Y-0.58876\nX0.50628 Y-0.56261
X0.61113 Y0.33146\nX0.46195 Y0.41000\nX0.47246 Y0.14282\nX-0.17774 Y-0.19939
X-0.29424 Y-0.10773\nX-0.30105 Y-0.12393\nM2"""


def test_a_chunk_that_starts_after_an_exact_corner_keeps_its_ramp(xy):
    """A resampler chunk that begins just after an exact corner's knot sizes that knot's ramp
    from scalars (the last increment before, the first after): it must be the corner's wide
    ramp, not min(a, b). Found in review: this polyline reached 157 % of amax on Y."""
    summary, cols = run_plan(CHUNK_AFTER_A_CORNER, xy)
    segs = [s for s in segments(CHUNK_AFTER_A_CORNER, xy) if hasattr(s, "length")]
    check_trajectory(cols, xy, segs, {s.line: s.feed for s in segs})
