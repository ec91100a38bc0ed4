"""Generated test programs for the benchmarks, deterministic, coordinates in mm.

    from benchmarks.cases import square, star, zigzag, fillet_contour, cam_like
    text = zigzag(n=200)          # G-code text, G21 G90 G17, ends with M2

Coordinates are rounded to 3 decimals, as CAM output is, so tangent joins of lines and arcs
are only nearly tangent.
"""

from __future__ import annotations

import math

import numpy as np

HEADER = "G21 G90 G17"


def _fmt(x: float) -> str:
    return f"{x:.3f}".rstrip("0").rstrip(".") if x != 0 else "0"


def _program(body: list[str]) -> str:
    return "\n".join([HEADER] + body + ["M2"]) + "\n"


def square(side_d=20.0, feed_mm_min=6000.0) -> str:
    """A square of ``side_d`` mm from the origin, counter-clockwise."""
    s = _fmt(side_d)
    return _program([f"G1 X{s} F{feed_mm_min:g}", f"Y{s}", "X0", "Y0"])


def star(radius_d=10.0, feed_mm_min=6000.0) -> str:
    """The five-pointed star polygon {5/2} of circumradius ``radius_d``, from the top point."""
    pts = [(radius_d * math.cos(math.pi / 2 + k * 4 * math.pi / 5),
            radius_d * math.sin(math.pi / 2 + k * 4 * math.pi / 5)) for k in range(6)]
    x0, y0 = pts[0]
    body = [f"G1 X{_fmt(x - x0)} Y{_fmt(y - y0)} F{feed_mm_min:g}" for x, y in pts[1:2]]
    body += [f"X{_fmt(x - x0)} Y{_fmt(y - y0)}" for x, y in pts[2:]]
    return _program(body)


def zigzag_points(n=200, seg_d=0.2, amplitude_d=0.1) -> np.ndarray:
    """Vertices (n + 1, 2) of ``n`` segments of length ``seg_d``, alternately 0 and
    ``amplitude_d`` mm off the x axis."""
    dx = math.sqrt(seg_d**2 - amplitude_d**2)
    return np.column_stack([np.arange(n + 1) * dx, (np.arange(n + 1) % 2) * amplitude_d])


def zigzag(n=200, seg_d=0.2, amplitude_d=0.1, feed_mm_min=6000.0) -> str:
    """The zig-zag of issue 10: ``n`` segments of 0.2 mm, 0.1 mm across, at 100 mm/s."""
    pts = zigzag_points(n, seg_d, amplitude_d)
    body = [f"G1 X{_fmt(x)} Y{_fmt(y)}" for x, y in pts[1:]]
    body[0] += f" F{feed_mm_min:g}"
    return _program(body)


def straight(length_d, feed_mm_min=6000.0) -> str:
    """One straight G1 along X of ``length_d`` mm."""
    return _program([f"G1 X{length_d:.6f} F{feed_mm_min:g}"])


def fillet_moves(vertices, radius_d, bow_d=0.0, step_d=None) -> list[str]:
    """Moves around the closed polygon ``vertices`` (m, 2) mm with every corner rounded by a
    tangent arc of ``radius_d``; edges are split into ``step_d`` mm pieces bowed ``bow_d`` mm
    off the chord (a CAM polyline of a gentle curve). Starts and ends at the middle of the
    first edge."""
    v = np.asarray(vertices, float)
    m = len(v)
    out, moves = [], []
    for k in range(m):
        a, p, b = v[k - 1], v[k], v[(k + 1) % m]
        d1, d2 = (p - a) / np.linalg.norm(p - a), (b - p) / np.linalg.norm(b - p)
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        phi = math.acos(max(-1.0, min(1.0, float(d1 @ d2))))
        t = radius_d * math.tan(phi / 2)
        normal = np.array([-d1[1], d1[0]]) * (1.0 if cross > 0 else -1.0)
        start, end = p - d1 * t, p + d2 * t
        out.append((start, end, start + normal * radius_d, "G3" if cross > 0 else "G2"))
    first = 0.5 * (out[-1][1] + out[0][0])
    pos = first
    for k, (start, end, center, code) in enumerate(out):
        moves += _edge(pos, start, bow_d, step_d)
        c = center - start
        moves.append(f"{code} X{_fmt(end[0])} Y{_fmt(end[1])} I{_fmt(c[0])} J{_fmt(c[1])}")
        pos = end
    moves += _edge(pos, first, bow_d, step_d)
    return [f"G0 X{_fmt(first[0])} Y{_fmt(first[1])}"] + moves


def _edge(a, b, bow_d, step_d) -> list[str]:
    """G1 moves from ``a`` to ``b``: one line, or ``step_d`` pieces of a bowed curve."""
    length = float(np.linalg.norm(b - a))
    n = 1 if not step_d else max(1, int(round(length / step_d)))
    u = np.linspace(0.0, 1.0, n + 1)[1:]
    normal = np.array([-(b - a)[1], (b - a)[0]]) / max(length, 1e-12)
    pts = a + u[:, None] * (b - a) + np.outer(4 * bow_d * u * (1 - u), normal)
    return [f"G1 X{_fmt(x)} Y{_fmt(y)}" for x, y in pts]


def _polygon(n, radius_d, wobble, phase=0.0) -> np.ndarray:
    """A convex-ish closed polygon of ``n`` vertices, radii varied by ``wobble`` (fraction)."""
    k = np.arange(n)
    r = radius_d * (1 + wobble * np.cos(3 * k + phase))
    ang = 2 * math.pi * k / n + phase
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def fillet_contour(feed_mm_min=3000.0) -> str:
    """A 12-sided contour, r ~ 20 mm, straight edges joined by 2 mm tangent fillet arcs."""
    moves = fillet_moves(_polygon(12, 20.0, 0.15), 2.0)
    moves[1] += f" F{feed_mm_min:g}"
    return _program(moves)


def cam_like(passes=12, feed_mm_min=3000.0) -> str:
    """A CAM-like profile job: ``passes`` offset contours at Z steps, each of bowed edges in
    0.25 mm G1 pieces (about 230 per pass) joined by tangent fillet arcs of 1 mm."""
    body = ["G0 Z5"]
    for k in range(passes):
        r = 20.0 - 0.8 * k
        moves = fillet_moves(_polygon(9, r, 0.2, phase=0.1 * k), 1.0, bow_d=0.3, step_d=0.25)
        body += [moves[0], f"G1 Z{_fmt(-0.5 * (k + 1))} F600", moves[1] + f" F{feed_mm_min:g}"]
        body += moves[2:] + ["G0 Z5"]
    return _program(body)
