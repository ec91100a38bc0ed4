"""Tolerance-bounded corners (thesis, chapter 5): the reference path may leave the programmed
path by up to the tolerance, so corners are rounded and passed at speed.

    items = blend_corners(items, ToleranceBudget.of(machine, 0.05))   # segments, stops

``arc`` smoother (section 5.3): each corner between two straight moves in the XY plane gets the
arc tangent to both lines that passes at the tolerance from the corner (Fig. 5.1: the circle
tangent to the tolerance circle), radius r = Tol cos(theta/2) / (1 - cos(theta/2)) for a turn
of theta, shortened where the lines are too short to hold its tangent points (half of each
line at most, so neighbouring corners never overlap). The arc lies inside the corner: its
distance from the corner is r / cos(theta/2) - r <= Tol, and its distance from the two lines is
smaller still. The speed on it is whatever the feedrate optimizer finds: the axis
accelerations bound it, v = sqrt(a r) on a circle.

Corners between any two feed moves (lines, arcs, helices, G5/G5.1 splines, NURBS, in any
plane and with Z) are rounded; between two straight XY moves by the shapes above, otherwise by
the ``adaptive`` or ``average`` parabola (all axes at once: a quadratic Bezier tangent to both
curves where they are left, its control point where their tangents meet), each checked
against the band by sampling both ways (the blend's distance to the curves it replaces, and
theirs to it) and shortened until it fits.

No corner is rounded where a controller must not: at a stop (program start and end, M0/M1/M2/
M30, G4), in G61/G61.1 (tolerance 0), on a rapid (G0) or between a rapid and a feed move, and
next to a pure Z plunge. A reversal (a turn of pi) is left exact: no blend inside the band can
round it. On a machine with axes beyond X Y Z (A B C, U V W: stream/axes.py), a corner where
one moves is rounded as its XYZ path turns: the band bounds X Y Z only (LinuxCNC's G64 P),
and the other axes follow the parabola (``_axes_blend``); it is left exact where one of them
reverses.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.axes import TINY, reverses, roles_of
from ..stream.segments import Arc, Line, turn_angle
from .parabola import Parabola, Trimmed
from ..jit import kernel
from ..stream.items import Stop
from .budget import ToleranceBudget, as_budget
#: Turns (rad) below this are smooth joins, left alone: a blend there would deviate by less
#: than 1e-6 of its half-length (a nanometre on a millimetre).
MIN_TURN = 1e-6


def _exact_is_faster(budget: float, theta: float, corner_tol: float) -> bool:
    """Whether a corner is better passed exact (within CORNER_TOL, as without a tolerance)
    than by a blend that may take ``budget`` (mm) of the tolerance: where the budget is at
    most CORNER_TOL, the exact corner's own allowance (a tolerance of 1 um left a blend of
    0.19 um: the thesis corner took 89.12 ms rounded against 88.92 ms exact, a router corner
    414 ms against 404). ``theta`` (rad), the turn, does not enter yet: sharper turns gain
    from the exact corner over wider budgets when alone, and lose in dense CAM paths."""
    return budget <= corner_tol


def corner_radius(tolerance: float, theta: float) -> float:
    """Radius (mm) of the arc tangent to both lines of a corner turning by ``theta`` (rad)
    that passes at ``tolerance`` (mm) from the corner."""
    c = pm.cos(0.5 * theta)
    return tolerance * c / (1.0 - c)


def corner_deviation(radius: float, theta: float) -> float:
    """Distance (mm) from the corner to the arc of ``radius`` rounding a turn of ``theta``."""
    return radius / pm.cos(0.5 * theta) - radius


def _in_plane_line(seg) -> bool:
    """A straight move in the XY plane (the shapes of the ``arc`` smoother apply to it)."""
    return isinstance(seg, Line) and (len(seg.start) < 3 or seg.start[2] == seg.end[2])


def _plunge(seg) -> bool:
    """A straight move along Z alone (a plunge or a retract): its corners stay exact."""
    if not isinstance(seg, Line) or len(seg.start) < 3:
        return False
    dx, dy, dz = seg.delta[:3].tolist()
    return not (dx or dy) and dz != 0


def _tolerance(seg, default: float) -> float:
    return default if seg.blend is None else seg.blend


def _roundable(seg, nxt, default: float):
    """(tolerance mm, turn rad, t_in, t_out, xyz) of the corner between ``seg`` and ``nxt``
    if it may be rounded, else None: two feed moves, no plunge, a tolerance in force, neither
    straight on nor a reversal. ``xyz`` is None, or where an axis beyond X Y Z moves the X Y
    Z columns, the turn then being that of the XYZ path (``_xyz_corner``)."""
    if nxt is None or isinstance(seg, Stop) or isinstance(nxt, Stop) or seg.rapid or \
            nxt.rapid or _plunge(seg) or _plunge(nxt):
        return None
    tol = min(_tolerance(seg, default), _tolerance(nxt, default))
    if tol <= 0:
        return None
    t_in, t_out = seg.tangent(seg.length), nxt.tangent(0.0)
    roles = roles_of(seg, nxt)
    if roles is not None:
        return _xyz_corner(seg, nxt, tol, t_in, t_out, roles)
    theta = turn_angle(t_in, t_out)
    if theta < MIN_TURN or theta > math.pi - 1e-6:
        return None
    return tol, theta, t_in, t_out, None


def _xyz_corner(seg, nxt, tol, t_in, t_out, roles):
    """``_roundable``'s tuple for a join where an axis beyond X Y Z moves (``roles``: the
    columns of X Y Z and of the others, axes.roles_of), its turn that of the XYZ path (G64 P
    bounds X Y Z, as LinuxCNC's); None where such an axis reverses (it must come to rest at
    its turning point), where a side moves X Y Z by TINY or less (its feed is on the other
    axes), or where the XYZ path goes straight on or back."""
    xyz, other = roles
    if reverses(t_in, t_out, other):
        return None
    x_in, x_out = t_in[xyz], t_out[xyz]
    share_in, share_out = pm.norm(x_in), pm.norm(x_out)
    if share_in * seg.length <= TINY or share_out * nxt.length <= TINY:
        return None
    theta = turn_angle(x_in / share_in, x_out / share_out)
    if theta < MIN_TURN or theta > math.pi - 1e-6:
        return None
    return tol, theta, t_in, t_out, xyz


class CornerReport:
    """What the smoother did: corners rounded, and the largest distance from a corner to its
    blend (mm), against the tolerance allowed."""

    def __init__(self):
        self.rounded = 0
        self.max_deviation = 0.0
        self.max_allowed = 0.0
        self.max_total = 0.0          # mm: band move of the corner's vertex + its blend's
        self.max_total_allowed = 0.0  # mm: the tolerance there before the band took its share

    def note(self, pending, tol, deviation):
        """Count a blend of ``deviation`` (mm) at a corner of tolerance ``tol`` (mm) after the
        move ``pending`` (whose band move, if any, adds to it)."""
        self.rounded += 1
        self.max_deviation = max(self.max_deviation, deviation)
        self.max_allowed = max(self.max_allowed, tol)
        moved = getattr(pending, "band_moved", 0.0)
        if moved + deviation > self.max_total:
            allowed = getattr(pending, "band_tol", None)
            self.max_total = moved + deviation
            self.max_total_allowed = tol if allowed is None else allowed


def _round_corners(items, plan: ToleranceBudget, report, shape, half_length):
    """Yield ``items`` (segments and Stops) with every roundable corner (see ``_roundable``)
    replaced by leg, blend, leg. Between two straight XY moves ``shape(corner, t_in, t_out,
    theta, budget, reach, feed, line)`` returns (distance of the tangent points from the
    corner, blend segment or a parabola's arguments, distance of the corner from the blend;
    see ``_line_blend``), with ``budget`` the usable tolerance and ``reach`` how far along
    each leg the blend may go (mm); elsewhere a parabola of half-length
    ``half_length(budget, theta, n_axes)`` (mm), shortened to fit the band.
    ``plan`` is the tolerance budget: its tolerance applies where a segment has none, and
    each blend leaves its ``margin`` (mm) of the tolerance."""
    report = report if report is not None else CornerReport()
    pending = None                     # the last move, possibly shortened at its start
    items = iter(items)
    ahead = next(items, None)
    while ahead is not None:
        item, ahead = ahead, next(items, None)
        corner_at = None if pending is None else _roundable(pending, item, plan.tolerance)
        if corner_at is not None and _exact_is_faster(corner_at[0] - plan.margin,
                                                      corner_at[1], plan.corner):
            corner_at = None     # a blend no wider than the exact corner's own: pass it exact
        made = None
        if corner_at is not None:
            # The incoming move is ours up to its (possibly trimmed) start; the outgoing one
            # only half, unless no corner at its end will be rounded.
            rounds_next = _roundable(item, ahead, plan.tolerance) is not None
            reach = (pending.length, 0.5 * item.length if rounds_next else item.length)
            made = _blend(pending, item, corner_at, corner_at[0] - plan.margin, reach, shape,
                          half_length)
        if made is None:
            if pending is not None:
                yield pending
                pending = None
            if isinstance(item, Stop):
                yield item
            else:
                pending = item
            continue
        shape, (d_in, d_out, blend, deviation) = made
        before, after = _trim(pending, 0.0, pending.length - d_in), \
            _trim(item, d_out, item.length)
        if before is not None:
            yield before
        blend.blend = item.blend
        blend.jerk = pending.jerk and item.jerk      # jerk-limited only if both legs are
        yield blend
        report.note(pending, corner_at[0], deviation)
        pending = after
    if pending is not None:
        yield pending


def _blend(pending, item, corner_at, budget, reach, shape, half_length):
    """(the shape, (d_in, d_out, blend, deviation)) of the corner ``corner_at`` between the
    moves ``pending`` and ``item`` that may take ``budget`` (mm) of the tolerance and reach
    ``reach`` (mm) along each leg: ``shape``'s blend between two straight moves (a parabola's
    where the arc would leave the plane; the shape returned is the one used, and stays one),
    else the parabola of ``half_length``; where an axis beyond X Y Z moves, ``_axes_blend``'s
    (None where none fits: the corner is passed exact)."""
    theta, t_in = corner_at[1], corner_at[2]
    if corner_at[4] is not None:
        made = _axes_blend(pending, item, corner_at, budget, reach, half_length)
        return None if made is None else (shape, made)
    feed = min(pending.feed, item.feed)
    if isinstance(pending, Line) and isinstance(item, Line):
        if shape is None or shape is _arc_shape and not (_in_plane_line(pending) and
                                                         _in_plane_line(item)):
            shape = _parabola_of(half_length)    # (a parabola shape stays one)
        return shape, _line_blend(shape, pending.end, corner_at, budget, reach, feed,
                                  item.line)
    return shape, _curve_blend(pending, item, half_length(budget, theta, len(t_in)), budget,
                               reach, feed)


def _line_blend(shape, corner, corner_at, budget, reach, feed, line):
    """(d_in, d_out, blend, deviation) at the ``corner`` (d,) mm between two straight moves
    (``_roundable``'s ``corner_at``): ``shape``'s blend, or for a parabola shape (which gives
    its Parabola's arguments, built here once) ``_take_sliver``'s where the incoming leg's
    rest would be a sliver."""
    theta, t_in, t_out = corner_at[1:4]
    d, blend, deviation = shape(corner, t_in, t_out, theta, budget, min(reach), feed, line)
    if shape is _arc_shape:
        return d, d, blend, deviation
    if 0.0 < reach[0] - d < SLIVER * d:
        d_in, blend, deviation = _take_sliver(corner, t_in, t_out, reach[0], d, budget, blend,
                                              deviation)
        return d_in, d, blend, deviation
    return d, d, Parabola(*blend), deviation


#: A leg shorter than this share of the blend next to it is taken into the blend: such a
#: sliver between two blends would leave a servo increment of next to no length and a jump
#: in direction the guard could only pass by slowing to a crawl.
SLIVER = 0.5


def _take_sliver(corner, t_in, t_out, d_in, d_out, budget, symmetric, deviation):
    """The parabola from ``d_in`` before the corner to ``d_out`` after it (mm), unequal legs,
    if it stays within ``budget`` of them; else the blend ``symmetric`` builds (a
    ``_parabola_shape``'s, whose end is corner + d_out t_out), and its ``deviation``."""
    p_in, p_out = corner - d_in * t_in, symmetric[2]
    longer = Parabola(p_in, corner, p_out, *symmetric[3:])   # its feed and line
    legs = _polyline_samples(np.array([p_in, corner, p_out]))
    drawn = longer.points(_samples(0.0, longer.length))
    dev = _two_way_deviation(drawn, legs)
    if dev > budget:
        return d_out, Parabola(*symmetric), deviation
    return d_in, longer, dev


def _trim(seg, s0, s1):
    """The part of ``seg`` from s0 to s1 (mm), a Line for a line; None if nothing is left."""
    if s1 - s0 <= 1e-12:
        return None
    if isinstance(seg, Line):
        out = Line(seg.point(s0), seg.point(s1), seg.feed, seg.line)
    else:
        out = Trimmed(seg, s0, s1)
    out.blend, out.jerk = seg.blend, seg.jerk
    out.band_moved = getattr(seg, "band_moved", 0.0)
    out.band_tol = getattr(seg, "band_tol", None)
    if seg.machine_axes is not None:
        out.machine_axes = seg.machine_axes
    return out


@kernel
def _two_way_deviation(drawn, replaced):
    """Largest distance (mm) of the sampled blend ``drawn`` from the sampled path it replaces,
    and of that path from the blend (both (k, d) polylines): the band checked both ways."""
    return max(_farthest_from_polyline(drawn, replaced),
               _farthest_from_polyline(replaced, drawn))


@kernel
def _farthest_from_polyline(points, poly):
    """Largest distance (mm) of any of ``points`` (m, d) from the polyline ``poly`` (k, d):
    each point's distance is to the nearest point of the nearest piece (the parameter along
    the piece clipped to [0, 1]), in the order numpy's sums take (a compiled loop; the band
    check runs at every corner). Each point's distance to one piece (found by walking on
    from the piece of the point before while the distance falls) bounds its distance from
    above; the points are measured to every piece from the largest bound down, and one
    whose bound is no more than the largest distance so far is not: it cannot change it.
    The same value, exactly, as measuring every point."""
    m, d = points.shape
    k = poly.shape[0] - 1
    den = np.empty(k)
    for j in range(k):
        acc = 0.0
        for i in range(d):
            e = poly[j + 1, i] - poly[j, i]
            acc += e * e
        den[j] = max(acc, 1e-300)

    def gap2(p, j):
        """Squared distance (mm^2) of ``points[p]`` from the piece j (an inner function:
        numba inlines it, where a call to another kernel would not be)."""
        dot = 0.0
        for i in range(d):
            dot += (points[p, i] - poly[j, i]) * (poly[j + 1, i] - poly[j, i])
        u = min(max(dot / den[j], 0.0), 1.0)
        out = 0.0
        for i in range(d):
            g = (points[p, i] - poly[j, i]) - u * (poly[j + 1, i] - poly[j, i])
            out += g * g
        return out
    bound = np.empty(m)
    best = 0
    for p in range(m):
        bound[p] = gap2(p, best)
        while best + 1 < k:
            ahead = gap2(p, best + 1)
            if not ahead <= bound[p]:
                break
            best, bound[p] = best + 1, ahead
    far = 0.0
    for p in np.argsort(-bound):
        if math.sqrt(bound[p]) <= far:
            continue
        near = np.inf
        for j in range(k):
            near = min(near, gap2(p, j))
        far = max(far, math.sqrt(near))
    return far


#: Samples per blend (and per replaced piece) when a curved corner is checked against the band.
BAND_SAMPLES = 33


#: 0, 1, ..., BAND_SAMPLES - 1 (read-only): the steps of ``_samples``' arc lengths from 0.
_STEPS = np.arange(float(BAND_SAMPLES))
_STEPS.flags.writeable = False


def _samples(start, stop):
    """``np.linspace(start, stop, BAND_SAMPLES)`` for numbers or (d,) points (mm), the same
    values by the same steps (including its zero-step case), without its overhead."""
    if start.__class__ is float and start == 0.0 and stop.__class__ is float and \
            0.0 < stop / (BAND_SAMPLES - 1) < math.inf:
        out = _STEPS * (stop / (BAND_SAMPLES - 1))    # _polyline_samples' i * (delta / div)
        out[-1] = stop
        return out
    if np.ndim(start) == 0:
        return _polyline_samples(np.array([[start], [stop]], float))[:, 0]
    return _polyline_samples(np.array([start, stop], float))


@kernel
def _polyline_samples(ends):
    """``np.linspace(ends[k], ends[k + 1], BAND_SAMPLES)`` along each piece of the polyline
    ``ends`` (n, d) mm, joined without repeating the shared ends: (n - 1) (BAND_SAMPLES - 1)
    + 1 rows. Each piece by linspace's steps: i * (delta / div), or (i / div) * delta where
    a step is zero in some axis, plus the start; its last row the end itself."""
    div = BAND_SAMPLES - 1
    n, d = ends.shape
    out = np.empty(((n - 1) * div + 1, d))
    for k in range(n - 1):
        zero = False
        for j in range(d):
            zero = zero or (ends[k + 1, j] - ends[k, j]) / div == 0
        for i in range(0 if k == 0 else 1, div):
            for j in range(d):
                delta = ends[k + 1, j] - ends[k, j]
                y = (i / div) * delta if zero else i * (delta / div)
                out[k * div + i, j] = y + ends[k, j]
        out[(k + 1) * div] = ends[k + 1]
    return out


def _curve_blend(seg_in, seg_out, half, budget, reach, feed):
    """A parabola joining ``seg_in`` at ``d_in`` before its end to ``seg_out`` at ``d_out``
    after its start with continuous tangents, within ``budget`` (mm) of the curves it replaces
    (and they of it). Returns (d_in, d_out, blend, deviation)."""
    made = _fitted_blend(seg_in, seg_out, min(half, reach[0], reach[1]), lambda d: (d, d),
                         budget, lambda p_in, control, p_out: feed)
    if made is None:
        raise AssertionError("no blend fits the band")    # d -> 0 always fits: unreachable
    return made


def _axes_blend(seg_in, seg_out, corner_at, budget, reach, half_length):
    """(d_in, d_out, blend, deviation) of a corner where an axis beyond X Y Z moves
    (``_xyz_corner``'s ``corner_at``), or None where no blend fits in 40 tries: a parabola in
    all axes whose XYZ path leaves each side at the same XYZ length h from the corner
    (``half_length`` of the XYZ turn, within ``reach`` mm of each side), within ``budget``
    (mm) of the XYZ paths it replaces and they of it (sampled both ways); the other axes
    follow it as it parametrises them. Its feed is ``_blend_feed``'s."""
    _, theta, t_in, t_out, xyz = corner_at
    share_in, share_out = pm.norm(t_in[xyz]), pm.norm(t_out[xyz])
    xyz_feed = min(seg_in.feed * share_in, seg_out.feed * share_out)     # mm/s
    h = min(half_length(budget, theta, len(xyz)), reach[0] * share_in, reach[1] * share_out)
    return _fitted_blend(
        seg_in, seg_out, h, lambda h: (min(h / share_in, reach[0]), min(h / share_out, reach[1])),
        budget, lambda p_in, control, p_out: _blend_feed(
            seg_in, seg_out, xyz_feed / _largest_share(p_in, control, p_out, xyz)), xyz)


def _fitted_blend(seg_in, seg_out, h, sides, budget, feed_of, cols=None):
    """(d_in, d_out, blend, deviation) of the parabola that leaves ``seg_in`` ``d_in`` before
    its end and joins ``seg_out`` ``d_out`` after its start, (d_in, d_out) = ``sides(h)``
    (mm), its control point where their tangents meet (a corner between two lines: the
    corner itself), its feed ``feed_of(p_in, control, p_out)``, and within ``budget`` (mm) of
    the curves it replaces and they of it, on the columns ``cols`` (None: all). ``h`` shrinks
    until it fits; None where none does in 40 tries."""
    length_in = seg_in.length
    for _ in range(40):
        d_in, d_out = sides(h)
        p_in = seg_in.points(np.array([length_in - d_in]))[0]
        p_out = seg_out.points(np.array([d_out]))[0]
        if isinstance(seg_in, Line) and isinstance(seg_out, Line):
            control = seg_in.end
        else:
            control = _tangent_meet(p_in, seg_in.tangent(length_in - d_in), p_out,
                                    seg_out.tangent(d_out))
        if control is not None and not _degenerate(p_in, control, p_out):
            # (a control point on an end: a cusp, no finite curvature)
            replaced = np.vstack([seg_in.points(_samples(length_in - d_in, length_in)),
                                  seg_out.points(_samples(0.0, d_out))[1:]])
            blend = Parabola(p_in, control, p_out, feed_of(p_in, control, p_out), seg_out.line)
            drawn = blend.points(_samples(0.0, blend.length))
            if cols is not None:
                drawn = np.ascontiguousarray(drawn[:, cols])
                replaced = np.ascontiguousarray(replaced[:, cols])
            deviation = _two_way_deviation(drawn, replaced)
            if deviation <= budget:
                return d_in, d_out, blend, deviation
            h *= max(0.5, min(0.95, 0.95 * budget / deviation))
        else:
            h *= 0.5
    return None


def _blend_feed(seg_in, seg_out, xyz_bound):
    """The feed (per s along its length) of a blend between ``seg_in`` and ``seg_out``
    whose X Y Z stay at the lower of the two sides' XYZ feeds below the path speed
    ``xyz_bound``: the lower of the two sides' feeds (as on an XYZ path: a jerk-limited plan
    rests where the feed changes, jerk.JerkShape) where the bound allows it to 1e-9, else
    the bound. One feed for the whole blend: pieces of their own feeds would each rest."""
    feed = min(seg_in.feed, seg_out.feed)
    return feed if xyz_bound >= feed * (1.0 - 1e-9) else xyz_bound


def _largest_share(p_in, control, p_out, cols) -> float:
    """The largest share |B'(u)[cols]| / |B'(u)| over u in [0, 1] of the quadratic Bezier
    ``p_in``, ``control``, ``p_out``: B'(u) is along w(u) = e + u f (e = control - p_in, f =
    p_out - 2 control + p_in), and the ratio of the two quadratics |w_cols|^2 / |w|^2 has its
    extremes at the ends or where (a2 b1 - a1 b2) u^2 + (a2 b0 - a0 b2) u + a1 b0 - a0 b1 = 0
    (a0, a1, a2 the coefficients of |w_cols|^2 = a0 + 2 a1 u + a2 u^2, b those of |w|^2)."""
    e = control - p_in
    f = (p_out - control) - e
    ec, fc = e[cols], f[cols]
    a0, a1, a2 = pm.dot(ec, ec), pm.dot(ec, fc), pm.dot(fc, fc)
    b0, b1, b2 = pm.dot(e, e), pm.dot(e, f), pm.dot(f, f)
    qa, qb, qc = a2 * b1 - a1 * b2, a2 * b0 - a0 * b2, a1 * b0 - a0 * b1
    us = [0.0, 1.0]
    if qa != 0.0:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            root = math.sqrt(disc)
            us += [(-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)]
    elif qb != 0.0:
        us.append(-qc / qb)
    shares = [math.sqrt(max(a0 + 2.0 * a1 * u + a2 * u * u, 0.0) / den) for u in us
              if 0.0 <= u <= 1.0 and (den := b0 + 2.0 * b1 * u + b2 * u * u) > 0.0]
    return min(max(shares) * (1.0 + 1e-12), 1.0) if shares else 1.0


def _degenerate(p_in, control, p_out) -> bool:
    """Whether the parabola p_in, ``control``, p_out (mm) has its control point on an end
    (within 1e-9 of the chord): it would start or end in a cusp. A full circle consumed
    whole by a blend puts its start on the corner (a 0.16 mm circle's blend once had a
    curvature of 2.4e31 /mm and asked for 1e16 knots)."""
    chord = pm.norm(p_out - p_in)
    tiny = 1e-9 * chord
    return chord == 0.0 or pm.norm(control - p_in) <= tiny or pm.norm(p_out - control) <= tiny


def _tangent_meet(p_in, t_in, p_out, t_out):
    """Where the tangent line forward from ``p_in`` and backward from ``p_out`` come closest
    (the midpoint of their common normal); None unless both reach it going the right way."""
    w = p_in - p_out
    b = pm.dot(t_in, t_out)
    den = 1.0 - b * b
    if den <= 1e-12:
        return None
    d, e = pm.dot(t_in, w), pm.dot(t_out, w)
    alpha = (b * e - d) / den                 # along t_in from p_in
    beta = (e - b * d) / den                  # along t_out from p_out (negative: backward)
    if alpha <= 0.0 or beta >= 0.0:
        return None
    return 0.5 * ((p_in + alpha * t_in) + (p_out + beta * t_out))


def _arc_shape(corner, t_in, t_out, theta, budget, reach, feed, line):
    """The arc tangent to both legs through the tolerance circle (5.3), shortened to reach."""
    r = corner_radius(budget, theta)
    d = r * pm.tan(0.5 * theta)            # tangent points' distance from the corner
    if d > reach:
        d = reach
        r = d / pm.tan(0.5 * theta)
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
    return 0.5 * half * pm.sin(0.5 * theta)


def _parabola_of(half_length):
    """The parabola shape whose half-length is ``half_length(budget, theta, n_axes)``."""
    def shape(corner, t_in, t_out, theta, budget, reach, feed, line):
        half = half_length(budget, theta, len(t_in))
        return _parabola_shape(half, corner, t_in, t_out, theta, budget, reach, feed, line)
    return shape


def _parabola_shape(half, corner, t_in, t_out, theta, budget, reach, feed, line):
    """The running average's blend of half-length ``half``: a running average over a window
    of length 2D, slid along two straight legs, leaves the legs where the window holds one of
    them and, around the corner, the parabola tangent to both legs at D from it (the quadratic
    Bezier with the corner as control point; the limit of the thesis's N-sample filter, 5.4,
    as the samples get dense). Shortened to reach, and checked against the band. The blend
    is returned as its ``Parabola`` arguments (start, corner, end, feed, line)."""
    half = min(half, reach)
    if parabola_deviation(half, theta) > budget:    # the band is checked, not assumed
        half = budget / parabola_deviation(1.0, theta)
    p_in, p_out = corner - half * t_in, corner + half * t_out
    return half, (p_in, corner, p_out, feed, line), parabola_deviation(half, theta)


def average_half(budget, theta, n_axes):
    """The thesis's running average (5.4): window length N v dT = 2 sqrt(2) Tol for two axes
    ((5.11) corrected; 4 Tol / sqrt(d) for d moving axes), half of it on each leg (mm)."""
    return 2.0 * budget / math.sqrt(min(n_axes, 2))


def adaptive_half(budget, theta, n_axes):
    """The running average whose length each corner chooses (6.4): the half-length (mm) that
    puts the corner exactly on the tolerance, 2 Tol / sin(theta/2)."""
    return budget / parabola_deviation(1.0, theta)


def blend_corners(items, budget: ToleranceBudget | float = 0.0,
                  report: CornerReport | None = None):
    """Corners rounded by tangent arcs within the tolerance in force (a segment's ``blend``:
    G64 P, 0 in G61; otherwise the ``budget``'s tolerance, or ``budget`` mm), thesis 5.3;
    corners that are not between two straight XY moves get the adaptive parabola. The blends
    leave the budget's ``margin`` of the tolerance."""
    return _round_corners(items, as_budget(budget), report, _arc_shape, adaptive_half)


def average_corners(items, budget=0.0, report=None):
    """Every corner blended by the thesis's running average (``average_half``)."""
    return _round_corners(items, as_budget(budget), report, None, average_half)


def adaptive_corners(items, budget=0.0, report=None):
    """Every corner blended by the running average of ``adaptive_half``."""
    return _round_corners(items, as_budget(budget), report, None, adaptive_half)


#: Smoothers by name (``--smoother``); the first is the default.
SMOOTHERS = {"adaptive": adaptive_corners, "average": average_corners, "arc": blend_corners}
