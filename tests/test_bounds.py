"""The sanity bounds (bounds.py): a feed move's feed and duration, a NURBS block's weights;
the interpreter's and the CLI's refusals are in test_interpreter.py and test_cli.py."""

from types import SimpleNamespace

import pytest

from cncinterp.program.bounds import (FEED_MIN, MOVE_TIME_LIMIT, NURBS_WEIGHT_RATIO,
                                      feed_refusal, weight_refusal)


def move(length_mm, feed_mm_min):
    return SimpleNamespace(length=length_mm, feed=feed_mm_min / 60.0)


def test_a_feed_move_is_refused_below_the_least_feed_or_past_the_longest_time():
    assert feed_refusal(move(1.0, FEED_MIN)) is None
    assert "below the least feed of 0.001 mm/min" in feed_refusal(move(1e-6, 0.999 * FEED_MIN))
    longest = MOVE_TIME_LIMIT * 100.0 / 60.0                 # mm at F100
    assert feed_refusal(move(longest, 100.0)) is None
    assert "1e+06 s per move" in feed_refusal(move(1.001 * longest, 100.0))
    assert "below the least feed" in feed_refusal(move(1.0, 1e-300))


@pytest.mark.parametrize("weight, other", [(1e300, 1.0), (1e-300, 4.0), (101.0, 1.0),
                                           (0.039, 4.0)])
def test_a_weight_is_refused_past_the_ratio_to_the_farthest_of_its_block(weight, other):
    weights = [1.0, 4.0, 2.0]
    assert f"P{weight:g} and P{other:g} differ" in weight_refusal(weight, weights)


def test_weights_within_the_ratio_join():
    weights = [1.0, 4.0]
    for w in (NURBS_WEIGHT_RATIO, 4.0 / NURBS_WEIGHT_RATIO, 2.0, 4.0, 1.0):
        assert weight_refusal(w, weights) is None
