"""Nominal interpolation: knots on every segment end, increments that add up exactly, chunks
that do not change the increments, and a dwell before any motion as a LeadHold."""

import numpy as np
import pytest

import cncinterp.interpolate as interp
from cncinterp.interpolate import NominalInterpolator
from cncinterp.motion_types import LeadHold
from cncinterp.records import Increments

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
