import math

import numpy as np
import pytest

from cncinterp import jit
from cncinterp.stream.segments import Arc, Bezier, Line, turn_angle
from cncinterp.path.parabola import Parabola, closed_parabola, parabola_points


def test_line_ends_exact_and_length():
    seg = Line([0.1, 0.2], [3.3, -4.0], 10.0, 1)
    assert seg.length == pytest.approx(math.hypot(3.2, 4.2))
    p = seg.points(np.array([0.0, seg.length]))
    assert np.array_equal(p[0], seg.start) and np.array_equal(p[1], seg.end)


def test_arc_quarter_ccw():
    seg = Arc([1.0, 0.0], [0.0, 1.0], (0, 1), (0.0, 0.0), math.pi / 2, 10.0, 1)
    assert seg.length == pytest.approx(math.pi / 2)
    mid = seg.points(np.array([seg.length / 2]))[0]
    assert mid == pytest.approx([math.sqrt(0.5), math.sqrt(0.5)])
    assert seg.tangent(0.0) == pytest.approx([0.0, 1.0])


def test_helix_length_and_linear_axis():
    seg = Arc([1.0, 0.0, 0.0], [1.0, 0.0, 2.0], (0, 1), (0.0, 0.0), 2 * math.pi, 10.0, 1)
    assert seg.length == pytest.approx(math.hypot(2 * math.pi, 2.0))
    p = seg.points(np.linspace(0, seg.length, 5))
    assert p[:, 2] == pytest.approx([0, 0.5, 1.0, 1.5, 2.0])
    assert np.hypot(p[:, 0], p[:, 1]) == pytest.approx(1.0)


def test_bezier_quadratic_length_matches_closed_form():
    # y = x^2 on [0, 1] is the quadratic Bezier (0,0), (0.5,0), (1,1).
    seg = Bezier([0.0, 0.0], [1.0, 1.0], (0, 1), [[0, 0], [0.5, 0], [1, 1]], 10.0, 1)
    exact = (2 * math.sqrt(5) + math.asinh(2)) / 4
    assert seg.length == pytest.approx(exact, rel=1e-9)
    s = np.linspace(0, seg.length, 101)
    p = seg.points(s)
    assert p[:, 1] == pytest.approx(p[:, 0] ** 2, abs=1e-12)
    assert seg.curvature == pytest.approx(2.0, rel=1e-3)   # at the vertex x = 0


def test_turn_angle():
    assert turn_angle(np.array([1.0, 0]), np.array([0, 1.0])) == pytest.approx(math.pi / 2)
    assert turn_angle(np.array([1.0, 0]), np.array([-1.0, 0])) == pytest.approx(math.pi)


def test_parabola_curvature_between_bounds_the_curvature_of_each_span():
    from cncinterp.path.parabola import Parabola
    p = Parabola([0.0, 0.0], [1.0, 0.0], [1.3, 1.0], 10.0, 1)     # asymmetric legs
    s = np.linspace(0.0, p.length, 4001)
    u = p._u_of_s(s)
    a, b, c = p._abc
    kappa = p._cross / (2.0 * (a * u * u + b * u + c) ** 1.5)     # exact, densely sampled
    assert kappa.max() == pytest.approx(p.curvature, rel=1e-4)
    rng = np.random.default_rng(1)
    i0 = rng.integers(0, len(s) - 1, 500)
    i1 = np.minimum(i0 + rng.integers(0, 400, 500), len(s) - 1)
    bound = p.curvature_between(s[i0], s[i1])
    exact = np.array([kappa[x:y + 1].max() for x, y in zip(i0, i1)])
    assert np.all(bound >= exact * (1 - 1e-12))
    # tight to a table cell: the ends of the parabola are far less curved than its apex
    ends = p.curvature_between(np.array([0.0, p.length]), np.array([0.0, p.length]))
    assert np.all(ends < 0.6 * p.curvature)
    assert np.all(ends <= kappa[[0, -1]] * 1.3)


def test_line_point_is_points_at_one_arc_length():
    seg = Line([0.3, -1.7, 2.0], [4.1, 2.9, 2.5], 10.0, 1)
    for s in (-1.0, 0.0, 1e-9, 0.37, 2.0, seg.length * (1 - 1e-16), seg.length, seg.length + 1):
        assert np.array_equal(seg.point(s), seg.points(np.array([s]))[0])


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("d", [2, 3])
def test_parabola_points_of_many_are_each_ones_points_bit_for_bit(monkeypatch, compiled, d):
    """Corners of all shapes (so Newton stops after different steps on each), arc lengths
    before, at and beyond the ends, written into scattered rows; compiled and as Python."""
    monkeypatch.setattr(jit._State, "compiled", compiled)
    monkeypatch.setattr(jit._State, "pinned", True)
    rng = np.random.default_rng(7 + d)
    pars = [Parabola(*rng.normal(0.0, rng.uniform(0.01, 5.0), (3, d)), 10.0, 1)
            for _ in range(60)]
    pars = [g for g in pars if closed_parabola(g)]
    assert len(pars) > 40
    count = rng.integers(1, 30, len(pars))
    s = [np.sort(np.concatenate([[0.0, g.length][:c], rng.uniform(-0.1, 1.1, c) * g.length]))[:c]
         for g, c in zip(pars, count)]
    flat = np.concatenate(s)
    rows = np.sort(rng.choice(len(flat) + 50, len(flat), replace=False))
    out = np.full((len(flat) + 50, d), np.nan)
    parabola_points(pars, count, flat, out, rows)
    expect = np.concatenate([g.points(x) for g, x in zip(pars, s)])
    assert np.array_equal(out[rows].view(np.int64), expect.view(np.int64))
    assert np.isnan(np.delete(out, rows, axis=0)).all()
