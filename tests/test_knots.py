"""A long segment's knots piece by piece (knots.LongSegment): the same increments as in one
piece, and records whose size does not grow with the move's length at any stage."""

import numpy as np
import pytest

import cncinterp.timing.interpolate as interp
from cncinterp.machine.config import preset
from cncinterp.timing.knots import LongSegment
from cncinterp.stream.items import LeadHold
from cncinterp.pipeline.stages import ServoStages, nominal_records, stage1_outputs
from cncinterp.timing.records import Increments

from .conftest import segments

#: Slow moves on router1k (1 kHz, F in mm/min): lines and an arc with corners, a feed
#: change, a dwell and a rapid between them.
PROGRAM = ("G1 X0.3 F1\nG1 X0.32 Y0 F3\nG2 X0.52 Y0.2 I0 J0.2 F10\nG1 Y0.4 F2\nG4 P0.01\n"
           "G0 X2\nG1 X1.6 Y0 F4\nM2")
FIELDS = ("dx", "pos", "s_start", "s_end", "seg", "line", "feed", "exact", "fixed",
          "rest_after", "hold", "kind", "seg_s0")


@pytest.fixture
def small_pieces(monkeypatch):
    """Pieces of 512 knots, for segments of over 2048."""
    monkeypatch.setattr(interp, "CHUNK", 512)
    monkeypatch.setattr(interp, "LONG_SEGMENT", 2048)


def _nominal(text, machine):
    recs = list(nominal_records(segments(text, machine), machine))
    return [r for r in recs if isinstance(r, Increments)]


def test_regular_knots_are_numpy_arange_values():
    rng = np.random.default_rng(7)
    for first, step in rng.uniform(1e-6, 1.0, (200, 2)):
        piece = LongSegment(1e3, step, first, 0.0, (None, (0.0, 0.0), 0.0), 1.0, 64)
        whole = np.arange(first, first + 40.5 * step, step)
        assert np.array_equal(piece.regular(0, len(whole)), whole)
        assert np.array_equal(piece.regular(1, 9), whole[1:9])


def test_a_long_segment_in_pieces_gives_the_increments_of_one_piece(monkeypatch):
    machine = preset("router1k")
    whole = _nominal(PROGRAM, machine)
    monkeypatch.setattr(interp, "LONG_SEGMENT", 2048)
    monkeypatch.setattr(interp, "CHUNK", 512)
    parts = _nominal(PROGRAM, machine)
    assert len(parts) > 3 * len(whole)
    a, b = Increments.concat(whole), Increments.concat(parts)
    for name in FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert all(type(x) is type(y) and np.array_equal(x.start, y.start)
               for x, y in zip(a.segment, b.segment))


def test_a_short_move_ends_the_pieces_where_a_long_one_would_start():
    """A segment whose start and end reaches leave no piece between them is not split."""
    assert LongSegment.start(10.0, 0.1, 0.1, 0.0, (None, (0.0, 0.0), 0.0), 4.0, 64, 50) is None
    assert LongSegment.start(10.0, 0.1, 0.1, 0.0, (None, (0.0, 0.0), 0.0), 4.0, 64, 500) is None
    assert LongSegment.start(1e3, 0.1, 0.1, 0.0, (None, (0.0, 0.0), 0.0), 4.0, 64, 500) is not None


def _largest(text, machine, time_only=False):
    """The most rows any record holds, per stage, planning ``text``."""
    sizes = {"nominal": 0, "stage1": 0, "servo": 0}

    def note(stage, rec):
        if rec is not None and not isinstance(rec, LeadHold) and hasattr(rec, "__len__"):
            sizes[stage] = max(sizes[stage], len(rec))
        return rec

    recs = (note("nominal", r) for r in nominal_records(segments(text, machine), machine))
    servo = ServoStages(machine, time_only=time_only)
    for x in stage1_outputs(recs, machine):
        note("stage1", getattr(x, "timed", x))
        for out in servo.push(x):
            note("servo", out)
    return sizes


@pytest.mark.parametrize("time_only", [False, True])
def test_records_do_not_grow_with_the_length_of_a_move(small_pieces, time_only):
    machine = preset("router1k")
    short = _largest("G1 X0.2 F1\nM2", machine, time_only)
    long = _largest("G1 X0.8 F1\nM2", machine, time_only)      # 4x the ticks: 48000
    assert long["nominal"] <= 3 * interp.CHUNK
    for stage in short:
        assert long[stage] <= 1.1 * short[stage] + 64, stage


@pytest.mark.parametrize("time_only", [False, True])
def test_progress_and_poll_are_called_inside_one_long_move(small_pieces, time_only):
    """plan_program tells the motion time planned (s) and polls between the chunks of a
    single move: the CLI's display and its signal checks run inside it."""
    import io

    from cncinterp.pipeline.planner import plan_program

    from .conftest import lines_of
    shown, polls = [], []
    summary = plan_program(lines_of("G1 X0.5 F1\nM2"), preset("router1k"),
                           None if time_only else io.BytesIO(), time_only=time_only,
                           progress=shown.append, poll=lambda: polls.append(1))
    assert len(shown) > 10 and len(polls) >= len(shown)
    assert np.all(np.diff(shown) >= 0) and shown[-1] <= summary["cycle_time_s"]
    assert shown[len(shown) // 2] > 0.2 * summary["cycle_time_s"]
