"""Nominal interpolation: knots on every segment end, increments that add up exactly, chunks
that do not change the increments, and a dwell before any motion as a LeadHold."""

import math

import numpy as np
import pytest

import cncinterp.timing.interpolate as interp
from cncinterp.path.budget import SERVO_SAG, ToleranceBudget
from cncinterp.timing.caps import SpeedCaps, sag_speed
from cncinterp.timing.knot_windows import EDGE_SHARE
from cncinterp.timing.interpolate import NominalInterpolator
from cncinterp.stream.items import LeadHold
from cncinterp.timing.records import Increments

from .conftest import segments

PROGRAM = "G1 X3 F7200\nG2 X5 Y2 I0 J2\nG1 Y4 F3000\nG4 P0.01\nG1 X0 Y0 F9000\nM2"


def increments(items, machine):
    stage = NominalInterpolator(machine)
    out = [stage.push(item) for item in items] + [stage.finish()]
    return [o for o in out if o is not None]


def test_nominal_increments_hit_segment_ends_and_sum_exactly(xy):
    items = segments(PROGRAM, xy)
    rec = Increments.concat(increments(items, xy))
    ends = [s.end for s in items if hasattr(s, "end")]
    for e in ends:
        assert np.min(np.linalg.norm(rec.pos - e, axis=1)) == 0.0
    assert np.allclose(np.cumsum(rec.dx, axis=0), rec.pos, atol=1e-12)
    assert rec.rest_after[-1] and rec.rest_after.sum() == 2
    assert rec.hold[rec.rest_after][0] == pytest.approx(0.01)
    # every increment carries its segment, which covers its path positions
    for k in (0, len(rec) // 2, len(rec) - 1):
        seg = rec.segment[k]
        assert np.allclose(seg.points(np.array([rec.s_end[k] - rec.seg_s0[k]]))[0],
                           rec.pos[k], atol=1e-9)


@pytest.mark.parametrize("chunk", [1, 97])
def test_nominal_interpolation_in_chunks_equals_one_pass(monkeypatch, xy, chunk):
    items = segments(PROGRAM, xy)
    whole = increments(items, xy)
    assert len(whole) == 1
    monkeypatch.setattr(interp, "CHUNK", chunk)
    parts = increments(items, xy)
    assert len(parts) > 1
    joined = Increments.concat(parts)
    for name in ("dx", "pos", "s_start", "s_end", "seg", "line", "feed", "exact", "fixed",
                 "rest_after", "hold", "kind", "seg_s0"):
        assert np.array_equal(getattr(joined, name), getattr(whole[0], name)), name
    assert all(a is b for a, b in zip(joined.segment, whole[0].segment))


def test_dwell_before_motion_is_a_lead_hold(xy):
    out = increments(segments("G4 P0.5\nG1 X1 F600\nM2", xy), xy)
    assert out[0] == LeadHold(0.5)
    assert isinstance(out[1], Increments) and out[1].rest_after[-1]


def test_end_grid_spaces_knots_like_a_start_from_the_end_speed():
    scale, lead, step = 1e-3, 5e-3, 0.1
    d = interp._end_grid(scale, lead, step)
    gaps = np.diff(np.concatenate([[0.0], d]))
    # d_i = lead i + scale i^2 / 2: the gaps grow by scale from lead + scale / 2 ...
    assert gaps[0] == pytest.approx(lead + 0.5 * scale)
    assert np.allclose(np.diff(gaps), scale)
    # ... until they reach the regular step; an end that is not slow gets no grid
    assert gaps[-2] < step <= gaps[-1] + scale
    assert len(interp._end_grid(scale, step, step)) == 0
    assert len(interp._end_grid(0.0, 0.0, step)) == 0


def test_end_grids_of_a_short_move_meet_where_their_speeds_are_equal():
    length, step = 1.0, 0.1
    ends = ((1e-3, 2e-3), (4e-3, 1e-2))        # (scale, lead) mm at the start and the end
    s = np.arange(step, length, step)
    s = np.append(s[s < length - 1e-9], length)
    knots, exact = interp._end_grids(s, np.zeros(len(s), bool), 0.0, length, step, ends)
    assert knots[-1] == length and np.all(np.diff(knots) > 0) and not exact.any()
    # the grids meet at x where lead0^2 + 2 scale0 x = lead1^2 + 2 scale1 (L - x)
    (sc0, l0), (sc1, l1) = ends
    x = (l1 * l1 - l0 * l0 + 2 * sc1 * length) / (2 * (sc0 + sc1))
    assert np.min(np.abs(knots - x)) < 1e-12
    gaps = np.diff(np.concatenate([[0.0], knots]))
    assert gaps[0] == pytest.approx(l0 + 0.5 * sc0)
    assert gaps[-1] == pytest.approx(l1 + 0.5 * sc1)
    assert gaps.min() > 0.5 * min(l0, l1)      # no sliver next to the meeting knot


def test_knots_next_to_a_slow_corner_are_finer_than_the_feed_step(xy):
    """At a 90-degree exact corner the path slows to a few mm/s: the knots on each leg
    approach it like a start from that speed, instead of a whole feed step apart."""
    rec = Increments.concat(increments(segments("G1 X2.5 F7200\nY2.5\nM2", xy), xy))
    length = np.linalg.norm(rec.dx, axis=1)
    step = 120.0 * xy.servo_period
    flank = np.flatnonzero(rec.exact)
    before, after = flank[0] - 1, flank[-1] + 1
    assert length[before] < 0.1 * step and length[after] < 0.1 * step
    # speeds from v_c = sqrt((2 - s) amax / |t_out - t_in| * flank) (the corner's ramp spans
    # both flanks but their outer shares s / 2) up to the feed, one servo period each
    v_c = np.sqrt((2.0 - EDGE_SHARE) * 5000.0 * length[flank[0]])
    assert length[before] == pytest.approx(v_c * xy.servo_period + 0.5 * 5000 * 1.6e-9,
                                           rel=1e-6)


def test_a_blend_is_capped_by_the_sag_of_its_own_curvature_not_its_apex(xy):
    """On a parabola blend the servo-sag cap follows the curvature along it: near its ends,
    which are far less curved than its apex, the increments may run faster."""
    from cncinterp.path.parabola import Parabola
    blend = Parabola([0.0, 0.0], [10.0, 0.0], [10.0, 10.0], 1e4, 1)    # chords <= 0.4 mm
    speed = SpeedCaps(xy, ToleranceBudget.of(xy))
    caps = speed.local(blend, np.array([0.0, 0.5 * blend.length, blend.length]),
                       np.array([0.0, 0.5 * blend.length, blend.length]))
    apex = sag_speed(blend.curvature, xy.servo_period, SERVO_SAG)
    assert caps[1] == pytest.approx(apex)
    assert caps[0] > 1.4 * apex and caps[2] > 1.4 * apex
    # other curves keep the cap of their largest curvature
    from cncinterp.stream.segments import Arc
    arc = Arc([1.0, 0.0], [0.0, 1.0], (0, 1), [0.0, 0.0], math.pi / 2, 1e4, 1)
    assert np.all(speed.local(arc, np.array([0.0, 1.0]), np.array([0.5, 1.5]))
                  == speed.path_speed(arc))


def test_end_caps_are_kept_per_machine(xy):
    """The same blend planned on two machines gets each machine's caps, and none is kept
    on the segment."""
    from cncinterp.machine.config import machine_from_dict
    from cncinterp.path.parabola import Parabola
    slow = machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0}}})
    blend = Parabola([0.0, 0.0], [0.05, 0.0], [0.05, 0.05], 100.0, 1)
    on_xy, on_slow = (SpeedCaps(m, ToleranceBudget.of(m)) for m in (xy, slow))
    fast = on_xy.ends(blend)
    assert on_slow.ends(blend) != fast and on_xy.ends(blend) == fast
    assert on_slow.ends(blend)[0] < fast[0]       # the coarser servo period sags more
    assert not any(k.startswith(("_path", "_end_caps")) for k in vars(blend))


def test_plain_knots_kernel_gives_np_aranges_knots():
    """The compiled knots of a segment without flanks or end grids, its loop run as Python,
    and its numpy twin (np.arange, the filters of _knots) agree bit for bit, carry too, on
    random lengths, steps and carries, ends near a knot included."""
    rng = np.random.default_rng(4)
    cases = [(step * rng.random(), length, step) for step, length in
             zip(10.0 ** rng.uniform(-5, -1, 3000), 10.0 ** rng.uniform(-6, 1, 3000))
             if length < 2000 * step]     # the Python loop's knots: seconds, not minutes
    cases += [(s - s * 1e-7, 3 * s + s * 1e-7, s) for s in (1e-3, 0.017, 2.5e-4)]
    cases += [(1e-3, 5e-4, 1e-3), (1e-3, 1e-3, 1e-3), (1e-3 * (1 - 1e-7), 1e-3, 1e-3)]
    for first, length, step in cases:
        want = interp._plain_knots_numpy(first, length, step)
        for got in (interp._plain_knots.dispatcher(first, length, step),
                    interp._plain_knots.py_func(first, length, step)):
            assert np.array_equal(got[0], want[0]) and got[0].dtype == want[0].dtype
            assert np.array_equal(got[1], want[1]) and got[1].dtype == want[1].dtype
            assert got[2] == want[2]
