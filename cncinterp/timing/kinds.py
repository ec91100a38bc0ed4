"""Window kinds of a knot: how long the velocity change at a knot may take (knot_windows.window).

    MEAN, RAMP, HALF_PREV, HALF_NEXT      the plain kinds
    EDGE_IN, EDGE_OUT, EDGE, WIDE         an exact corner's flanks (+ CURVED on a curve)
"""

# Window kinds: how long the velocity change at a knot may take, from a = dt_i, b = dt_{i+1}
# (s): the duration W(a, b) of knot_windows.window.
MEAN = 0       # (a + b) / 2, the thesis's parabola (4.7)
RAMP = 1       # min(a, b), a ramp centred on the knot (servo-rate output)
HALF_PREV = 2  # a / 2: increment i+1 keeps a constant speed, the change is in increment i
HALF_NEXT = 3  # b / 2: increment i keeps a constant speed, the change is in increment i+1
# The kinds around an exact corner's flanks (interpolate.py), ramps centred on the knot that
# never overlap: a flank's outer end takes at most the share s of the flank's time, the
# corner the rest of both flanks. s is knot_windows.EDGE_SHARE, or knot_windows.CURVED_EDGE_SHARE
# for the kind + CURVED, where a flank is a chord of a curve.
EDGE_IN = 4    # min(a, s b): into a flank (increment i+1)
EDGE_OUT = 5   # min(s a, b): out of a flank (increment i)
EDGE = 6       # s min(a, b): between the flanks of two corners
WIDE = 7       # (2 - s) min(a, b): the corner, between its two flanks
CURVED = 4     # added to the four kinds above where a flank lies on a curve
# Stage 1 (interpolate) marks a corner WIDE and the flanks' outer ends HALF_PREV / HALF_NEXT
# (their ramps lie outside the flank); EDGE_IN and EDGE_OUT are the servo level's names for
# those knots (timelaw._servo_kinds). Every kind from EDGE_IN up is a corner kind: feedrate
# (window, solve_knot, ramp_widths) and resample test ``kind >= EDGE_IN``, so a new kind of
# another sort goes below EDGE_IN.
