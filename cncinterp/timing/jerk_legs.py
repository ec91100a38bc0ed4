"""Stretches between two rests planned as straight legs of S-curves (jerk.JerkFilter's
alternatives to the moving average).

    ticks = straight_motion(shape, start, pos, line)          # a straight stretch, or None
    ticks = polyline_motion(shape, start, pos, line, blends)  # straight legs and blends, or None

``shape`` is a jerk.JerkShape (its ``period`` s, ``amax`` mm/s^2 and ``jmax`` mm/s^3 per axis,
``keeps_limits``); ``start`` (d,) mm the rest the stretch leaves, ``pos`` (m, d) mm its servo
ticks in the jerk-free plan (the last one at rest), ``line`` (m,) their source lines. Each
returns (ticks (n, d) mm, lines (n,)), checked against amax and jmax, or None.

A straight stretch becomes the least-time rest-to-rest motion along its line (scurve.SCurve).
``corner_lines``, ``line_like``, ``along_limit`` and ``ramp_time`` serve
JerkShape._stop_corners, which rests at a blended corner where that is faster.

A stretch of straight runs joined by blends (parabola.Parabola: ``blends`` holds each blend's
start, control point and end, (3, d) mm) becomes the legs of the polyline through the blends'
control points, each leg an S-curve from rest to rest: the motion exact mode would plan on
the band's path, with no rest ticks at the corners (an S-curve ends at zero speed and
acceleration, so the next may start on the following tick). The band holds each control
point within the tolerance (band.py, smooth.py).
"""

from __future__ import annotations

import math

import numpy as np

from ..stream.segments import Line
from ..path.parabola import Parabola
from .scurve import SCurve

#: Distance (mm) within which a tick counts as on a line.
ON_LINE = 1e-8
#: Distance (mm) within which a blend's start and control point count as on a leg's line.
ON_LEG = 1e-6
#: First window (ticks) a straight run or a blend's end is looked for in, then 4x larger: the
#: search costs about the ticks it passes, not the stretch's length, per leg.
WINDOW = 256
#: Blends tried at a corner (the latest first), where several lie on the same spot.
TRIES = 4


class BlendLog:
    """The latest ``size`` blends, oldest first, kept in one array (a ring) so that a stretch
    reads them without copying many small arrays: each (4, d) mm, its start, control point
    and end, and in every place of the last row the deviation from the plan's path the jerk
    shaping may add there (``JerkShape.deviation``: the average's share of the tolerance)."""

    def __init__(self, size):
        self.size, self.data, self.count = size, None, 0

    def append(self, start, ctrl, end, room):
        """Add a blend, unless it is the last one again (a segment carried on into the next
        stage-1 record)."""
        if self.data is None:
            self.data = np.empty((self.size, 4, len(start)))
        last = self.data[(self.count - 1) % self.size]
        if self.count and np.array_equal(last[:3], (start, ctrl, end)):
            return
        self.data[self.count % self.size, :3] = (start, ctrl, end)
        self.data[self.count % self.size, 3] = room
        self.count += 1

    def __len__(self):
        return min(self.count, self.size)

    def table(self):
        """The blends held, (k, 4, d) mm, oldest first."""
        if self.count <= self.size:
            return self.data[:self.count]
        head = self.count % self.size
        return np.concatenate([self.data[head:], self.data[:head]])


def straight_motion(shape, start, pos, line):
    """The least-time rest-to-rest motion from ``start`` through the ticks ``pos`` (m, d) mm,
    when they lie on the line from ``start`` to ``pos[-1]`` and go one way: (ticks, lines),
    checked against the limits; else None."""
    if straight_run(start, pos) < len(pos):
        return None
    along = _along(start, pos, pos[-1])
    leg = _s_curve(shape, start, pos[-1], _peak_speed(start, pos, shape.period))
    if leg is None or not shape.keeps_limits(start, leg[0]):
        return None
    return leg[0], line[np.minimum(np.searchsorted(along, leg[1]), len(line) - 1)]


def polyline_motion(shape, start, pos, line, blends):
    """For a stretch that runs straight from ``start``, turns on blends of ``blends`` (a
    BlendLog) and runs straight between them (or from one blend into the next) to its end:
    the motion along the polyline through their control points, each leg the least-time
    rest-to-rest S-curve within the plan's peak path speed on the stretch (so within its feed:
    a feed change is a rest, JerkShape.items) and the axes' vmax along the leg; (ticks, lines)
    checked against the limits, else None (a stretch without a corner, or with a curve that
    is not a blend of ``blends``)."""
    legs = polyline_legs(start, pos, blends)
    if legs is None or len(legs) < 2:
        return None
    speed, ticks, lines = _peak_speed(start, pos, shape.period), [], []
    for anchor, end, a, b in legs:
        leg = _s_curve(shape, anchor, end, speed)
        if leg is None:
            return None
        ticks.append(leg[0])
        a, b = min(a, len(pos) - 1), max(b, a + 1)       # a leg's ticks: at least one
        along = np.maximum.accumulate(_along(anchor, pos[a:b], end))
        lines.append(line[a:b][np.minimum(np.searchsorted(along, leg[1]), b - a - 1)])
    out = np.vstack(ticks)
    if not shape.keeps_limits(start, out):
        return None
    return out, np.concatenate(lines)


def polyline_legs(start, pos, blends):
    """The legs of the polyline a stretch (ticks ``pos`` (m, d) mm from rest at ``start``)
    follows: [(anchor, end, a, b)]: the leg from ``anchor`` to ``end`` (mm, the control points
    of its blends or the stretch's ends), whose plan ticks are pos[a:b] (its straight run
    and the blends after it); None where the stretch is not straight runs joined by blends
    of ``blends`` (a BlendLog)."""
    if not len(blends):
        return None
    full = np.vstack([np.asarray(start, float)[None, :], pos])   # full[i] is pos[i - 1]
    legs, anchor, i, m, table, last = [], full[0], 1, len(full), blends.table(), -1
    while True:                            # after a blend, along its end's line
        run = _windowed_run(anchor, full, i, None if last < 0 else table[last, 2])
        if i + run >= m:
            legs.append((anchor, full[-1], i - 1, m - 1))
            return legs
        if run >= 2:
            hit = _next_blend(table, last, anchor, full, i + run)
        else:                              # no straight run: a blend joined to the last
            hit = _chained(table, last, anchor, full, i + run)
        if hit is None:
            return None
        last, j = hit
        legs.append((anchor, table[last, 1], i - 1, j - 1))
        anchor, i = table[last, 1], j


def _chained(table, last, anchor, pos, k):
    """(index, j) of the blend that starts where the blend ``last`` ends (``joins``), or at
    ``anchor`` where there is no last (a stretch that starts on a blend), with the ticks
    from ``pos[k]`` following it (``_passed``); else None."""
    if last >= 0:
        nxt = last + 1 < len(table) and joins(table[last, :3], table[last + 1, :3])
        found = [last + 1] if nxt else []
    else:
        found = np.flatnonzero(np.max(np.abs(table[:, 0] - anchor), axis=1) <= ON_LEG)
        found = found[:TRIES].tolist()
    return _passed(table, found, pos, k)


def _next_blend(table, after, anchor, pos, k, first=0):
    """(index, j): a blend of ``table[first:]`` (the few after index ``after`` first, where
    one is) whose start and control point lie on the line from ``anchor`` through
    ``pos[k - 1]``, the start at most a step beyond ``pos[k]`` (the servo ticks interpolate
    the plan's) and the control point beyond it, and whose ticks from pos[k] on pass it
    (``_passed``); None without one."""
    if after >= 0:                         # the next blends first: they come in order
        hit = _next_blend(table[:after + 1 + TRIES * 4], -1, anchor, pos, k, after + 1)
        if hit is not None:
            return hit
    u = _unit(pos[k - 1] - anchor)
    rel = table[first:, :2, :] - anchor                          # starts, control points
    along = _dot(rel, u)
    off = np.sqrt(_square(rel - along[..., None] * u))
    s1 = float(_dot(pos[k] - anchor, u))
    step = float(np.sqrt(_square(pos[k] - pos[k - 1])))          # a tick's interpolation
    ok = ((off[:, 0] <= ON_LEG) & (off[:, 1] <= ON_LEG) & (along[:, 0] >= -ON_LEG)
          & (along[:, 0] <= s1 + step + ON_LEG) & (along[:, 1] >= s1 - ON_LEG))
    return _passed(table, (np.flatnonzero(ok)[:TRIES] + first).tolist(), pos, k)


def _passed(table, found, pos, k):
    """(index, j) for the first blend of ``table`` at the indices ``found`` whose ticks from
    ``pos[k]`` end at ``pos[j]`` (``_blend_end``) and whose control point is within its room
    (the last row) of them: a polyline through it stays within the average's share of the
    tolerance, whatever the blend joins (the legs to it are its tangents, nearer to it than
    its control point); else None."""
    for idx in found:
        nxt = table[idx + 1, :3] if idx + 1 < len(table) else None
        j = _blend_end(pos, k, table[idx, :3], nxt)
        if j is None:
            continue
        if _distance(table[idx, 1], pos[k - 1:j + 1]) <= table[idx, 3, 0]:
            return idx, j
    return None


def _distance(point, ticks) -> float:
    """Distance (mm) from ``point`` to the polyline through ``ticks`` (m, d) mm (its chords
    lie on the far side of a convex blend from the blend's control point)."""
    a, d = ticks[:-1], np.diff(ticks, axis=0)
    dd = np.maximum(_square(d), 1e-300)
    t = np.clip(_dot(point - a, d) / dd, 0.0, 1.0)
    gap = a + t[:, None] * d - point
    return float(np.sqrt(np.min(_square(gap)))) if len(a) else math.inf


def _blend_end(pos, k, blend, nxt=None):
    """The first tick j >= k past the blend (start, control point, end): on the line from its
    control point through its end, at or beyond the end, or, where the blend ``nxt`` starts on
    that line (``joins``) within a step, moving on beyond its end; with every tick
    of pos[k:j] within the blend's bounding box (its curve lies in the triangle of its three
    points) grown by the largest step among the ticks looked at, or within two steps of its
    ends (the ticks interpolate the plan's, so the first and last mix the blend with the
    line); None without one."""
    a, c, b = blend
    u, reach = _unit(b - c), float(np.sqrt(_square(b - c)))
    gap = math.inf if nxt is None or not joins(blend, nxt) else float(np.sqrt(_square(nxt[0] - b)))
    w = WINDOW
    while True:
        part = pos[k - 1:k + w]
        along = _dot(part - c, u)
        off = np.sqrt(_square(part - c - along[:, None] * u))
        step = float(np.sqrt(np.max(_square(np.diff(part, axis=0)))))
        into = gap <= step + ON_LEG        # no tick need fall between the two blends
        beyond = along[1:] >= reach - ON_LINE
        past = np.flatnonzero(beyond & ((off[1:] <= ON_LINE) | (into & (np.diff(along) > 0.0))))
        lo, hi = np.min(blend, axis=0) - (ON_LEG + step), np.max(blend, axis=0) + (ON_LEG + step)
        near = np.minimum(_square(part[1:] - a), _square(part[1:] - b))
        out = np.flatnonzero(np.any((part[1:] < lo) | (part[1:] > hi), axis=1)
                             & (near > 4.0 * step * step))
        if len(out) and (not len(past) or out[0] < past[0]):
            return None
        if len(past):
            return k + int(past[0])
        if k + w >= len(pos):
            return None
        w *= 4


def joins(blend, nxt) -> bool:
    """Whether the blend ``nxt`` starts on the line from ``blend``'s control point through
    its end, at or beyond that end, its control point on that line too: the straight run
    between the two (if any) may be shorter than a tick's step."""
    _, c0, b0 = blend
    a1, c1, _ = nxt
    u = _unit(b0 - c0)
    reach = float(np.sqrt(_square(b0 - c0)))
    s_a, s_c = float(_dot(a1 - c0, u)), float(_dot(c1 - c0, u))
    off_a, off_c = a1 - c0 - s_a * u, c1 - c0 - s_c * u
    return bool(np.sqrt(_square(off_a)) <= ON_LEG and np.sqrt(_square(off_c)) <= ON_LEG
                and s_a >= reach - ON_LEG and s_c >= s_a - ON_LEG and s_c > 0.0)


def _windowed_run(anchor, pos, i, toward=None) -> int:
    """``straight_run(anchor, pos[i:], toward)``, looked for in growing windows."""
    w = WINDOW
    while True:
        part = pos[i:i + w]
        run = straight_run(anchor, part, toward=toward)
        if run < len(part) or i + w >= len(pos):
            return run
        w *= 4


def _dot(a, u):
    """Dot products of the rows (last axis) of ``a`` with the rows of ``u``, the columns
    added in order (no BLAS, no pairwise sum: the same bits on every CPU, and no reduction's
    overhead on these short rows)."""
    acc = a[..., 0] * u[..., 0]
    for j in range(1, a.shape[-1]):
        acc = acc + a[..., j] * u[..., j]
    return acc


def _square(a):
    """Squared lengths of the rows (last axis) of ``a``, the columns added in order."""
    return _dot(a, a)


def _unit(v):
    return v / float(np.sqrt(_square(v)))


def _along(start, pos, end):
    """Path positions (mm) of ``pos`` along the line from ``start`` towards ``end``."""
    return _dot(pos - start, _unit(end - start))


def straight_run(start, pos, tol=ON_LINE, toward=None) -> int:
    """How many leading ticks of ``pos`` lie on one line from ``start`` (within ``tol`` mm) and
    go one way along it: the line towards ``toward`` (mm) where given, else that of the
    farthest of them, found again until it holds."""
    rel = pos - start
    dist = np.sqrt(_square(rel))
    far = int(np.argmax(dist > 1e-2)) if np.any(dist > 1e-2) else len(pos) - 1
    if dist[far] <= 0.0 and toward is None:
        return 0
    n = 0
    for _ in range(4 if toward is None else 1):
        u = _unit((pos[far] if toward is None else toward) - start)
        along = _dot(rel, u)
        across = rel - along[:, None] * u
        off = np.sqrt(_square(across))
        ok = (off <= tol) & (np.concatenate([[True], np.diff(along) >= 0.0]))
        n = len(pos) if ok.all() else int(np.argmin(ok))
        if n == 0 or n - 1 == far:
            break
        far = n - 1
    return n


def _peak_speed(start, pos, T) -> float:
    """The plan's peak path speed (mm/s) over the ticks ``pos`` after ``start``."""
    steps = np.diff(np.vstack([start[None, :], pos]), axis=0)
    return float(np.sqrt(np.max(_square(steps)))) / T


def _s_curve(shape, start, end, speed):
    """The ticks (n, d) mm of the least-time rest-to-rest motion from ``start`` to ``end``
    along their line within ``speed`` (mm/s) and the axes' vmax, amax and jmax, and their
    path positions (mm); None without a finite jerk limit along it."""
    chord = end - start
    length = float(np.sqrt(_square(chord)))
    if length <= 0.0 or not speed > 0.0:
        return None
    u = chord / length
    moving = np.abs(u) > 0.0

    def along(limits):                     # the path's limit along u: min_j limit_j / |u_j|
        return float(np.min(np.asarray(limits)[moving] / np.abs(u[moving])))

    accel, jerk = along(shape.amax) * (1.0 - 1e-4), along(shape.jmax) * (1.0 - 1e-6)
    if not math.isfinite(jerk):
        return None
    if shape.vmax:
        speed = min(speed, along(shape.vmax))
    T = shape.period
    curve = SCurve.rest_to_rest(length, speed, accel, jerk)
    n = max(int(math.ceil(curve.duration / T - 1e-9)), 1)
    s = curve.positions(np.arange(1, n + 1) * (curve.duration / n))
    s[-1] = length
    out = start + s[:, None] * u
    out[-1] = end
    return out, s


def along_limit(u, limits) -> float:
    """The path's limit along the unit direction ``u`` of per-axis ``limits``:
    min_j limit_j / |u_j| (inf where none binds)."""
    moving = np.abs(u) > 0.0
    if not len(limits) or not np.any(moving):
        return math.inf
    return float(np.min(np.asarray(limits)[moving] / np.abs(u[moving])))


def ramp_time(length, v0, top, accel) -> float:
    """Time (s) over ``length`` mm from ``v0`` mm/s, speeding up at ``accel`` mm/s^2 to at
    most ``top`` mm/s."""
    reach = (top * top - v0 * v0) / (2.0 * accel)
    if reach >= length:
        return (math.sqrt(v0 * v0 + 2.0 * accel * length) - v0) / accel
    return (top - v0) / accel + (length - reach) / top


def corner_lines(a, blend, b) -> bool:
    """Whether ``blend`` (a Parabola) rounds the corner between the straight moves ``a`` and
    ``b``: it starts where ``a`` ends and ends where ``b`` starts, its control point on both."""
    if not (isinstance(a, Line) and isinstance(blend, Parabola) and isinstance(b, Line)
            and not a.rapid and not b.rapid and a.length > 0 and
            b.length > 0 and a.jerk and b.jerk and blend.jerk):   # (G64 R0 keeps its plan)
        return False
    near = 1e-9 * (1.0 + float(np.max(np.abs(blend.ctrl))))
    return bool(np.max(np.abs(a.end - blend.start)) <= near and
                np.max(np.abs(b.start - blend.end)) <= near and
                off_line(a, blend.ctrl) <= 1e-7 and off_line(b, blend.ctrl) <= 1e-7)


def off_line(seg, p) -> float:
    """Distance (mm) of ``p`` from the line through the straight move ``seg``."""
    u = seg.delta / seg.length
    rel = p - seg.start
    across = rel - float(_dot(rel, u)) * u
    return float(np.sqrt(_square(across)))


def line_like(seg, start, end):
    """A straight move from ``start`` to ``end`` (mm) with ``seg``'s feed, line and modes."""
    out = Line(start, end, seg.feed, seg.line, seg.rapid)
    for key in ("blend", "merge", "jerk", "band_moved", "band_tol"):
        if hasattr(seg, key):
            setattr(out, key, getattr(seg, key))
    return out
