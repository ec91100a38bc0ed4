"""Tolerance-bounded corners (thesis, chapter 5): the reference path may leave the programmed
path by up to the tolerance, so corners are rounded and passed at speed.

    items = blend_corners(items, tolerance_mm=0.05)   # segments and stops in, and out

``arc`` smoother (section 5.3): each corner between two straight moves in the XY plane gets the
arc tangent to both lines that passes at the tolerance from the corner (Fig. 5.1: the circle
tangent to the tolerance circle), radius r = Tol cos(theta/2) / (1 - cos(theta/2)) for a turn
of theta, shortened where the lines are too short to hold its tangent points (half of each
line at most, so neighbouring corners never overlap). The arc lies inside the corner: its
distance from the corner is r / cos(theta/2) - r <= Tol, and its distance from the two lines is
smaller still. The speed on it is whatever the feedrate optimizer finds: the axis
accelerations bound it, v = sqrt(a r) on a circle.

No corner is rounded where a controller must not: at a stop (program start and end, M0/M1/M2/
M30, G4), in G61/G61.1 (tolerance 0), on a rapid (G0) or between a rapid and a feed move, and
where a move also travels along Z (a plunge or a ramp into the part). A reversal (a turn of
pi) is left exact: no arc inside the band can round it.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import Arc, Bezier, Line, turn_angle
from .motion_types import Stop

#: What the arcs leave of the tolerance (mm): the planner follows a tangent arc within ~1 nm
#: (its ramps cut the chords by at most a T^2 / 8), and the output is rounded to 1e-10 mm.
TOLERANCE_MARGIN = 1e-5
MIN_TURN = 1e-6


def corner_radius(tolerance: float, theta: float) -> float:
    """Radius (mm) of the arc tangent to both lines of a corner turning by ``theta`` (rad)
    that passes at ``tolerance`` (mm) from the corner."""
    c = math.cos(0.5 * theta)
    return tolerance * c / (1.0 - c)


def corner_deviation(radius: float, theta: float) -> float:
    """Distance (mm) from the corner to the arc of ``radius`` rounding a turn of ``theta``."""
    return radius / math.cos(0.5 * theta) - radius


def _in_plane_line(seg) -> bool:
    return isinstance(seg, Line) and not seg.rapid and (len(seg.start) < 3 or
                                                         seg.start[2] == seg.end[2])


def _tolerance(seg, default: float) -> float:
    return default if seg.blend is None else seg.blend


def _roundable(seg, nxt, default: float):
    """(tolerance mm, turn rad) of the corner between ``seg`` and ``nxt`` if it may be
    rounded, else None: two straight XY feed moves, a tolerance in force, neither straight on
    nor a reversal."""
    if nxt is None or isinstance(seg, Stop) or isinstance(nxt, Stop) or \
            not (_in_plane_line(seg) and _in_plane_line(nxt)):
        return None
    tol = min(_tolerance(seg, default), _tolerance(nxt, default))
    theta = turn_angle(seg.delta / seg.length, nxt.delta / nxt.length)
    if tol <= 0 or theta < MIN_TURN or theta > math.pi - 1e-6:
        return None
    return tol, theta


class CornerReport:
    """What the smoother did: corners rounded, and the largest distance from a corner to its
    blend (mm), against the tolerance allowed."""

    def __init__(self):
        self.rounded = 0
        self.max_deviation = 0.0
        self.max_allowed = 0.0


def _round_corners(items, tolerance_mm, report, shape):
    """Yield ``items`` (segments and Stops) with every roundable corner (see ``_roundable``)
    replaced by line, blend, line. ``shape(corner, t_in, t_out, theta, budget, reach, feed,
    line)`` returns (distance of the tangent points from the corner, blend segment, distance
    of the corner from the blend), with ``budget`` the usable tolerance and ``reach`` how far
    along each leg the blend may go (mm)."""
    report = report if report is not None else CornerReport()
    pending = None                     # the last move, possibly shortened at its start
    items = iter(items)
    ahead = next(items, None)
    while ahead is not None:
        item, ahead = ahead, next(items, None)
        corner_at = None if pending is None else _roundable(pending, item, tolerance_mm)
        if corner_at is None:
            if pending is not None:
                yield pending
                pending = None
            if isinstance(item, Stop):
                yield item
            else:
                pending = item
            continue
        tol, theta = corner_at
        t_in = pending.delta / pending.length
        t_out = item.delta / item.length
        # The incoming line is ours up to its (possibly trimmed) start; the outgoing one
        # only half, unless no corner at its end will be rounded.
        rounds_next = _roundable(item, ahead, tolerance_mm) is not None
        reach = min(pending.length, 0.5 * item.length if rounds_next else item.length)
        corner = pending.end
        d, blend, deviation = shape(corner, t_in, t_out, theta,
                                    max(tol - TOLERANCE_MARGIN, 0.0), reach,
                                    min(pending.feed, item.feed), item.line)
        p_in, p_out = corner - d * t_in, corner + d * t_out
        shortened = Line(pending.start, p_in, pending.feed, pending.line)
        shortened.blend = pending.blend
        if shortened.length > 1e-12:
            yield shortened
        blend.blend = item.blend
        yield blend
        report.rounded += 1
        report.max_deviation = max(report.max_deviation, deviation)
        report.max_allowed = max(report.max_allowed, tol)
        rest = Line(p_out, item.end, item.feed, item.line)
        rest.blend = item.blend
        pending = rest if rest.length > 1e-12 else None
    if pending is not None:
        yield pending


def _arc_shape(corner, t_in, t_out, theta, budget, reach, feed, line):
    """The arc tangent to both legs through the tolerance circle (5.3), shortened to reach."""
    r = corner_radius(budget, theta)
    d = r * math.tan(0.5 * theta)            # tangent points' distance from the corner
    if d > reach:
        d = reach
        r = d / math.tan(0.5 * theta)
    p_in, p_out = corner - d * t_in, corner + d * t_out
    cross = t_in[0] * t_out[1] - t_in[1] * t_out[0]
    normal = np.zeros_like(t_in)
    normal[0], normal[1] = -t_in[1], t_in[0]
    if cross < 0:
        normal = -normal
    centre = p_in + r * normal
    sweep = theta if cross > 0 else -theta
    arc = Arc(p_in, p_out, (0, 1), centre[:2], sweep, feed, line)
    return d, arc, corner_deviation(r, theta)


def parabola_deviation(half: float, theta: float) -> float:
    """Distance (mm) from a corner turning by ``theta`` to the running-average blend of
    half-length ``half`` (mm): |A + B - 2C| / 4 = half sin(theta/2) / 2."""
    return 0.5 * half * math.sin(0.5 * theta)


def _parabola_shape(half, corner, t_in, t_out, theta, budget, reach, feed, line):
    """The running average's blend of half-length ``half``: a running average over a window
    of length 2D, slid along two straight legs, leaves the legs where the window holds one of
    them and, around the corner, the parabola tangent to both legs at D from it (the quadratic
    Bezier with the corner as control point; the limit of the thesis's N-sample filter, 5.4,
    as the samples get dense). Shortened to reach, and checked against the band."""
    half = min(half, reach)
    if parabola_deviation(half, theta) > budget:    # the band is checked, not assumed
        half = budget / parabola_deviation(1.0, theta)
    p_in, p_out = corner - half * t_in, corner + half * t_out
    ctrl = np.array([p_in[:2], corner[:2], p_out[:2]])
    return half, Bezier(p_in, p_out, (0, 1), ctrl, feed, line), parabola_deviation(half, theta)


def blend_corners(items, tolerance_mm: float = 0.0, report: CornerReport | None = None):
    """Corners rounded by tangent arcs within the tolerance in force (a segment's ``blend``:
    G64 P, 0 in G61; otherwise ``tolerance_mm``), thesis 5.3."""
    return _round_corners(items, tolerance_mm, report, _arc_shape)


def average_corners(items, tolerance_mm=0.0, report=None):
    """The thesis's running average (5.4): window length N v dT = 2 sqrt(2) Tol for two axes
    ((5.11) corrected; 4 Tol / sqrt(d) for d axes), half of it on each leg."""
    def shape(corner, t_in, t_out, theta, budget, reach, feed, line):
        half = 2.0 * budget / math.sqrt(min(len(t_in), 2))      # the XY plane: d = 2
        return _parabola_shape(half, corner, t_in, t_out, theta, budget, reach, feed, line)
    return _round_corners(items, tolerance_mm, report, shape)


def adaptive_corners(items, tolerance_mm=0.0, report=None):
    """Running average whose length each corner chooses (6.4): the half-length that puts the
    corner exactly on the tolerance, 2 Tol / sin(theta/2)."""
    def shape(corner, t_in, t_out, theta, budget, reach, feed, line):
        half = budget / parabola_deviation(1.0, theta)
        return _parabola_shape(half, corner, t_in, t_out, theta, budget, reach, feed, line)
    return _round_corners(items, tolerance_mm, report, shape)


#: Smoothers by name (``--smoother``); the first is the default.
SMOOTHERS = {"adaptive": adaptive_corners, "average": average_corners, "arc": blend_corners}
