"""Sanity bounds of the interpreter's words beyond COORDINATE_LIMIT's lengths: the slowest
feed, the longest dwell and feed move, the most turns of an arc and the widest spread of a
NURBS block's weights. Past them a plan would never end, outgrow any memory or be wrong, so
the interpreter refuses the line (interpreter.py, cycles.py) and the front a feed override that
slows a move past them (front.py). Each bound is inclusive.
"""

from __future__ import annotations

#: Longest dwell accepted (s, 11.6 days): a G4 P of 1e300 once planned the motion away.
DWELL_LIMIT = 1.0e6
#: Longest feed move accepted (s, at its feed): the same bound for motion (a G1 X1 F1e-300
#: or an arc of 1e12 turns once planned for ever).
MOVE_TIME_LIMIT = DWELL_LIMIT
#: Slowest feed accepted (mm/min, 1 um/min): below it the planner's memory grows without
#: bound (G1 X0.00001 F0.0001, a 6 s move, asked for 31.5 M rows).
FEED_MIN = 1.0e-3
#: Most turns of one arc (G2/G3 P).
TURNS_LIMIT = 1.0e6
#: Largest ratio of two weights of one NURBS block: within it the arc-length table is
#: exact to a few ppm (random curves of order 3-5); at 1000 its length was off by 1.5 %.
NURBS_WEIGHT_RATIO = 100.0


def feed_refusal(seg) -> str | None:
    """Why the feed move ``seg`` (its feed in mm/s, length in mm) cannot be planned: a feed
    below FEED_MIN or a duration beyond MOVE_TIME_LIMIT at it; None when it can."""
    v = seg.feed * 60.0
    if v < FEED_MIN:
        return f"a feed of {v:.3g} mm/min is below the least feed of {FEED_MIN:g} mm/min"
    t = seg.length / seg.feed
    if t > MOVE_TIME_LIMIT:
        return (f"this {seg.length:.6g} mm move would take {t:.3g} s at {v:.6g} mm/min, beyond "
                f"the sanity bound of {MOVE_TIME_LIMIT:g} s per move")
    return None


def weight_refusal(weight: float, weights) -> str | None:
    """Why NURBS weight ``weight`` cannot join a block of ``weights`` (all > 0): more than
    NURBS_WEIGHT_RATIO times one of them, or less than its share; None when it can."""
    lo, hi = min(weights), max(weights)
    other = lo if weight >= hi else hi if weight <= lo else weight
    if max(weight / other, other / weight) > NURBS_WEIGHT_RATIO:
        return (f"NURBS weights P{weight:g} and P{other:g} differ by more than the factor of "
                f"{NURBS_WEIGHT_RATIO:g} within which the curve's length is planned exactly")
    return None
