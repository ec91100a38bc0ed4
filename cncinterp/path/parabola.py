"""The corner blend (a quadratic Bezier in all axes, ``Parabola``), the part of a curve a
blend leaves (``Trimmed``), and the kernels that sample many of them at once (mm).

    par = Parabola(start, corner, end, feed, line)
    parabola_points(pars, count, s, out, rows)   # many blends' points at once, into out
    segment_rows(x, s, first, count, length, ends, out, rows)   # lines' and blends' rows

Arc length ``s`` (mm) parametrises each, as every segment of the stream (stream/segments.py).
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.segments import GAUSS_NODES, GAUSS_WEIGHTS, Segment, weighted_rows
from ..jit import kernel


class Parabola(Segment):
    """Quadratic Bezier from ``start`` through the control point ``corner`` to ``end``, in all
    axes at once (mm): the blend of a rounded corner. Its arc length is in closed form and
    inverted by Newton's method, so building one costs a few microseconds and its points lie
    exactly on the curve, evenly spaced in ``s`` to rounding.

    With A = corner - start and B = end - 2 corner + start, B'(u) = 2 (A + u B) and
    |B'(u)|^2 = 4 (a u^2 + b u + c), a = B.B, b = 2 A.B, c = A.A.
    """

    def __init__(self, start, corner, end, feed, line):
        self.start = np.asarray(start, float)
        self.end = np.asarray(end, float)
        self.ctrl = np.asarray(corner, float)
        self.feed, self.line = feed, line
        self._a_vec = self.ctrl - self.start
        self._b_vec = self.end - 2.0 * self.ctrl + self.start
        a_vec, b_vec = self._a_vec, self._b_vec
        a, b, c = pm.dot(b_vec, b_vec), 2.0 * pm.dot(a_vec, b_vec), pm.dot(a_vec, a_vec)
        self._abc = a, b, c
        self._form = _closed_form(a, b, c)
        if self._form is not None:
            self._coef = np.array((a, b, c) + self._form)
        self._u_tab = _PARABOLA_U
        self._s_tab = self._arc_length(self._u_tab)
        self.length = float(self._s_tab[-1])
        # |A x B| from the Gram determinant (any number of axes)
        self._cross = math.sqrt(max(a * c - (0.5 * b) * (0.5 * b), 0.0))
        self._u_apex = min(max(-b / (2.0 * a), 0.0), 1.0) if a > 0 else 0.0
        self.curvature = float(self._curvature(self._u_apex))

    def _curvature(self, u):
        """Curvature (1/mm) at the Bezier parameter ``u`` (a float, or an array): |A x B| /
        (2 q^1.5), q = |B'|^2 / 4, q^1.5 taken as q sqrt(q) (pow's last bit depends on the
        CPU)."""
        a, b, c = self._abc
        q = a * u * u + b * u + c
        if isinstance(q, float) and 1e-200 <= q <= 1e200:    # no clamp, no under/overflow
            return self._cross / (2.0 * (q * math.sqrt(q)))
        q = np.maximum(q, 1e-300)
        return self._cross / (2.0 * (q * np.sqrt(q)))

    def end_curvatures(self):
        """Curvature (1/mm) at the start and at the end (u = 0 and 1)."""
        return float(self._curvature(0.0)), float(self._curvature(1.0))

    def curvature_between(self, s0, s1):
        """An upper bound (1/mm) on the curvature over each span [s0, s1] (mm): the curvature
        |A x B| / (2 q^1.5) rises to the apex (q = |B'|^2 / 4 least) and falls after it, so on
        the cells of a table in s that hold the span it is largest at the cell end nearest
        the apex, or at the apex if they hold it."""
        if not hasattr(self, "_k_tab"):
            u = np.append(np.linspace(0.0, 1.0, 33), self._u_apex)
            s = self._arc_length(u)
            self._k_s, self._k_apex = s[:-1], float(s[-1])
            self._k_tab = self._curvature(u[:-1])
        last = len(self._k_s) - 1
        lo = np.clip(np.searchsorted(self._k_s, s0, side="right") - 1, 0, last)
        hi = np.clip(np.searchsorted(self._k_s, s1, side="left"), 0, last)
        holds = (self._k_s[lo] <= self._k_apex) & (self._k_apex <= self._k_s[hi])
        near = np.where(self._k_s[hi] < self._k_apex, hi, lo)
        return np.where(holds, self.curvature, self._k_tab[near])

    def _speed(self, u):
        """|B'(u)| (mm per unit u)."""
        a, b, c = self._abc
        return 2.0 * np.sqrt(np.maximum(a * u * u + b * u + c, 0.0))

    def _arc_length(self, u):
        """Arc length (mm) from u = 0 to ``u``: the integral of 2 sqrt(a u^2 + b u + c)."""
        a, b, c = self._abc
        if self._form is None:
            if a <= 1e-24 * max(c, 1e-300):        # a straight, evenly parametrised line
                return 2.0 * math.sqrt(c) * u
            return self._quadrature(u)              # nearly straight: the closed form cancels
        # closed form, u (m,): 2 [F(u) - F(0)], F(x) = t q / (4a) + disc / (8 a^1.5)
        # ln(t + 2 sqrt(a) q), q = sqrt(a x^2 + b x + c), t = 2 a x + b, disc = 4 a c - b^2
        terms = np.empty((3, len(u)))
        _newton_terms(u, self._coef, terms[0], terms[1], terms[2])
        return terms[1] + self._form[4] * pm.log_array(terms[2])

    def _quadrature(self, u):
        """Arc length by 8-point Gauss-Legendre (a fallback for degenerate parabolas)."""
        u = np.asarray(u, float)
        half = 0.5 * u
        nodes = half[:, None] * (1.0 + GAUSS_NODES[None, :])
        return half * weighted_rows(self._speed(nodes), GAUSS_WEIGHTS)

    def _u_of_s(self, s):
        """Bezier parameter at arc length ``s`` (mm) by safeguarded Newton iterations."""
        s = np.asarray(s, float)
        tol = 1e-13 * max(self.length, 1.0)
        if self._form is not None and self.length > 0:
            return self._closed_newton(s.reshape(-1), tol).reshape(s.shape)
        s = np.minimum(np.maximum(s, 0.0), self.length)
        if self.length <= 0:
            return np.zeros_like(s)
        u = np.interp(s, self._s_tab, self._u_tab)
        for _ in range(8):
            f = self._arc_length(u) - s
            u = np.minimum(np.maximum(u - f / np.maximum(self._speed(u), 1e-300), 0.0), 1.0)
            if np.abs(f).max() <= tol:
                break
        return u

    def _closed_newton(self, s, tol):
        """Newton on the closed form from the table's guess at arc lengths ``s`` (m,) mm:
        compiled steps around portable_math's log (the same values as ``_arc_length``, bit for
        bit). Returns u (m,)."""
        coef = self._coef
        s, u, terms = _newton_start(s, self.length, self._s_tab, self._u_tab, coef)
        log = terms[2]
        for _ in range(8):
            pm.log_array(log, out=log)
            if _newton_step(u, s, coef, terms[0], terms[1], terms[2]) <= tol:
                break
        return u

    def points(self, s):
        if self._form is not None and self.length > 0 and s.__class__ is np.ndarray and \
                s.ndim == 1 and s.dtype == np.float64:       # _u_of_s's path, without its checks
            u = self._closed_newton(s, 1e-13 * max(self.length, 1.0))
            return _parabola_points(u, s, self.length, self.start, self.end, self._a_vec,
                                    self._b_vec)
        s = np.asarray(s, float)
        u = self._u_of_s(s)
        if self._form is not None and s.ndim == 1:
            return _parabola_points(u, s, self.length, self.start, self.end, self._a_vec,
                                    self._b_vec)
        u = u[:, None]
        out = self.start + 2.0 * u * self._a_vec + u * u * self._b_vec
        return self._exact_ends(s, out)

    def tangent(self, s):
        """Unit tangent at ``s`` (mm); at the ends (asked at every join) computed once and
        kept."""
        end = None
        if self._form is not None and (s <= 0.0 or s >= self.length):
            end = 0 if s <= 0.0 else 1       # Newton starts on a table node, where f = 0
            kept = self.__dict__.get("_end_tangents")
            if kept is not None and kept[end] is not None:
                return kept[end]
            u = float(end)
        else:
            u = float(self._u_of_s(np.array([s]))[0])
        d = self._a_vec + u * self._b_vec
        n = pm.norm(d)
        if n <= 0:
            return super().tangent(s)
        t = d / n
        if end is not None:
            kept = self.__dict__.setdefault("_end_tangents", [None, None])
            kept[end] = t
        return t


@kernel
def _newton_terms(u, coef, q, pre, arg):
    """For the closed form of ``Parabola._arc_length`` at ``u`` (m,): into ``q``, ``pre`` and
    ``arg`` (m,), q, the term before the log and the log's argument (the rows of Newton's
    ``terms``); ``coef`` is a, b, c and ``_closed_form``'s constants."""
    a, b, c, two_a, b_rc, two_ra, log_den = coef[0], coef[1], coef[2], coef[3], coef[4], \
        coef[5], coef[6]
    for i in range(len(u)):
        qi = math.sqrt(max(a * u[i] * u[i] + b * u[i] + c, 0.0))
        t = two_a * u[i] + b
        q[i] = qi
        pre[i] = (t * qi - b_rc) / two_a
        arg[i] = (t + two_ra * qi) / log_den


@kernel
def _newton_start(s, length, s_tab, u_tab, coef):
    """Newton's start at arc lengths ``s`` (m,) mm: ``_newton_guess`` and ``_newton_terms``
    there. Returns (s clipped, u, terms)."""
    m = len(s)
    s_out, u, terms = np.empty(m), np.empty(m), np.empty((3, m))
    _newton_guess(s, length, s_tab, u_tab, s_out, u)
    _newton_terms(u, coef, terms[0], terms[1], terms[2])
    return s_out, u, terms


@kernel
def _newton_guess(s, length, s_tab, u_tab, s_out, u):
    """Into ``s_out`` and ``u``: arc lengths ``s`` (m,) mm clipped to [0, length]
    (np.minimum / np.maximum's values) and u there from the table (np.interp's node and
    slope formula)."""
    last = len(s_tab) - 1
    j = 0
    for i in range(len(s)):
        x = s[i]
        if x < 0.0:
            x = 0.0
        if x > length:
            x = length
        s_out[i] = x
        if x != x:
            u[i] = x
        elif x < s_tab[0]:
            u[i] = u_tab[0]
        elif x >= s_tab[last]:
            u[i] = u_tab[last]
        else:       # the last node at or before x, walking from the one before
            while j > 0 and s_tab[j] > x:
                j -= 1
            while j + 1 < last and s_tab[j + 1] <= x:
                j += 1
            if s_tab[j] == x:
                u[i] = u_tab[j]
            else:
                slope = (u_tab[j + 1] - u_tab[j]) / (s_tab[j + 1] - s_tab[j])
                u[i] = slope * (x - s_tab[j]) + u_tab[j]
                if u[i] != u[i]:
                    u[i] = slope * (x - s_tab[j + 1]) + u_tab[j + 1]
                    if u[i] != u[i] and u_tab[j] == u_tab[j + 1]:
                        u[i] = u_tab[j]


@kernel
def _newton_step(u, s, coef, q, pre, arg):
    """One Newton step on ``u`` (m,) towards arc lengths ``s`` (mm), given the terms of
    ``_newton_terms`` with the log taken; the terms for the new ``u`` replace them. Returns
    the largest |arc length - s| (mm) before the step."""
    log_k = coef[7]
    worst = 0.0
    for i in range(len(u)):
        f = pre[i] + log_k * arg[i] - s[i]
        u[i] = min(max(u[i] - f / max(2.0 * q[i], 1e-300), 0.0), 1.0)
        worst = max(worst, abs(f))
    _newton_terms(u, coef, q, pre, arg)
    return worst


@kernel
def _parabola_points(u, s, length, start, end, a_vec, b_vec):
    """Points (m, d) mm of the parabola at parameters ``u`` (m,), start + 2 u A + u^2 B, and
    exactly ``start`` / ``end`` where ``s`` (mm) is at or beyond an end."""
    m, d = len(u), len(start)
    out = np.empty((m, d))
    for i in range(m):
        for j in range(d):
            if s[i] >= length:
                out[i, j] = end[j]
            elif s[i] <= 0.0:
                out[i, j] = start[j]
            else:
                out[i, j] = start[j] + 2.0 * u[i] * a_vec[j] + u[i] * u[i] * b_vec[j]
    return out


def closed_parabola(g) -> bool:
    """Whether segment ``g`` is a Parabola that ``parabola_points`` evaluates: closed form,
    length > 0 (the path ``Parabola.points`` takes for an array of arc lengths)."""
    return type(g) is Parabola and g._form is not None and g.length > 0


def parabola_points(pars, count, s, out, rows):
    """Into rows ``rows`` (m,) of ``out`` (., d) mm: the points of the parabolas ``pars``
    (each ``closed_parabola``) at ``count[i]`` arc lengths of ``s`` (m,) mm on each in turn,
    ``Parabola.points``' values bit for bit. The same Newton steps run on all, portable_math's log
    over all of them between two steps; each parabola stops where its own ``points`` would."""
    k = len(pars)
    first = np.zeros(k, np.int64)
    np.cumsum(count[:-1], out=first[1:])
    coef = np.array([g._coef for g in pars])
    length = np.array([g.length for g in pars])
    s_c, u, terms = _batch_start(s, first, count, length, np.array([g._s_tab for g in pars]),
                                 _PARABOLA_U, coef)
    tol = 1e-13 * np.maximum(length, 1.0)
    active = np.ones(k, bool)
    log = terms[2]
    for _ in range(8):
        pm.log_array(log, out=log)
        if not _batch_step(u, s_c, first, count, coef, tol, terms, active):
            break
    ends = np.array([(g.start, g.end, g._a_vec, g._b_vec) for g in pars])   # (k, 4, d)
    segment_rows(u, s, first, count, length, ends, out, rows)


@kernel
def _batch_start(s, first, count, length, s_tab, u_tab, coef):
    """``_newton_start`` of each parabola i (``length[i]`` mm, table ``s_tab[i]``, constants
    ``coef[i]``) on its ``count[i]`` arc lengths from ``s[first[i]]``. Returns (s, u, terms)
    for all."""
    m = len(s)
    s_out, u, terms = np.empty(m), np.empty(m), np.empty((3, m))
    for i in range(len(first)):
        lo, hi = first[i], first[i] + count[i]
        _newton_guess(s[lo:hi], length[i], s_tab[i], u_tab, s_out[lo:hi], u[lo:hi])
        _newton_terms(u[lo:hi], coef[i], terms[0, lo:hi], terms[1, lo:hi], terms[2, lo:hi])
    return s_out, u, terms


@kernel
def _batch_step(u, s, first, count, coef, tol, terms, active):
    """``_newton_step`` on each parabola still ``active``; one whose error before the step
    was at most ``tol[i]`` (mm) is done (``active[i]`` cleared), its log's arguments set to 1
    (the next log sees no stale value). Returns whether any is still active."""
    more = False
    for i in range(len(first)):
        lo, hi = first[i], first[i] + count[i]
        if active[i]:
            if _newton_step(u[lo:hi], s[lo:hi], coef[i], terms[0, lo:hi], terms[1, lo:hi],
                            terms[2, lo:hi]) <= tol[i]:
                active[i] = False
            else:
                more = True
        if not active[i]:
            terms[2, lo:hi] = 1.0
    return more


def _segment_rows_numpy(x, s, first, count, length, ends, out, rows):
    """``segment_rows`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    e = np.repeat(ends, count, axis=0)
    length = np.repeat(length, count)
    if ends.shape[1] == 4:
        p = e[:, 0] + (2.0 * x)[:, None] * e[:, 2] + (x * x)[:, None] * e[:, 3]
    else:
        p = e[:, 0] + (x / length)[:, None] * e[:, 2]
    p = np.where((s <= 0.0)[:, None], e[:, 0], p)
    out[rows] = np.where((s >= length)[:, None], e[:, 1], p)


@kernel(python=_segment_rows_numpy)
def segment_rows(x, s, first, count, length, ends, out, rows):
    """Into the rows ``rows`` (m,) of ``out`` (., d) mm: the points of segments i of
    ``length[i]`` (mm) at their ``count[i]`` arc lengths ``s`` (m,) mm from ``first[i]``,
    exactly start or end at or beyond an end, else a line's ``start + (s / length) delta``
    (``ends[i]``: start, end, delta; ``x`` = s) or a parabola's ``start + 2 u A + u^2 B``
    (``ends[i]``: start, end, A, B; ``x`` = u): ``Line.points`` and ``Parabola.points``."""
    d, quadratic = out.shape[1], ends.shape[1] == 4
    for i in range(len(first)):
        start, end, a = ends[i, 0], ends[i, 1], ends[i, 2]
        for t in range(first[i], first[i] + count[i]):
            r = rows[t]
            for j in range(d):
                if s[t] >= length[i]:
                    out[r, j] = end[j]
                elif s[t] <= 0.0:
                    out[r, j] = start[j]
                elif quadratic:
                    out[r, j] = start[j] + 2.0 * x[t] * a[j] + x[t] * x[t] * ends[i, 3, j]
                else:
                    out[r, j] = start[j] + (x[t] / length[i]) * a[j]


_PARABOLA_U = np.linspace(0.0, 1.0, 9)      # Newton's starting table (u), shared, read-only
_PARABOLA_U.flags.writeable = False


def _closed_form(a, b, c):
    """Constants of ``Parabola._arc_length``'s closed form (2a, b sqrt(c), 2 sqrt(a), the log's
    denominator b + 2 sqrt(a c), disc / (4 a^1.5)), or None where the closed form would
    cancel (a straight or nearly straight parabola: quadrature instead)."""
    if a <= 1e-24 * max(c, 1e-300):
        return None
    disc = 4.0 * a * c - b * b
    if a <= 1e-6 * c or disc <= 1e-14 * a * c:
        return None
    ra, rc = math.sqrt(a), math.sqrt(c)
    return 2.0 * a, b * rc, 2.0 * ra, b + 2.0 * ra * rc, disc / (4.0 * a * ra)


class Trimmed(Segment):
    """The part of ``seg`` from arc length ``s0`` to ``s1`` (mm), parametrised by its own arc
    length: what is left of a curve whose ends a corner blend has taken."""

    def __init__(self, seg, s0, s1):
        self.base = seg.base if isinstance(seg, Trimmed) else seg
        offset = seg.s0 if isinstance(seg, Trimmed) else 0.0
        self.s0, self.s1 = offset + float(s0), offset + float(s1)
        self.length = self.s1 - self.s0
        ends = self.base.points(np.array([self.s0, self.s1]))
        self.start, self.end = ends[0], ends[1]
        self.feed, self.line, self.rapid = seg.feed, seg.line, seg.rapid
        self.curvature = seg.curvature
        self.blend, self.merge, self.jerk = seg.blend, seg.merge, seg.jerk

    def points(self, s):
        s = np.asarray(s, float)
        out = self.base.points(self.s0 + np.clip(s, 0.0, self.length))
        return self._exact_ends(s, out)

    def tangent(self, s):
        return self.base.tangent(self.s0 + min(max(s, 0.0), self.length))
