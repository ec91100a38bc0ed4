"""The time law and the servo-rate resampler: streaming in chunks gives the same result as one
pass, and the ramp construction keeps positions exact (no drift) and limits at the servo rate."""

import numpy as np
import pytest

from cncinterp.timing.constraints import AxisAcceleration, AxisVelocity, GridTime, PathSpeed
from cncinterp.timing.feedrate import FeedrateStage
from cncinterp.timing.interpolate import NominalInterpolator
from cncinterp.timing.kinds import RAMP
from cncinterp.pipeline.stages import plan_positions
from cncinterp.timing.records import ServoIncrements, Timed
from cncinterp import jit
from cncinterp.stream.segments import Line
from cncinterp.portable_math import row_norms
from cncinterp.timing.resample import (ServoResampler, TimeLaw, _increasing, _increasing_numpy,
                                       _law_nodes, _law_nodes_numpy, _line_points, _ramp_rows,
                                       _ramp_rows_numpy, _rank, _sample_runs,
                                       _sample_runs_numpy)

from .conftest import run_plan, segments
from .guarantees import check_trajectory

PROGRAM = "G1 X3 F7200\nG2 X5 Y2 I0 J2\nG1 Y4 F3000\nG4 P0.01\nG1 X0 Y0 F9000\nM2"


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


def test_rank_is_searchsorted():
    rng = np.random.default_rng(3)
    for _ in range(100):
        edges = np.sort(rng.integers(0, 50, rng.integers(0, 40)).astype(float))
        keys = np.sort(rng.integers(-5, 60, rng.integers(0, 40)).astype(float))
        for side in ("left", "right"):
            assert np.array_equal(_rank(edges, keys, side), np.searchsorted(edges, keys, side))
    unsorted = rng.random(30)                       # the fallback
    assert np.array_equal(_rank(unsorted, keys), np.searchsorted(unsorted, keys, side="right"))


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
    got, want = _ramp_rows(*args), _ramp_rows_numpy(*args)
    for a, b in zip(got, want):
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.mark.parametrize("d", [1, 3, 9])
@pytest.mark.parametrize("closes", [True, False])
def test_law_nodes_compiled_and_numpy_agree(d, closes):
    """The path speeds from the increments' lengths, summed in the kernel in order as
    records.row_norms sums them, for any number of axes."""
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
    got, want = _law_nodes(*args), _law_nodes_numpy(*args)
    for a, b in zip(got, want):
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
