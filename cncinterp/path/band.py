"""The tolerance band along the path (issue 10): runs of short straight feed moves, as CAM
writes them for surfaces, engraving and pockets, are replaced by a smoother polyline inside
the band, before the corners are rounded (smooth.py).

    items = fit_band(items, ToleranceBudget(tolerance=0.1))   # segments and stops in, out

Each vertex V_i of a run is replaced by the running average of the programmed polyline over
the arc length [S_i - h_i, S_i + h_i] (thesis 5.4's filter, applied to the path instead of the
increments), with the largest h_i from a ladder (``H_MAX`` tolerances, times ``RUNG`` down to
1/32 of it, then 0) for
which the new vertex, the middle of each new leg and every programmed vertex stay within the
vertex's share ``q`` of the tolerance (the budget's ``merge_share``, or LinuxCNC's G64 Q when the
program gives one). A zig-zag inside the band becomes its centre line; a polyline that follows
a curve keeps it (the average of a curve moves it by h^2 kappa / 6 only). Where a vertex is a
real corner the average would cut, h falls to 0 and the corner smoother rounds it with the
full tolerance. Each new leg carries the tolerance that is left for its corners: the tolerance
less the band's largest deviation along it (``_leg_deviation``: its ends, its middle, the
programmed vertices at its ends), so a corner rounded later stays in the band too; however
large G64 Q is, the budget's ``band_reserve`` is left for the corners.
A second ladder limits how fast h_i may change along the path (``SLOPE``): neighbours whose
windows stand on different steps of the plain ladder shift by different amounts where a curve
is averaged (h^2 kappa / 6), a ripple that can make the path longer than the program's; the
run takes whichever of the two ``estimated_time`` finds faster (``_fastest``), or stays as
programmed where neither pays.

Runs end at anything that is not a straight feed move in the band (an arc, a rapid, a stop, a
plunge, a move of an axis beyond X Y Z: axes.roles_of, a change of tolerance or feed) and
after ``MAX_RUN`` vertices, so memory stays bounded;
the ends of a run stay where they are. A window may reach past them: the polyline is continued
there by its point reflection about the end (a straight line continues straight, a curve with
its tangent and the opposite curvature), so the first vertices of a run head from its start
towards the averaged path instead of clinging to the program where windows would shrink.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.axes import roles_of
from ..stream.segments import Line
from ..jit import kernel
from ..portable_math import row_norms
from ..stream.items import Stop
from .budget import TOLERANCE_MARGIN, ToleranceBudget, as_budget
#: Largest half-window of the running average, in tolerances.
H_MAX = 20.0
#: Steps of the half-window's ladder (each ``RUNG`` times the last) tried before a vertex
#: is left where it is: down to h_max / 32 (it was 6 halvings before 1d9bbf7, whose finer
#: steps took tball-pocket at 0.8 mm from 356.0 to 340.8 s).
LADDER = 11
RUNG = math.sqrt(0.5)
#: Largest change of the half-window per mm of arc length in the slope-limited variant.
SLOPE = 1.0
#: The slope-limited variant replaces the plain one where it is estimated this much faster
#: (the estimate is rough; below 1 % the plain one planned faster as often as not, 1d9bbf7:
#: windows on different rungs left a ripple that made tball-pocket's path longer).
SLOPE_GAIN = 0.99
#: ... and is tried where the largest window spans at least this many mean legs (shorter
#: windows cannot change much between neighbours).
SLOPE_LEGS = 4.0
#: Relative slack of ``_spans_neighbours``' comparison of a window with a leg's length.
SPAN_SLACK = 1e-9
#: Share of a vertex's budget q within which the vertices of very short moves are dropped,
#: and at most this far (mm): CAM's slivers are of a micron or so (100 of them in
#: tball-pocket's first 3000 lines: 0.01 mm 359.605 -> 359.322 s, 0342307), and a larger share
#: of the band is better left to the average.
MICRO_SHARE = 0.1
MICRO_MAX = 0.002
#: Moves per run at least.
MIN_RUN = 3
#: Vertices per run at most (bounded memory).
MAX_RUN = 1024


class BandReport:
    """What the band stage did: vertices moved and the largest distance moved (mm)."""

    def __init__(self):
        self.moved = 0
        self.max_deviation = 0.0
        self.max_allowed = 0.0        # mm: the largest tolerance of a run it smoothed


def _tolerance(seg, default):
    return default if seg.blend is None else seg.blend


def _member(seg, budget: ToleranceBudget):
    """The band budget ``q`` (mm) of a straight feed move that may join a run, else None."""
    if not isinstance(seg, Line) or seg.rapid or seg.length <= 0:
        return None
    if len(seg.start) > 2:
        dx, dy = seg.delta[:2].tolist()
        if not (dx or dy):
            return None                          # a plunge
    if roles_of(seg, seg) is not None:
        return None                              # it moves an axis beyond X Y Z
    tol = _tolerance(seg, budget.tolerance)
    if tol <= 0:
        return None
    merge = getattr(seg, "merge", None)
    q = min(merge, tol - budget.band_reserve) if merge is not None else budget.merge_share * tol
    return q if q > 0 else None


def fit_band(items, budget: ToleranceBudget | float = 0.0, report: BandReport | None = None,
             amax: float | None = None):
    """Yield ``items`` with each run of short straight moves smoothed inside the band (module
    docstring). The ``budget``'s tolerance (or ``budget`` mm) applies where the program sets
    none (G64 without P). With
    ``amax`` (mm/s^2, the smallest axis limit) a run is smoothed only where
    ``estimated_time`` says it is faster."""
    report = report if report is not None else BandReport()
    budget = as_budget(budget)
    run = []
    key = None
    for item in items:
        q = None if isinstance(item, Stop) else _member(item, budget)
        this = None if q is None else (q, _tolerance(item, budget.tolerance), item.feed,
                                       item.jerk)
        if run and (this != key or len(run) >= MAX_RUN or
                    run[-1].end.tolist() != item.start.tolist()):   # np.array_equal's test
            yield from _smoothed(run, key, report, amax, budget)
            run = []
        if this is None:
            yield item
            continue
        key = this
        run.append(item)
    if run:
        yield from _smoothed(run, key, report, amax, budget)


def _smoothed(run, key, report, amax, budget):
    """The run's lines through the smoothed vertices (the run's ends kept). Two moves make
    one corner, which the corner smoother rounds better, with the whole tolerance: a run
    is smoothed from ``MIN_RUN`` moves on."""
    if len(run) < MIN_RUN:
        return run
    q, tol, feed, jerk = key
    vertices = np.vstack([run[0].start] + [seg.end for seg in run])
    legs = row_norms(np.diff(vertices, axis=0))
    kept, eps = _without_slivers(legs, vertices, min(MICRO_SHARE * q, MICRO_MAX))
    if amax is None:
        new, moved = smooth_vertices(vertices[kept], q - eps, H_MAX * tol)
    else:
        best = _fastest(vertices[kept], q - eps, tol - eps, feed, amax, float(legs.sum()),
                        estimated_time(vertices, np.full(len(vertices), tol), feed, amax,
                                       budget), budget)
        if best is None:
            return run                               # the band would not pay here
        new, moved = best
    report.moved += int(np.count_nonzero(moved > 0))
    # the dropped vertices lie within eps of the kept ones
    dev = _leg_deviation(vertices[kept], new, moved, H_MAX * tol) + eps
    # the corner at a leg's end: the deviation of either leg, as its blend spans both
    at_end = np.maximum(dev, np.append(dev[1:], 0.0))
    report.max_deviation = max(report.max_deviation, float(dev.max()))
    report.max_allowed = max(report.max_allowed, tol)
    out = []
    dev, at_end = dev.tolist(), at_end.tolist()   # floats: the same values, without numpy's scalars
    for k, last in enumerate(kept[1:].tolist()):
        seg = run[last - 1]                       # the last programmed move of the new one
        line = Line(new[k], new[k + 1], feed, seg.line)
        line.blend = tol - dev[k]                 # a corner takes the smaller of its legs'
        line.jerk = jerk                          # a run keeps one jerk mode (its key)
        line.band_moved = at_end[k]               # the band's deviation at its end (mm)
        line.band_tol = tol                       # the tolerance before the band's share
        if line.length > 1e-12:
            out.append(line)
    return out


def _leg_deviation(vertices, new, moved, h_max):
    """How far (mm) each new leg (n - 1,) of the smoothed run lies from the programmed
    polyline ``vertices`` (n, d) mm, at the points smooth_vertices checks: its end
    vertices (``moved``), its middle, and the programmed vertices at its ends (their
    distance to the new path). A corner's blend leaves the new path near its vertex, where
    the new path may lie farther from the programmed one than the vertex itself moved (a
    leg across a bend), so its tolerance is what this leaves."""
    n = len(vertices)
    reach = _reach(h_max, float(row_norms(np.diff(vertices, axis=0)).sum()), n)
    mid = _distance_to_run(0.5 * (new[:-1] + new[1:]), vertices, np.arange(n - 1), reach)
    back = _distance_to_run(vertices, new, np.minimum(np.arange(n), n - 2), 2)
    return np.maximum.reduce([moved[:-1], moved[1:], mid, back[:-1], back[1:]])


def _reach(h_max, length, n):
    """How many programmed legs either side a new point of a run of ``n`` vertices and
    ``length`` mm is measured to: as many as a window of ``h_max`` mm spans, and one."""
    return int(min(np.ceil(h_max / max(length / max(n - 1, 1), 1e-12)) + 1, 64))


def _without_slivers(legs, vertices, eps):
    """(indices of the vertices kept, eps mm or 0.0): where a move of the run (``legs``, mm
    each) is shorter than ``eps`` (CAM writes moves of a micron or less, each a corner the
    planner would pass slowly), the inner vertices within ``eps`` of the last one kept, or
    in the chain before the run's end within ``eps`` of it, are dropped (``_kept``); all
    are kept (and 0.0 returned) where no move is that short."""
    if legs.min() >= eps:
        return np.arange(len(vertices)), 0.0
    kept = np.flatnonzero(_kept(vertices, eps))
    if len(kept) <= MIN_RUN:
        return np.arange(len(vertices)), 0.0
    return kept, eps


@kernel
def _kept(vertices, eps):
    """Which vertices (n, d) mm stay: the ends, the inner vertices of the unbroken chain
    before the last vertex that all lie within ``eps`` mm of it are dropped, and every other
    inner vertex stays unless it lies within ``eps`` of the last one that stays. A dropped
    vertex, and the programmed path through it, thus lies within ``eps`` of a vertex kept
    next to it along the path (a vertex that comes back near the end only later, a corner
    of a loop, stays)."""
    n, d = vertices.shape
    keep = np.ones(n, np.bool_)
    tail = n - 1                        # vertices tail .. n - 2 are dropped
    while tail > 1:
        to_end = 0.0
        for j in range(d):
            e = vertices[n - 1, j] - vertices[tail - 1, j]
            to_end += e * e
        if to_end >= eps * eps:
            break
        tail -= 1
    last = 0
    for i in range(1, n - 1):
        if i >= tail:
            keep[i] = False
            continue
        gap = 0.0
        for j in range(d):
            g = vertices[i, j] - vertices[last, j]
            gap += g * g
        if gap < eps * eps:
            keep[i] = False
        else:
            last = i
    return keep


def _fastest(vertices, q, tol, feed, amax, length, as_programmed, budget):
    """The smoothing of the run ``vertices`` (its ``length`` mm) that ``estimated_time``
    says is the fastest, (new vertices, how far each moved), or None where none is faster
    than ``as_programmed`` (s): the plain ladder, or (where its windows span ``SLOPE_LEGS``
    mean legs) the slope-limited one if it is ``SLOPE_GAIN`` faster. ``tol`` (mm) is the
    tolerance left for the corners before the vertices move."""
    new, moved = smooth_vertices(vertices, q, H_MAX * tol)
    t_new = estimated_time(new, tol - moved, feed, amax, budget)
    if H_MAX * tol * (len(vertices) - 1) >= SLOPE_LEGS * length:
        new2, moved2 = smooth_vertices(vertices, q, H_MAX * tol, SLOPE)
        t2 = estimated_time(new2, tol - moved2, feed, amax, budget)
        if t2 < SLOPE_GAIN * t_new:
            new, moved, t_new = new2, moved2, t2
    if t_new >= as_programmed:
        return None
    return new, moved


def _integral(vertices, s_vert, s):
    """Integral (mm^2 per axis) of the polyline's position from arc length 0 to ``s``."""
    lengths = np.diff(s_vert)
    seg_int = 0.5 * lengths[:, None] * (vertices[:-1] + vertices[1:])
    cum = np.vstack([np.zeros((1, vertices.shape[1])), np.cumsum(seg_int, axis=0)])
    k = np.clip(np.searchsorted(s_vert, s, side="right") - 1, 0, len(lengths) - 1)
    ds = s - s_vert[k]
    slope = (vertices[k + 1] - vertices[k]) / np.maximum(lengths[k], 1e-300)[:, None]
    return cum[k] + ds[:, None] * vertices[k] + 0.5 * (ds * ds)[:, None] * slope


def _reflected_integral(vertices, s_vert, s):
    """``_integral`` of the polyline continued past both ends by its point reflection
    there (a straight line continues straight), for -S <= s <= 2S (S its length, mm)."""
    total = s_vert[-1]
    before, after = s < 0.0, s > total
    if not (before.any() or after.any()):
        return _integral(vertices, s_vert, s)
    out = _integral(vertices, s_vert, np.where(before, -s, np.where(after, 2.0 * total - s, s)))
    out[before] += 2.0 * vertices[0] * s[before][:, None]
    out[after] = 2.0 * vertices[-1] * (s[after] - total)[:, None] + out[after]
    return out


def _running_average(vertices, s_vert, s, h):
    """Average of the polyline over [s_i - h_i, s_i + h_i] (mm, h_i > 0) for each i, the
    polyline continued past its ends by ``_reflected_integral``'s point reflection."""
    lo, hi = s - h, s + h
    width = np.maximum(hi - lo, 1e-300)[:, None]
    both = _reflected_integral(vertices, s_vert, np.concatenate([hi, lo]))
    return (both[:len(s)] - both[len(s):]) / width


@kernel
def _distance_to_run(points, vertices, near, reach):
    """Distance (mm) of each point to the programmed polyline's segments whose index lies
    within ``reach`` of ``near`` (the segment each point belongs to). Compiled, with numpy's
    order of the sums over the axes."""
    m, d = points.shape
    n_seg = len(vertices) - 1
    best = np.full(m, np.inf)
    for p in range(m):
        for off in range(-reach, reach + 1):
            k = min(max(near[p] + off, 0), n_seg - 1)
            dot = 0.0
            den = 0.0
            for i in range(d):
                ab = vertices[k + 1, i] - vertices[k, i]
                dot += (points[p, i] - vertices[k, i]) * ab
                den += ab * ab
            u = min(max(dot / max(den, 1e-300), 0.0), 1.0)
            gap2 = 0.0
            for i in range(d):
                g = points[p, i] - vertices[k, i] - u * (vertices[k + 1, i] - vertices[k, i])
                gap2 += g * g
            best[p] = min(best[p], math.sqrt(gap2))
    return best


def smooth_vertices(vertices, q, h_max, slope=0.0):
    """New vertices (n, d) mm for the polyline ``vertices`` and how far each moved (mm): the
    running average with the largest half-window <= ``h_max`` that keeps the new vertex, the
    middle of its new legs, and the programmed vertex itself within ``q`` of the other path,
    and each vertex within ``q`` of where it was. The first and last vertices stay. With
    ``slope`` the windows change by at most ``slope`` mm per mm of arc length (``_slope_
    limited``): neighbours then shift alike where a curve is averaged, which otherwise leaves
    a ripple where their windows stand on different steps of the ladder. A window may reach
    past the run's ends (``_reflected_integral``); a vertex for which no such window fits
    takes the ladder again with windows inside the run. Each
    round of the ladder recomputes only the vertices whose window changed and the checks
    that they touch (``_Checks``)."""
    n = len(vertices)
    s_vert = np.concatenate([[0.0], np.cumsum(row_norms(np.diff(vertices, axis=0)))])
    # the windows may reach past the run's ends by up to its length (the reflection), and
    # where none of those fits, within them (``inside``); the ends themselves stay
    inside = np.minimum(s_vert, s_vert[-1] - s_vert)
    room = np.where(inside > 0, s_vert[-1], 0.0)
    level = np.zeros(n, int)                                 # index into the ladder
    ladder = np.concatenate([h_max * np.array([pm.power(RUNG, k) for k in range(LADDER)]), [0.0]])
    checks = _Checks(vertices, q, _reach(h_max, s_vert[-1], n))
    h_was = None                                             # nothing computed yet
    while True:             # levels only rise, to LADDER at most, where a vertex stays put
        h = np.minimum(ladder[level], room)
        if slope:
            h = _slope_limited(h, s_vert, slope)
        h = np.where(_spans_neighbours(h, vertices), h, 0.0)
        changed = None if h_was is None else np.flatnonzero(h != h_was)
        h_was = h
        bad = checks.update(changed, h, s_vert) & (level < LADDER)
        # a vertex that the ladder brought to rest, where windows past the run's ends fit
        # nowhere, takes it again from the first window that fits inside the run
        retry = np.flatnonzero((h == 0) & (level > 0) & (room > inside) & (inside < h_max))
        if not (bad.any() or retry.size):
            break
        room[retry] = inside[retry]
        level[retry] = np.maximum(np.sum(ladder[None, :] > inside[retry, None], axis=1) - 1, 0)
        bad[retry] = False
        level[bad] += 1
        if slope:           # at least to the first step below what the slope limit gave
            below = LADDER + 1 - np.searchsorted(ladder[::-1], h, side="left")
            level[bad] = np.minimum(np.maximum(level[bad], below[bad]), LADDER)
    new = checks.new
    new[0], new[-1] = vertices[0], vertices[-1]
    return new, row_norms(new - vertices)


class _Checks:
    """``smooth_vertices``' new vertices and its band checks (``q`` mm; ``reach``: how many
    programmed legs either side a new point is measured to), kept up to date where windows
    change: each check of a point depends on the new vertices next to it only, so the
    others keep their values (the same values as computing all of them)."""

    def __init__(self, vertices, q, reach):
        n = len(vertices)
        self.vertices, self.q, self.n, self.reach = vertices, q, n, reach
        self.new = vertices.copy()
        self.index = np.minimum(np.arange(n), n - 2)
        self.far = np.zeros(n, bool)          # a new vertex beyond q of the programmed path
        self.far_mid = np.zeros(n - 1, bool)  # the middle of a new leg beyond q of it
        self.back = np.zeros(n, bool)         # a programmed vertex beyond q of the new path

    def update(self, changed, h, s_vert):
        """Take the new windows ``h`` (mm) of the vertices ``changed`` (None: all) and
        return which vertices fail a check (the bad ones and the neighbours sharing the
        blame)."""
        v, new, q, n, idx = self.vertices, self.new, self.q, self.n, self.index
        if changed is None:
            at = legs = pts = slice(None)
            leg_index = np.arange(n - 1)
        else:
            at, pts = changed, _near(changed, range(-3, 4), n)
            legs = leg_index = _near(changed, (-1, 0), n - 1)
        if changed is None or changed.size:
            hc = h[at]
            avg = _running_average(v, s_vert, s_vert[at], np.maximum(hc, 1e-300))
            new[at] = np.where((hc > 0)[:, None], avg, v[at])
            self.far[at] = (_distance_to_run(new[at], v, idx[at], self.reach) > q) | \
                (row_norms(new[at] - v[at]) > q)
            mid = 0.5 * (new[:-1][legs] + new[1:][legs])
            self.far_mid[legs] = _distance_to_run(mid, v, leg_index, self.reach) > q
            # every programmed vertex stays within q of the new path (its corners are
            # reached): the new legs index - 2 .. index + 2 around it
            self.back[pts] = _distance_to_run(v[pts], new, idx[pts], 2) > q
        # the new path at a programmed vertex is the legs to its neighbours, so they share
        # the blame; each vertex also stays within q of where it was programmed (a
        # back-and-forth move longer than the band is not averaged away, though the new
        # path would lie on the old one)
        bad = self.far | self.back
        bad[:-1] |= self.far_mid | self.back[1:]
        bad[1:] |= self.far_mid | self.back[:-1]
        return bad


def _near(changed, offsets, size):
    """The indices ``changed + o`` for each of ``offsets``, within [0, size), once each."""
    out = np.zeros(size, bool)
    for o in offsets:
        k = changed + o
        out[k[(k >= 0) & (k < size)]] = True
    return np.flatnonzero(out)


@kernel
def _slope_limited(h, s, c):
    """The largest half-windows (mm) <= ``h`` that change by at most ``c`` mm per mm of the
    arc length ``s`` (mm) of the vertices: min over j of h_j + c |s_i - s_j|, in two
    passes."""
    out = h.copy()
    for i in range(1, len(out)):
        out[i] = min(out[i], out[i - 1] + c * (s[i] - s[i - 1]))
    for i in range(len(out) - 2, -1, -1):
        out[i] = min(out[i], out[i + 1] + c * (s[i + 1] - s[i]))
    return out


def _spans_neighbours(h, vertices):
    """Whether each vertex's window reaches past both its neighbours: only then does the
    average smooth the path rather than cut one corner (which the corner smoother does
    better, with the whole tolerance). A leg counts ``SPAN_SLACK`` shorter: a window as long
    as a leg, taken as a difference of cumulated lengths (as the room before a run's end
    is), may fall short of the leg's own length by a rounding."""
    legs = row_norms(np.diff(vertices, axis=0)) * (1.0 - SPAN_SLACK)
    need = np.maximum(np.concatenate([[np.inf], legs]), np.concatenate([legs, [np.inf]]))
    return h >= need


def estimated_time(vertices, corner_tol, feed, amax, budget=ToleranceBudget()):
    """A quick estimate (s) of the time along a polyline whose corners are rounded by the
    adaptive parabola: at vertex i, half-length D = min(2 tol_i / sin(theta_i / 2), half of
    each leg) and speed sqrt(amax D / sin(theta_i / 2)) (the blend's centripetal need), at
    most ``feed``; each leg at the mean of its two end speeds. tol_i is what the smoother
    can use of ``corner_tol`` (mm): less ``TOLERANCE_MARGIN``, and at least the exact
    corner's ``budget.corner``."""
    legs = np.diff(vertices, axis=0)
    length = row_norms(legs)
    unit = legs / np.maximum(length, 1e-300)[:, None]
    cos = np.clip(np.sum(unit[:-1] * unit[1:], axis=1), -1.0, 1.0)
    half_sin = np.maximum(np.sqrt(0.5 * (1.0 - cos)), 1e-12)
    usable = np.maximum(corner_tol[1:-1] - TOLERANCE_MARGIN, budget.corner)
    d = np.minimum(2.0 * usable / half_sin, 0.5 * np.minimum(length[:-1], length[1:]))
    speed = np.minimum(np.sqrt(amax * d / half_sin), feed)
    ends = np.concatenate([[feed], speed, [feed]])
    return float(np.sum(length / (0.5 * (ends[:-1] + ends[1:]))))
