"""A model of LinuxCNC's trajectory planner (G64 P Q: naive-CAM merge, circular blend arcs;
G61 exact stops), for cycle-time estimates.

    split = linuxcnc_estimate(lines, machine, tolerance=0.01)   # blocks.Split
    t_s = linuxcnc_cycle_time(lines, machine, tolerance=0.01)   # as G64 P0.01 (Q = P)

Written from the published algorithm of LinuxCNC's trajectory planner (2.8/2.9 series:
emccanon.cc linkable, tc.c tcFindBlendTolerance, blendmath.c blendParamKinematics and
blendComputeParameters, tcUpdateCircleAccRatio), not its code. Units: mm, s; _v mm/s, _a
mm/s^2, _d mm.

- Naive-CAM merge (G64 Q, Q = P when not given): consecutive G1 moves at one feed are chained
  while every chained point lies within Q of the straight move from the chain's start to the
  new end point (at most 101 points); the chain becomes one move to its last point.
- Every join of two lines gets a circular blend arc: half-angle theta, blend tolerance
  T = min(P, L1_nominal / 4, L2_nominal / 4), at most half of each move consumed, radius from
  T and the lengths, speed sqrt(a_n R) with a_n = sqrt(3)/2 a_max (a_max: the axis limits in
  the plane of the join), radius widened as far as the parabolic-equivalent rule allows.
  A move left shorter than 4 servo periods at the blend speed is consumed into the arc.
  Straight joins (within 1e-6 rad) pass without an arc; reversals stop.
- A corner tolerance of 0 (G61, G64 P0, or the default tolerance 0 where the program sets
  none, as cncinterp reads it) stops at every join that is not collinear: LinuxCNC's
  exact-path mode.
- G2/G3 arcs are one segment each (helices and several turns too): speed at most
  sqrt(a_n R) and the plane's axis limits, tangential acceleration a_max sqrt(1 - (v^2 / R /
  a_max)^2) (tcUpdateCircleAccRatio). A join with an arc is not blended: it is passed at the
  speed a line-line blend of the two tangents would allow there (an approximation of
  LinuxCNC's line-arc and arc-arc blends, which also move the path).
- The path comes to rest at dwells, M0/M1/M2 and spindle or coolant changes (the task waits
  for motion to end before it runs them).
- Lines accelerate at the axis-limited acceleration along them, blend arcs at a_max / 2
  (the tangential share); every segment's speed is at most its length over 1.02 servo
  periods; full look-ahead with trapezoids (as grbl.py).
Not modelled: splines (refused: Unsupported), the servo-cycle discretisation of the runtime
profile, the finite look-ahead depth, feed override headroom (max feed scale 1.0).
"""

from __future__ import annotations

import math

import numpy as np

from ...stream.segments import Arc, Line
from ...stream.items import Stop
from .blocks import (JOIN, REST, Split, Unsupported, at_nominal, axis_limited, look_ahead,
                     program_items, trapezoid_parts)

MAX_CHAIN = 101                  # emccanon: chained_points.size() > 100 ends a chain
TOLERANCE_RATIO = 0.25           # tcFindBlendTolerance
BLEND_DIST_FRACTION = 0.5
ACC_T = 0.5                      # BLEND_ACC_RATIO_TANGENTIAL
ACC_N = math.sqrt(1.0 - ACC_T**2)
ANGLE_EPS = 1e-6                 # TP_ANGLE_EPSILON (rad)
MIN_SEGMENT_CYCLES = 1.02
GAP_CYCLES = 4                   # [TRAJ] ARC_BLEND_GAP_CYCLES default


def _dist_to_segment(p, a, b):
    """Distances (k,) mm of points ``p`` (k, n) from the segment a-b (clamped projection)."""
    m = b - a
    t = np.clip((p - a) @ m / (m @ m), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * m), axis=1)


def merged_moves(items, tolerance):
    """Runs (between stops) of moves (start, end, speed mm/s or inf for G0, P mm, the Arc or
    None) after the naive-CAM merge; ``tolerance`` is P (and Q) unless a G64 P in the program
    sets it."""
    runs, run, chain, pos, key = [], [], [], None, None

    def flush():
        nonlocal chain, pos
        if chain:
            run.append((pos, chain[-1]) + key + (None,))
            pos = chain[-1]
        chain = []

    def linkable(end, new_key):
        return (chain and new_key == key and new_key[1] > 0 and len(chain) < MAX_CHAIN
                and np.any(end != pos)
                and bool(np.all(_dist_to_segment(np.array(chain), pos, end) <= new_key[1])))

    for item in items:
        if isinstance(item, Stop):
            flush()
            if run:
                runs.append(run)
            run = []
            continue
        if not isinstance(item, (Line, Arc)):
            raise Unsupported(item.line, f"{type(item).__name__} (the model plans lines and "
                                         "arcs only)")
        if item.length == 0.0:
            continue
        pos = item.start if pos is None else pos
        new_key = (np.inf if item.rapid else item.feed,
                   tolerance if item.blend is None else item.blend)
        if isinstance(item, Arc):
            flush()
            run.append((pos, item.end) + new_key + (item,))
            pos, key = item.end, new_key
            continue
        if not (not item.rapid and linkable(item.end, new_key)):
            flush()
        key = new_key
        chain.append(item.end)
        if item.rapid:
            flush()
    flush()
    if run:
        runs.append(run)
    return runs


def inscribed(binormal, bounds):
    """calculateInscribedDiameter: the limit (mm/s or mm/s^2) of the axis ``bounds`` box's
    central section in the plane of normal ``binormal`` (3,)."""
    b = np.zeros(3)
    b[: len(bounds)] = bounds
    ext = []
    for i in range(3):
        planar = -binormal[i] * binormal
        planar[i] += 1.0
        planar = np.abs(planar)
        planar[i] = max(planar[i], 1e-12)
        if b[i] != 0:
            ext.append(b[i] / np.linalg.norm(planar))
    return min(ext)


class Move:
    """One planner segment: a line (trimmed by its blends), a blend arc or a G2/G3 arc;
    ``u_in``/``u_out`` its tangents (3,) at the start and end (None for a blend)."""

    def __init__(self, length_d, cap_v, acc_a, u=None, nominal_d=0.0, tol_d=0.0, max_v=0.0,
                 u_out=None):
        self.length_d, self.cap_v, self.acc_a = length_d, cap_v, acc_a
        self.u, self.nominal_d, self.tol_d, self.max_v = u, nominal_d, tol_d, max_v
        self.u_out = u if u_out is None else u_out
        self.stop_before = False
        self.entry_v = math.inf          # a cap on the speed at its start (arc joins)
        self.blend = False
        self.is_arc = u_out is not None
        self.passed = False              # joined to the one before without a blend


def _padded(v):
    out = np.zeros(3)
    out[: len(v)] = v
    return out


def line_move(start, end, speed_v, tol_d, machine):
    """A line segment: axis-limited speed cap and acceleration along it."""
    d = _padded(np.asarray(end) - np.asarray(start))
    length_d = float(np.linalg.norm(d))
    u = d / length_d
    uu = u[None, : machine.n_axes]
    max_v = float(axis_limited(machine.rapid if speed_v == np.inf else machine.vmax, uu)[0])
    return Move(length_d, min(speed_v, max_v), float(axis_limited(machine.amax, uu)[0]),
                u, length_d, tol_d, max_v)


def arc_move(seg: Arc, speed_v, tol_d, machine):
    """A G2/G3 arc as one segment: speed within sqrt(a_n R) and the plane's limits, the
    tangential acceleration what the normal acceleration at that speed leaves."""
    normal = np.zeros(3)
    normal[3 - sum(seg.plane)] = 1.0
    a_max = inscribed(normal, machine.amax)
    r = seg.radius
    max_v = min(inscribed(normal, machine.vmax), math.sqrt(ACC_N * a_max * r))
    cap_v = min(speed_v, max_v)
    ratio = math.sqrt(max(1.0 - (cap_v**2 / r / a_max) ** 2, ACC_T**2))
    u_in, u_out = (_padded(seg.tangent(s)) for s in (0.0, seg.length))
    return Move(seg.length, cap_v, a_max * ratio, u_in, seg.length, tol_d, max_v, u_out)


def blend_arc(prev, nxt, machine):
    """blendParamKinematics + blendComputeParameters for two lines: (v_plan, R, d, phi,
    a_max), "tangent" or "stop"."""
    theta = math.acos(max(-1.0, min(1.0, -float(prev.u_out @ nxt.u)))) / 2.0
    if math.pi / 2 - theta < ANGLE_EPS:
        return "tangent"
    if theta < ANGLE_EPS:
        return "stop"
    phi = math.pi - 2.0 * theta
    binormal = np.cross(prev.u_out, nxt.u)
    binormal /= np.linalg.norm(binormal)
    t1 = prev.tol_d if prev.tol_d > 0 else prev.nominal_d * TOLERANCE_RATIO
    t2 = nxt.tol_d if nxt.tol_d > 0 else nxt.nominal_d * TOLERANCE_RATIO
    tol = min(t1, t2, prev.nominal_d * TOLERANCE_RATIO, nxt.nominal_d * TOLERANCE_RATIO)
    a_max = inscribed(binormal, machine.amax)
    a_n = a_max * ACC_N
    phi_eff = min(phi, math.pi * 0.49)
    v1 = min(prev.max_v, nxt.max_v / math.cos(phi_eff))
    v2 = min(nxt.max_v, prev.max_v / math.cos(phi_eff))
    v_alt = v1 * v2 * math.sin(phi) / np.linalg.norm(nxt.u * v2 - prev.u_out * v1)
    v_goal = min(max(prev.cap_v, nxt.cap_v), max(v_alt, inscribed(binormal, machine.vmax)))
    d_tol = math.cos(theta) * tol / (1.0 - math.sin(theta))
    d_geom = min(prev.length_d, prev.nominal_d * BLEND_DIST_FRACTION,
                 nxt.length_d * BLEND_DIST_FRACTION, d_tol)
    r_geom = math.tan(theta) * d_geom
    v_plan = min(math.sqrt(a_n * r_geom), v_goal)
    a_par = 0.5 * a_max
    t_blend = min(math.sqrt(2.0 * a_par * d_geom), v_plan) / a_par
    r_plan = max(v_plan**2 / a_n, min(t_blend * v_plan / phi, r_geom))
    if r_plan < 1e-12 or r_plan * phi < 1e-6:
        return "stop"
    return v_plan, r_plan, r_plan / math.tan(theta), phi, a_max


def plan_moves(run, machine):
    """The planner segments of one run: lines trimmed by blend arcs between them, arcs."""
    out = []
    for start, end, speed_v, tol_d, arc in run:
        nxt = (line_move(start, end, speed_v, tol_d, machine) if arc is None
               else arc_move(arc, speed_v, tol_d, machine))
        prev = out[-1] if out else None
        blend = blend_arc(prev, nxt, machine) if prev is not None else "tangent"
        if blend != "tangent" and (tol_d == 0.0 or prev.tol_d == 0.0):
            blend = "stop"                        # exact path (G61): collinear joins pass
        if blend == "stop":
            nxt.stop_before = True
        elif blend == "tangent":
            nxt.passed = prev is not None
        elif nxt.is_arc or prev.is_arc:
            nxt.entry_v = blend[0]                # a join with an arc: not blended
        else:
            _insert_blend(out, prev, nxt, blend, machine)
        out.append(nxt)
    return [m for m in out if m.length_d > 1e-12]


def _insert_blend(out, prev, nxt, blend, machine):
    """Trim ``prev`` and ``nxt`` (lines) by the blend arc and put the arc after ``prev``
    (or in its place, where too little of it is left)."""
    v_plan, r, d, phi, a_max = blend
    prev.length_d -= d
    nxt.length_d -= d
    arc = Move(r * phi, v_plan, a_max * ACC_T)
    arc.blend = True
    if prev.length_d / v_plan < GAP_CYCLES * machine.servo_period:
        arc.length_d += prev.length_d        # the rest of prev is consumed
        arc.stop_before = prev.stop_before
        out.pop()
    out.append(arc)


def run_split(run, machine, split):
    """Add one run's time (at rest at both ends) to ``split`` (blocks.Split)."""
    moves = plan_moves(run, machine)
    length_d = np.array([m.length_d for m in moves])
    acc_a = np.array([m.acc_a for m in moves])
    cap_v = np.minimum([m.cap_v for m in moves],
                       length_d / (machine.servo_period * MIN_SEGMENT_CYCLES))
    max_entry = np.zeros(len(moves))
    max_entry[1:] = np.minimum(cap_v[1:], cap_v[:-1]) ** 2
    max_entry = np.minimum(max_entry, np.array([m.entry_v for m in moves]) ** 2)
    max_entry[[m.stop_before for m in moves]] = 0.0
    max_entry[0] = 0.0
    entry = np.array(look_ahead(max_entry.tolist(), (2.0 * acc_a * length_d).tolist()))
    exit_v2 = np.append(entry[1:], 0.0)
    up, cruise, down, peak = trapezoid_parts(entry, exit_v2, cap_v, acc_a, length_d)
    kinds = np.full(len(moves), JOIN)
    kinds[0] = REST
    blend = np.array([m.blend for m in moves])
    split.blocks(up, cruise, down, kinds, np.append(kinds[1:], REST),
                 at_nominal(peak, cap_v) & ~blend)
    passed = [k for k, m in enumerate(moves) if m.passed and k > 0]
    if passed:
        split.jumps(np.array([moves[k - 1].u_out for k in passed])[:, : machine.n_axes],
                    np.array([moves[k].u for k in passed])[:, : machine.n_axes],
                    np.sqrt(entry[passed]), machine)


def linuxcnc_estimate(lines, machine, tolerance) -> Split:
    """The model's plan of a program: its time split (s) and the jumps at the joins it passes
    without a blend."""
    items = list(program_items(lines, machine, "LinuxCNC"))
    split = Split()
    split.rest(sum(i.hold for i in items if isinstance(i, Stop)))
    for run in merged_moves(items, tolerance):
        run_split(run, machine, split)
    return split


def linuxcnc_cycle_time(lines, machine, tolerance):
    """Cycle time (s) of a program under the model, dwells included."""
    return linuxcnc_estimate(lines, machine, tolerance).cycle_time
