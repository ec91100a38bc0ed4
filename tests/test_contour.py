"""Contour error geometry: hand-computed cases and brute force on random polylines."""

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncinterp.servo.contour import contour_errors

EXAMPLES = int(os.environ.get("CNCINTERP_EXAMPLES", "60"))


def _dense(vertices, step=0.01):
    """A polyline through ``vertices`` sampled every ``step`` or closer."""
    out = [np.asarray(vertices[0], float)]
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
    return np.array(out)


def test_corner_inside_outside_and_sides():
    path = _dense([(0, 0), (10, 0), (10, 10)])     # along +x, then a left turn up +y
    pts = np.array([
        [5.0, 0.3],      # left of the first leg, 0.3 away
        [5.0, -0.2],     # right of it
        [9.0, 0.5],      # inside the corner: 0.5 from the first leg, 1.0 from the second
        [9.5, 1.5],      # inside: 0.5 from the second leg
        [11.0, -1.0],    # outside the corner: sqrt 2 from the vertex
        [10.4, 5.0],     # right of the second leg
        [-3.0, 4.0],     # before the start: 5 from the start point
    ])
    d = contour_errors(pts, path)
    np.testing.assert_allclose(d, [0.3, -0.2, 0.5, 0.5, -np.sqrt(2), -0.4, 5.0], atol=1e-12)


def test_circle_radius_error_and_side():
    a = np.linspace(0, 2 * np.pi, 20001)
    path = 3.0 * np.column_stack([np.cos(a), np.sin(a)])   # counter-clockwise
    pts = np.array([[2.9, 0.0], [0.0, -3.05], [-2.0, 0.0]])
    d = contour_errors(pts, path)
    # sampled circle: chords sag 3 (1 - cos(pi / 20000)) = 3.7e-8 inside the circle
    np.testing.assert_allclose(d, [0.1, -0.05, 1.0], atol=1e-7)


def test_the_nearest_point_is_not_the_current_reference_point():
    path = _dense([(0, 0), (100, 0)])
    lagging = np.array([[20.0, 0.01]])            # far behind a reference at x = 50
    assert contour_errors(lagging, path)[0] == pytest.approx(0.01, abs=1e-12)


def test_horizon_limits_the_search_to_the_local_pass():
    """A retraced line: the window around each point's own reference excludes the pass
    that is nearer but far away in time."""
    out_and_back = _dense([(0, 0), (10, 0), (10, 1), (0, 1)])
    pts = np.array([[5.0, 0.4], [5.0, 0.6]])
    whole = contour_errors(pts, out_and_back)
    np.testing.assert_allclose(np.abs(whole), [0.4, 0.4], atol=1e-12)
    first_pass = np.array([500, 500])                 # vertex index of (5, 0)
    local = contour_errors(pts, out_and_back, first_pass, 400)
    np.testing.assert_allclose(local, [0.4, 0.6], atol=1e-12)


def test_path_at_rest_is_one_point():
    path = np.repeat([[1.0, 2.0]], 50, axis=0)
    assert contour_errors(np.array([[4.0, 6.0]]), path)[0] == pytest.approx(5.0)


def _brute(points, path):
    a, b = path[:-1], path[1:]
    ab = b - a
    out = []
    for p in points:
        length2 = np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300)
        u = np.clip(np.einsum("kd,kd->k", p - a, ab) / length2, 0, 1)
        foot = a + u[:, None] * ab
        out.append(np.min(np.linalg.norm(p - foot, axis=1)))
    return np.array(out)


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=6),
       st.lists(st.tuples(st.floats(-6, 6), st.floats(-6, 6)), min_size=1, max_size=20))
def test_distance_equals_brute_force(vertices, points):
    path = _dense(vertices, step=0.02)
    keep = np.r_[True, np.any(np.diff(path, axis=0) != 0, axis=1)]
    path = path[keep]
    if len(path) < 2:
        return
    pts = np.array(points, float)
    got = np.abs(contour_errors(pts, path))
    want = _brute(pts, path)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
