"""A streaming check of the hard guarantees, for programs too long to hold: it is fed the
written positions chunk by chunk (the ``sink`` of ``planner.plan_program``) and checks, at the
servo rate, |v| <= vmax and |a| <= amax per axis, path speed <= the programmed feed of each
step's line (guarantees.feed_ratios), and the distance of every sample to the
programmed segments of its line."""

import numpy as np

from cncinterp.stream.segments import Arc, Line

from .guarantees import distance_to_path, feed_ratios


def _arc_distance(seg, pts):
    """Distance (mm) of ``pts`` to a circular or helical arc, to first order in the distance:
    each point is matched to the arc parameter of its angle about the centre (every turn of a
    multi-turn arc tried), then measured radially and along the helix axis."""
    i, j = seg.plane
    rel = np.arctan2(pts[:, j] - seg.center[1], pts[:, i] - seg.center[0]) - seg.theta0
    sweep = abs(seg.sweep)
    rel = np.mod(rel if seg.sweep > 0 else -rel, 2.0 * np.pi)
    best = np.full(len(pts), np.inf)
    for k in range(int(np.ceil(sweep / (2.0 * np.pi))) + 1):
        u = np.clip((rel + 2.0 * np.pi * k) / sweep, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(pts - seg.points(u * seg.length), axis=1))
    return best


def _segment_distance(seg, pts):
    """Distance (mm) of ``pts`` (m, d) to the segment: exact for a line, to first order for
    an arc, to a polyline whose chords sag by at most 1e-6 mm for other curves."""
    if isinstance(seg, Line):
        d = seg.delta
        den = max(float(d @ d), 1e-300)
        u = np.clip((pts - seg.start) @ d / den, 0.0, 1.0)
        return np.linalg.norm(pts - (seg.start + u[:, None] * d), axis=1)
    if isinstance(seg, Arc):
        return _arc_distance(seg, pts)
    step = np.sqrt(8e-6 / max(seg.curvature, 1e-9))
    n = int(min(max(np.ceil(seg.length / step), 8), 2_000_000)) + 1
    return distance_to_path(pts, seg.points(np.linspace(0.0, seg.length, n)))


class StreamingCheck:
    """Feed ``(positions (m, d) mm, lines (m,))``; ``path_tol`` in mm."""

    def __init__(self, machine, segments, path_tol=1e-3):
        self.m = machine
        self.by_line = {}
        # a tick is labelled with the line of the servo increment it lies in, which may have
        # begun on the segments before or end on those after: the segments within one tick's
        # travel either way are candidates too
        reach = 1.5 * float(np.linalg.norm(machine.vmax)) * machine.servo_period
        for i, s in enumerate(segments):
            near = [s]
            for step in (-1, 1):
                travelled, k = 0.0, i + step
                while 0 <= k < len(segments) and travelled < reach:
                    near.append(segments[k])
                    travelled += segments[k].length
                    k += step
            group = self.by_line.setdefault(s.line, [])
            group.extend(x for x in near if all(x is not y for y in group))
        self.feed = {}
        for seg in segments:
            f = np.inf if seg.rapid else seg.feed
            self.feed[seg.line] = max(self.feed.get(seg.line, 0.0), f)
        self.tol = path_tol
        self.prev = None            # last two positions and the last two lines
        self.worst = {"v": 0.0, "a": 0.0, "feed": 0.0, "path": 0.0}
        self.samples = 0
        self.first = None
        self.last = None

    def __call__(self, pos, lines):
        pos = np.asarray(pos, float)
        lines = np.asarray(lines, int)
        if self.first is None:
            self.first = pos[0].copy()
        self.samples += len(pos)
        self.last = pos[-1].copy()
        if self.prev is not None:
            p = np.vstack([self.prev[0], pos])
            ln = np.concatenate([self.prev[1], lines])
        else:
            p, ln = pos, lines
        T = self.m.servo_period
        v = np.diff(p, axis=0) / T
        a = np.diff(p, 2, axis=0) / T**2
        if len(v):
            self.worst["v"] = max(self.worst["v"], float(np.max(np.abs(v) / self.m.vmax)))
            ratio = feed_ratios(np.diff(p, axis=0), ln[1:], self.feed, self.m)
            self.worst["feed"] = max(self.worst["feed"], float(np.max(ratio)))
        if len(a):
            self.worst["a"] = max(self.worst["a"], float(np.max(np.abs(a) / self.m.amax)))
        for n in np.unique(lines):
            segs = self.by_line.get(int(n))
            if not segs:
                continue
            pts = pos[lines == n]
            d = np.min([_segment_distance(s, pts) for s in segs], axis=0)
            self.worst["path"] = max(self.worst["path"], float(d.max()))
        self.prev = (p[-2:], ln[-2:])

    def assert_ok(self, start, end):
        w = self.worst
        assert w["v"] <= 1 + 1e-6, w
        assert w["a"] <= 1 + 1e-3, w
        assert w["feed"] <= 1.0, w
        assert w["path"] <= self.tol, w
        assert np.allclose(self.first, start, atol=1e-9) and np.allclose(self.last, end,
                                                                         atol=1e-9)
