"""The least time of motion through corners inside a tolerance band, no path imposed: an LP.

    from benchmarks.corner_oracle import band_problem, fastest
    prob = band_problem([[0, 0], [2.5, 0], [2.5, 2.5]], tol=0.1, vmax=[120, 120],
                        amax=[5000, 5000], feed=120.0)          # mm, mm/s, mm/s^2
    res = fastest(prob, steps=200)        # res.time_s, res.switches, res.solution
    corner_time(0.1, jmax=1e6)            # s, the thesis corner (0.0803336 at 200 steps)

The motion starts at rest at the first vertex and ends at rest at the last. Over ``steps``
steps of h = T / steps each axis's acceleration is piecewise constant (no jerk limit) or,
with ``jmax`` (mm/s^3), continuous and piecewise linear with a = 0 at both ends and
|a_{i+1} - a_i| <= jmax h, so the jerk is bounded everywhere. Positions and velocities are
the exact integrals, linear in the accelerations. For a fixed duration T and fixed switch
knots (one per inner vertex) every constraint is convex: the knots between two switches lie
in their leg's region, a switch knot also in the visit region of its vertex (the vertex within
the tolerance of the motion), the velocity inside the feed polytope. Circles, spheres and
cylinders are replaced by inscribed polygons or polyhedra, so every solution is achievable.

The jerk model ("ramp", the default) is piecewise-constant jerk: every LP solution is a motion
whose jerk, acceleration, velocity and band hold at every instant, so its time bounds the least
time from above, and falls to it as the steps grow (Ruckig's rest-to-rest optimum is met to
0.05 %). ``jerk_model="step"`` keeps the acceleration piecewise constant and bounds its change
per step by jmax h: acceleration steps of up to jmax h, which no jerk-limited drive follows, so
it undercuts the least time by O(h) (0.5 % at 200 steps), a check from below. jmax may be inf
on an axis (no jerk rows there; inf on every axis is the jerk-free LP).

Between knots the position is a parabola (a cubic with jerk): along a facet normal n it rises
above the higher of its two knots by at most h^2/8 max(0, -n.a) over the step, so each facet at
a knot also gets the rows n.p_j - h^2/8 n.a_m <= g for the accelerations m of the steps next to
it; the first and last steps, from and to rest, are monotone and need none. The band then holds
at every instant, not only at the knots (``exact_between=False`` checks knots only). Per-axis
velocity and the feed are linear between knots without jerk; with jerk they are tightened by
jmax h^2 / 8.

``margin(T, switches)`` is an LP: the least factor mu on the acceleration (and jerk) limits
that makes T feasible. If mu > 1, stretching time by sqrt(mu) gives a feasible motion, so the
least time is bracketed and found by a safeguarded secant on log mu against log T; the switch
knots are searched by a walk and golden section on mu at the current time. Facets enter the LP
lazily: only those a solution violates are added, until none is (constraint generation), so
fine polygons cost little.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import coo_matrix

try:                                         # run from benchmarks/ or with it on sys.path
    from corner_check import check, integrate  # noqa: F401 (the oracle's API: check(prob, sol))
    from corner_geometry import Polytope, ball, box, capsule, hull, side_mask, sphere_points
except ImportError:                          # imported as benchmarks.corner_oracle
    from benchmarks.corner_check import check, integrate  # noqa: F401
    from benchmarks.corner_geometry import Polytope, ball, box, capsule, hull, side_mask, \
        sphere_points

COARSEST = 60           # steps: fastest() starts from a solution at half the steps down to this
RETRIES = (("highs", {}), ("highs-ds", {"presolve": False}), ("highs-ipm", {}))
MU_NOISE = 1e-7         # relative: a knot moves only if it lowers mu by more than the bisection's
ADD_TOL = 1e-10          # mm (mm/s for speed rows): a violation above this adds the facet


@dataclass
class Problem:
    """Rest at points[0] to rest at points[-1] ((m + 1, d) mm), through regions."""

    points: np.ndarray
    vmax: np.ndarray                     # (d,) mm/s
    amax: np.ndarray                     # (d,) mm/s^2
    legs: list                           # m Polytopes (mm), one per leg
    visits: list                         # m - 1 Polytopes or None, one per inner vertex
    speed: Polytope | None = None        # feed polytope (mm/s)
    jmax: np.ndarray | None = None       # (d,) mm/s^3
    seeds: list = field(default_factory=list)   # per leg: facet mask active from the start
    tol: float | None = None             # mm, the band's tolerance (None: regions only)
    feed: float | None = None            # mm/s, the feed the speed polytope is inscribed in

    @property
    def dim(self):
        return self.points.shape[1]


def band_problem(points, tol, vmax, amax, feed=None, jmax=None, sides=128,
                 visit=True) -> Problem:
    """G64 P both ways: every point within ``tol`` (mm) of the polyline ``points`` (leg by leg)
    and each inner vertex within ``tol`` of the motion; path speed within ``feed`` (mm/s)."""
    pts = np.asarray(points, float)
    legs, seeds = [], []
    for p, q in zip(pts[:-1], pts[1:]):
        legs.append(capsule(p, q, tol, sides))
        seeds.append(side_mask(legs[-1], q - p))
    visits = [ball(b, tol, sides, b - a) if visit else None for a, b in zip(pts[:-2], pts[1:-1])]
    d = pts.shape[1]
    if jmax is not None:                     # a scalar for every axis; inf: no jerk limit
        jmax = np.broadcast_to(np.asarray(jmax, float), (d,)).copy()
        jmax = None if np.all(np.isinf(jmax)) else jmax
    speed = hull(sphere_points(np.zeros(d), feed, sides, np.eye(d)[0])) if feed else None
    return Problem(pts, np.asarray(vmax, float), np.asarray(amax, float), legs, visits, speed,
                   jmax, seeds, tol, feed)


def square_problem(leg, tol, amax, vmax) -> Problem:
    """Issue 22's closed-form check: X then Y by ``leg`` mm, the point inside the corner's
    square (0 <= y <= tol on the first leg, leg - tol <= x <= leg on the second), no visit,
    no feed. Its least time is (4 sqrt(a L) - 2 sqrt(2 a tol)) / a while sqrt(a L) <= vmax."""
    pts = np.array([[0.0, 0.0], [leg, 0.0], [leg, leg]])
    legs = [box([0.0, 0.0], [leg, tol]), box([leg - tol, 0.0], [leg, leg])]
    lim = np.full(2, float(amax))
    return Problem(pts, np.full(2, float(vmax)), lim, legs, [None],
                   seeds=[np.ones(4, bool), np.ones(4, bool)])


def square_time(leg, tol, amax):
    """The closed form of ``square_problem`` (s)."""
    return (4 * math.sqrt(amax * leg) - 2 * math.sqrt(2 * amax * tol)) / amax


@dataclass
class Solution:
    """One LP's motion: duration (s), knots' positions p (d, N+1) mm, velocities v (d, N+1)
    mm/s, accelerations a (d, N) piecewise constant or (d, N+1) at the knots with jerk, mm/s^2,
    and the acceleration factor mu it needed."""

    time_s: float
    switches: tuple
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    mu: float
    ramp: bool

    @property
    def steps(self):
        return self.p.shape[1] - 1

    def sample(self, per_step=8):
        """Times (n,) s and positions, velocities, accelerations (d, n) inside every step."""
        n, h = self.steps, self.time_s / self.steps
        tau = np.arange(per_step) / per_step * h
        p0, v0 = self.p[:, :-1, None], self.v[:, :-1, None]
        a0 = self.a[:, :n, None]
        jerk = (self.a[:, 1:, None] - a0) / h if self.ramp else 0.0 * a0
        p = p0 + v0 * tau + a0 * tau**2 / 2 + jerk * tau**3 / 6
        v = v0 + a0 * tau + jerk * tau**2 / 2
        a = a0 + jerk * tau
        t = (np.arange(n)[:, None] * h + tau).ravel()
        flat = [np.concatenate([x.reshape(x.shape[0], -1), y[:, -1:]], axis=1)
                for x, y in ((p, self.p), (v, self.v), (a, self.a))]
        return np.append(t, self.time_s), flat[0], flat[1], flat[2]


@dataclass
class Result:
    """The least time found (s), its switch knots, its motion and how many LPs it took."""

    time_s: float
    switches: tuple
    solution: Solution
    lps: int


class Solver:
    """The LPs of one problem at ``steps`` steps; keeps the facets found active (lazily added)
    across durations and switch knots. ``exact_between=False`` constrains the knots only.
    With jmax, ``jerk_model`` "ramp" makes the acceleration continuous and piecewise linear
    (the jerk bounded everywhere), "step" keeps it piecewise constant with
    |a_i - a_(i-1)| <= jmax h and a = 0 outside the motion (issue 21 read literally; it
    undercuts the continuous optimum by O(h))."""

    def __init__(self, problem: Problem, steps: int, exact_between: bool = True,
                 jerk_model: str = "ramp"):
        self.prob, self.n = problem, int(steps)
        self.exact_between = exact_between
        self.ramp = problem.jmax is not None and jerk_model == "ramp"
        self.stepped_jerk = problem.jmax is not None and jerk_model == "step"
        self.polys = list(problem.legs) + [v for v in problem.visits if v is not None]
        self.active = []
        for i, poly in enumerate(self.polys):
            seed = problem.seeds[i] if i < len(problem.seeds) else np.ones(len(poly.offsets), bool)
            self.active.append(np.repeat(seed[:, None], self.n + 1, axis=1))
        if problem.speed is not None:
            self.speed_active = np.zeros((len(problem.speed.offsets), self.n + 1), bool)
        self.lps = 0

    # -- layout: p (d, N+1) mm, w = v / vmax (d, N+1), u = a / amax (d, na), then mu
    def _cols(self):
        d, n = self.prob.dim, self.n
        na = n + 1 if self.ramp else n
        p = np.arange(d * (n + 1)).reshape(d, n + 1)
        w = p + d * (n + 1)
        u = 2 * d * (n + 1) + np.arange(d * na).reshape(d, na)
        return p, w, u, 2 * d * (n + 1) + d * na

    def assignment(self, switches):
        """(polytope index, knots, steps) triples: each leg's knots from switch to switch
        (inclusive) and the steps between them; each visit's switch knot (no steps: the knot
        itself is the point of the motion near the vertex)."""
        edges = [0, *switches, self.n]
        out = [(leg, np.arange(edges[leg], edges[leg + 1] + 1), (edges[leg], edges[leg + 1]))
               for leg in range(len(self.prob.legs))]
        vi = len(self.prob.legs)
        for k, visit in zip(switches, self.prob.visits):
            if visit is not None:
                out.append((vi, np.array([k]), None))
                vi += 1
        return out

    def row_terms(self, knots, steps):
        """(knots, acceleration indices or None) of the rows a facet at ``knots`` makes: the knot
        itself, and n.p_j - h^2/8 n.a_m <= g for each step next to the knot inside ``steps``
        (first, end) and its accelerations m, which bounds the parabola (cubic) between knots:
        it rises above the higher end by at most h^2/8 max(0, -n.a) over the step. The first
        and last steps start (end) at rest, so n.p is monotone there and the knots suffice."""
        out = [(knots, None)]
        if steps is None or not self.exact_between:
            return out
        first, end = max(steps[0], 1), min(steps[1], self.n - 1)
        before, after = (knots - 1 >= first) & (knots - 1 < end), (knots >= first) & (knots < end)
        offsets = ((-1, before), (0, before | after), (1, after)) if self.ramp else \
            ((-1, before), (0, after))
        for off, ok in offsets:
            if ok.any():
                out.append((knots[ok], knots[ok] + off))
        return out

    def _dynamics(self, h):
        """Equality rows: the exact integration of each step (scaled units)."""
        pr = self.prob
        p, w, u, _ = self._cols()
        rows, cols, vals = [], [], []
        r = 0
        i = np.arange(self.n)
        for d in range(pr.dim):
            ka, kv = h * pr.amax[d] / pr.vmax[d], h * pr.vmax[d]
            q = h * h * pr.amax[d]
            if self.ramp:
                vel = [(w[d, i + 1], 1.0), (w[d, i], -1.0), (u[d, i], -ka / 2), (u[d, i + 1], -ka / 2)]
                pos = [(p[d, i + 1], 1.0), (p[d, i], -1.0), (w[d, i], -kv), (u[d, i], -q / 3),
                       (u[d, i + 1], -q / 6)]
            else:
                vel = [(w[d, i + 1], 1.0), (w[d, i], -1.0), (u[d, i], -ka)]
                pos = [(p[d, i + 1], 1.0), (p[d, i], -1.0), (w[d, i], -kv), (u[d, i], -q / 2)]
            for terms in (vel, pos):
                for c, v in terms:
                    rows.append(r + i)
                    cols.append(c)
                    vals.append(np.full(self.n, v))
                r += self.n
        return _matrix(rows, cols, vals, r, self._cols()[3] + 1), np.zeros(r)

    def _limits(self, h):
        """Inequality rows: |u| <= mu and, with jerk, |u_{i+1} - u_i| <= mu jmax h / amax."""
        pr = self.prob
        _, _, u, mu = self._cols()
        rows, cols, vals, r = [], [], [], 0
        for d in range(pr.dim):
            na = u.shape[1]
            for sign in (1.0, -1.0):
                rows += [r + np.arange(na)] * 2
                cols += [u[d], np.full(na, mu)]
                vals += [np.full(na, sign), np.full(na, -1.0)]
                r += na
            if pr.jmax is None or not np.isfinite(pr.jmax[d]):
                continue                       # no jerk limit on this axis: no jerk rows
            if self.ramp:
                kj, i = pr.jmax[d] * h / pr.amax[d], np.arange(self.n)
                for sign in (1.0, -1.0):
                    rows += [r + i] * 3
                    cols += [u[d, i + 1], u[d, i], np.full(self.n, mu)]
                    vals += [np.full(self.n, sign), np.full(self.n, -sign), np.full(self.n, -kj)]
                    r += self.n
            elif self.stepped_jerk:
                rows, cols, vals, r = self._stepped_jerk(d, h, u, mu, (rows, cols, vals, r))
        return rows, cols, vals, r

    def _stepped_jerk(self, d, h, u, mu, acc):
        """|u_i - u_{i-1}| <= mu jmax h / amax with u = 0 before the start and after the end
        (piecewise-constant acceleration, the jerk of issue 21 read literally)."""
        rows, cols, vals, r = acc
        kj, n = self.prob.jmax[d] * h / self.prob.amax[d], self.n
        i = np.arange(1, n)
        for sign in (1.0, -1.0):
            rows += [r + i - 1] * 3 + [np.array([r + n - 1, r + n - 1]), np.array([r + n] * 2)]
            cols += [u[d, i], u[d, i - 1], np.full(n - 1, mu), np.array([u[d, 0], mu]),
                     np.array([u[d, n - 1], mu])]
            vals += [np.full(n - 1, sign), np.full(n - 1, -sign), np.full(n - 1, -kj),
                     np.array([sign, -kj]), np.array([sign, -kj])]
            r += n + 1
        return rows, cols, vals, r

    def _facets(self, h, switches, r0):
        """Inequality rows of the active region and speed facets, and their right sides."""
        pr = self.prob
        p, w, u, _ = self._cols()
        rows, cols, vals, rhs, r = [], [], [], [], r0
        h8 = h * h / 8
        for idx, knots, steps in self.assignment(switches):
            poly, act = self.polys[idx], self.active[idx]
            for f in range(len(poly.offsets)):
                ks = knots[act[f, knots]]
                if ks.size == 0:
                    continue
                for kk, mm in self.row_terms(ks, steps):
                    m = kk.size
                    for d in range(pr.dim):
                        rows.append(r + np.arange(m))
                        cols.append(p[d, kk])
                        vals.append(np.full(m, poly.normals[f, d]))
                        if mm is not None:
                            rows.append(r + np.arange(m))
                            cols.append(u[d, mm])
                            vals.append(np.full(m, -h8 * poly.normals[f, d] * pr.amax[d]))
                    rhs.append(np.full(m, poly.offsets[f]))
                    r += m
        if pr.speed is not None:
            sp = pr.speed
            tight = self._speed_shrink(h)
            for f in np.flatnonzero(self.speed_active.any(axis=1)):
                ks = np.flatnonzero(self.speed_active[f])
                m = ks.size
                for d in range(pr.dim):
                    rows.append(r + np.arange(m))
                    cols.append(w[d, ks])
                    vals.append(np.full(m, sp.normals[f, d] * pr.vmax[d]))
                rhs.append(np.full(m, sp.offsets[f] - tight[f]))
                r += m
        return rows, cols, vals, rhs, r

    def _speed_shrink(self, h):
        sp = self.prob.speed
        if not (self.ramp and self.exact_between):
            return np.zeros(len(sp.offsets))
        return h * h / 8 * (np.abs(sp.normals) @ self._jerk_bound(h))

    def _jerk_bound(self, h):
        """Each axis's largest jerk (mm/s^3) in the ramp model: jmax, or where that is inf
        (or larger) 2 amax / h, the most a step's acceleration can change."""
        return np.minimum(self.prob.jmax, 2.0 * self.prob.amax / h)

    def _bounds(self, h):
        pr = self.prob
        p, w, u, mu = self._cols()
        b = np.full((mu + 1, 2), [-np.inf, np.inf])
        b[p[:, 0]] = np.column_stack([pr.points[0]] * 2)
        b[p[:, -1]] = np.column_stack([pr.points[-1]] * 2)
        vtight = h * h / 8 * self._jerk_bound(h) / pr.vmax if self.ramp and self.exact_between else 0.0
        lim = np.broadcast_to(1.0 - np.asarray(vtight), (pr.dim,))
        b[w, 0], b[w, 1] = -lim[:, None], lim[:, None]
        b[w[:, [0, -1]]] = 0.0
        if self.ramp:
            b[u[:, [0, -1]]] = 0.0
        b[mu] = [0.0, np.inf]
        return b

    def _solve_once(self, T, switches):
        h = T / self.n
        a_eq, b_eq = self._dynamics(h)
        rows, cols, vals, r = self._limits(h)
        frows, fcols, fvals, rhs, r = self._facets(h, switches, r)
        a_ub = _matrix(rows + frows, cols + fcols, vals + fvals, r, a_eq.shape[1])
        b_ub = np.concatenate([np.zeros(r - sum(map(len, rhs)))] + rhs)
        c = np.zeros(a_eq.shape[1])
        c[-1] = 1.0
        for method, options in RETRIES:           # HiGHS now and then ends without a status
            self.lps += 1
            res = linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq,
                          bounds=self._bounds(h), method=method, options=options)
            if res.status in (0, 2):
                break
        if res.status == 2:
            return None
        if res.status != 0:
            raise RuntimeError(f"HiGHS: {res.message} (T={T}, switches={switches})")
        return self._solution(res.x, T, switches)

    def _solution(self, x, T, switches):
        pr = self.prob
        p, w, u, mu = self._cols()
        return Solution(T, tuple(switches), x[p], x[w] * pr.vmax[:, None],
                        x[u] * pr.amax[:, None], float(x[mu]), self.ramp)

    def _add_violated(self, sol, switches):
        """Activate every facet the solution violates; True if any was added."""
        h, added = sol.time_s / self.n, False
        for idx, knots, steps in self.assignment(switches):
            poly = self.polys[idx]
            q = poly.normals @ sol.p
            dev = h * h / 8 * (poly.normals @ sol.a)
            worst = np.full((len(poly.offsets), self.n + 1), -np.inf)
            for kk, mm in self.row_terms(knots, steps):
                lhs = q[:, kk] if mm is None else q[:, kk] - dev[:, mm]
                worst[:, kk] = np.maximum(worst[:, kk], lhs)
            bad = (worst > poly.offsets[:, None] + ADD_TOL) & ~self.active[idx]
            if bad.any():
                self.active[idx] |= bad
                added = True
        if self.prob.speed is not None:
            sp = self.prob.speed
            lhs = sp.normals @ sol.v + self._speed_shrink(h)[:, None]
            bad = (lhs > sp.offsets[:, None] + ADD_TOL) & ~self.speed_active
            bad[:, [0, -1]] = False
            if bad.any():
                self.speed_active |= bad
                added = True
        return added

    def margin(self, T, switches):
        """The least acceleration factor mu that makes duration ``T`` (s) feasible with these
        switch knots, and its solution; (inf, None) if no mu does (the velocity limits)."""
        while True:
            sol = self._solve_once(T, switches)
            if sol is None:
                return math.inf, None
            if not self._add_violated(sol, switches):
                return sol.mu, sol

    def least_time(self, switches, guess, rtol=1e-8):
        """The least duration (s) feasible with these switch knots, and its solution: a
        bracket [lo, hi] (mu(lo) > 1 >= mu(hi)) closed by ``_next_time``."""
        lo, hi, seen, widths = None, None, [], [math.inf] * 3
        T = guess
        for _ in range(100):
            mu, sol = self.margin(T, switches)
            if mu > 1.0:
                lo = T
            else:
                hi = (T, sol)
            if mu < math.inf:
                seen.append((math.log(T), math.log(max(mu, 1e-300))))
            if lo is not None and hi is not None:
                if hi[0] - lo <= rtol * hi[0]:
                    return hi[0], hi[1]
                widths.append(hi[0] - lo)
            T = _next_time(T, mu, lo, None if hi is None else hi[0], seen, rtol,
                           stalled=widths[-1] > 0.5 * widths[-3])
        raise RuntimeError(f"no convergence in least_time (switches {switches})")


def _next_time(T, mu, lo, hi, seen, rtol, stalled):
    """The next duration to try (s) after mu(T): where log mu, linear in log T through the
    last two points, is 0; from the first point the time stretch T sqrt(mu) (exact where
    only the acceleration limits bind, and feasible from mu > 1). Nudged by rtol / 4 past the
    root so the bracket closes; the bracket's geometric middle where the step leaves it,
    stalls or has no mu."""
    if mu == math.inf:
        return 2.0 * T if hi is None else math.sqrt(T * hi)
    slope = -2.0
    if len(seen) > 1 and abs(seen[-1][0] - seen[-2][0]) > 1e-15:
        slope = (seen[-1][1] - seen[-2][1]) / (seen[-1][0] - seen[-2][0])
        slope = min(slope, -0.5)
    x = T * math.exp(-math.log(mu) / slope) * (1 + rtol / 4 if mu > 1.0 else 1 - rtol / 4)
    if lo is not None and hi is not None and (stalled or not lo < x < hi):
        x = math.sqrt(lo * hi)
    return x


def _matrix(rows, cols, vals, nrows, ncols):
    if not rows:
        return coo_matrix((nrows, ncols)).tocsr()
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nrows, ncols)).tocsr()


def leg_time(length, direction, vmax, amax, feed=None, jmax=None):
    """Rest-to-rest time (s) of one straight move of ``length`` mm along ``direction``: the
    trapezoid at the tightest axis's limits (plus 2 a / j with jerk), a first guess."""
    u = np.abs(np.asarray(direction, float)) / np.linalg.norm(direction)
    nz = u > 1e-12
    a = np.min(amax[nz] / u[nz])
    v = np.min(vmax[nz] / u[nz])
    v = min(v, feed) if feed else v
    t = 2 * math.sqrt(length / a) if length * a <= v * v else length / v + v / a
    return t + (2 * a / np.min(jmax[nz] / u[nz]) if jmax is not None else 0.0)


def first_guess(problem):
    """Exact-stop durations of the legs (s) from ``leg_time``."""
    pts, sp = problem.points, problem.speed
    feed = None if sp is None else float(np.max(sp.offsets))
    return [leg_time(np.linalg.norm(q - p), q - p, problem.vmax, problem.amax, feed,
                     problem.jmax) for p, q in zip(pts[:-1], pts[1:])]


def _walk(solver, T, switches, j, cache):
    """The switch knot j minimising mu at duration T (the others fixed): steps of doubling
    length downhill, then golden section. Assumes mu unimodal in the knot."""
    lo_k = switches[j - 1] + 1 if j > 0 else 1
    hi_k = switches[j + 1] - 1 if j + 1 < len(switches) else solver.n - 1

    def mu(k):
        key = (T, *switches[:j], k, *switches[j + 1:])
        if key not in cache:
            cache[key] = solver.margin(T, list(key[1:]))[0]
        return cache[key]

    k = switches[j]
    down = [s for s in (1, -1) if lo_k <= k + s <= hi_k and mu(k + s) < mu(k) * (1 - MU_NOISE)]
    if not down:
        return k
    s, last, before = down[0], k + down[0], k        # knots k + s, k + 2s, k + 4s, ...
    while lo_k <= k + 2 * (last - k) <= hi_k and mu(k + 2 * (last - k)) < mu(last):
        before, last = last, k + 2 * (last - k)
    a, b = before, min(max(k + 2 * (last - k), lo_k), hi_k)
    lo, hi = sorted((a, b))
    while hi - lo > 2:
        m1, m2 = lo + (hi - lo) // 3, hi - (hi - lo) // 3
        if mu(m1) <= mu(m2):
            hi = m2
        else:
            lo = m1
    return min(range(lo, hi + 1), key=mu)


def fastest(problem: Problem, steps: int = 200, switches=None, exact_between=True,
            rtol=1e-8, solver=None, guess=None, jerk_model="ramp") -> Result:
    """The least time (s) over durations and switch knots: coordinate descent on the knots
    (each by ``_walk`` on mu at the current least time) until no knot moves. ``switches``:
    the initial knots (default in proportion to the legs' exact-stop times)."""
    solver = solver or Solver(problem, steps, exact_between, jerk_model)
    legs = first_guess(problem)
    if switches is None and guess is None and steps >= 2 * COARSEST:
        rough = fastest(problem, steps // 2, None, exact_between, rtol, None, None, jerk_model)
        switches = [min(max(2 * k, 1), steps - 1) for k in rough.switches]
        guess = rough.time_s
    if switches is None:
        frac = np.cumsum(legs)[:-1] / sum(legs)
        switches = [int(round(f * steps)) for f in frac]
    switches = list(switches)
    T, sol = solver.least_time(switches, guess or sum(legs), rtol)
    cache = {(T, *switches): sol.mu}
    for _ in range(50):
        moved = False
        for j in range(len(switches)):
            k = _walk(solver, T, switches, j, cache)
            if k != switches[j]:
                switches[j], moved = k, True
                T, sol = solver.least_time(switches, T, rtol)
                cache[(T, *switches)] = sol.mu
        if not moved:
            return Result(T, tuple(switches), sol, solver.lps)
    raise RuntimeError("switch search did not settle")


#: The thesis corner of issues 21 and 22: 2.5 mm along X, then 2.5 mm along Y (mm).
THESIS_CORNER = ((0.0, 0.0), (2.5, 0.0), (2.5, 2.5))
#: Table 5.1's limits at F7200: per axis vmax (mm/s) and amax (mm/s^2), the feed (mm/s).
THESIS_LIMITS = dict(vmax=(120.0, 120.0), amax=(5000.0, 5000.0), feed=120.0)


def corner_time(tol, jmax=None, points=THESIS_CORNER, vmax=THESIS_LIMITS["vmax"],
                amax=THESIS_LIMITS["amax"], feed=THESIS_LIMITS["feed"], steps=200, sides=128,
                jerk_model="ramp") -> float:
    """The least time (s) from rest at points[0] (mm) past each inner vertex to rest at
    points[-1], every point within ``tol`` (mm) of the polyline and each vertex within ``tol``
    of the motion, per-axis ``vmax`` (mm/s), ``amax`` (mm/s^2) and ``jmax`` (mm/s^3, one for
    every axis or per axis; None or inf: no jerk limit), path speed within ``feed`` (mm/s,
    None: free); the thesis corner by default. With jmax the "ramp" model is conservative: its
    motion is a continuous jerk-limited one, so the time is an upper bound that falls to the
    least time as ``steps`` grows ("step" undercuts it by O(T / steps))."""
    prob = band_problem(points, tol, vmax, amax, feed, jmax, sides)
    return fastest(prob, steps, jerk_model=jerk_model).time_s


def run_timed(parts, args) -> None:
    """Run each ``part(args)`` of ``parts`` ((wanted, part) pairs) whose ``wanted`` is true,
    then print the seconds they took together (the benchmarks' main)."""
    t0 = time.perf_counter()
    for wanted, part in parts:
        if wanted:
            part(args)
    print(f"\n{time.perf_counter() - t0:.0f} s")
