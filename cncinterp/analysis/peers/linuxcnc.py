"""A model of LinuxCNC's trajectory planner (G64 P Q: naive-CAM merge, circular blend arcs;
G61 exact path), for cycle-time estimates.

    split = linuxcnc_estimate(lines, machine, tolerance=0.01)   # blocks.Split
    t_s = linuxcnc_cycle_time(lines, machine, tolerance=0.01)   # as G64 P0.01 (Q = P)

Written from the published algorithm of LinuxCNC's trajectory planner (2.9/2.10 series:
emccanon.cc linkable; tp.c tpSetupTangent, tpChooseBestBlend, tpRunOptimization,
tpActivateSegment; tc.c tcFindBlendTolerance, tcGetAccelScale, tcUpdateCircleAccRatio;
blendmath.c blendComputeParameters, pmCircleActualMaxVel), not its code, with its default
[TRAJ] settings (ARC_BLEND_KINK_RATIO 0.1, ARC_BLEND_RAMP_FREQ 100 Hz, ARC_BLEND_GAP_CYCLES 4)
and max feed scale 1.0. Units: mm, s; _v mm/s, _a mm/s^2, _d mm.

- Naive-CAM merge (G64 Q, Q = P when not given): consecutive G1 moves at one feed are chained
  while every chained point lies within Q of the straight move from the chain's start to the
  new end point (at most 101 points); the chain becomes one move to its last point.
- Every join is first tested for tangency (tpSetupTangent): the axis acceleration of turning
  at full speed within one servo period, over the axis limits (doubled next to a G2/G3 arc),
  is its "kink" share. Below ARC_BLEND_KINK_RATIO the join is passed as tangent and both
  moves lose that share of their acceleration. Otherwise both moves are marked with the full
  ratio, which only a blend (G64) takes back: in exact-path mode (G61, or tolerance 0 as
  cncinterp reads G64 P0) the path stops there and the two moves accelerate at 0.9 a_max.
  Reversals (within 2 degrees) and changes between G0 and G1 stop without that mark.
- In G64 a join of two lines gets a circular blend arc: half-angle theta, blend tolerance
  T = min(P, L1_nominal / 4, L2_nominal / 4), at most half of each move consumed, radius from
  T and the lengths, speed sqrt(a_n R) with a_n = sqrt(3)/2 a_max (a_max: the axis limits in
  the plane of the join), radius widened as far as the parabolic-equivalent rule allows.
  A move left shorter than 4 servo periods at the blend speed is consumed into the arc. A
  join with a G2/G3 arc is passed at the speed a line-line blend of the two tangents would
  allow there (an approximation of LinuxCNC's line-arc and arc-arc blends).
- G2/G3 arcs are one segment each: the share of the normal acceleration is set by the arc's
  maximum speed (the plane's axis limit, not the feed): a_n = v_max^2 / R against
  sqrt(3)/2 a_max; beyond it the speed is cut to sqrt(sqrt(3)/2 a_max R) and the tangential
  share is 1/2, else it is sqrt(1 - (a_n / a_max)^2). An arc that ends a run in G64 still has
  its parabolic terminal condition when LinuxCNC finalises it, so that share is computed
  with a_max / 2 (tcUpdateCircleAccRatio).
- Look-ahead over the run, except that the last move of a run (which LinuxCNC has not
  finalised when it last looks ahead) is entered at most at sqrt(a_t L), a_t its tangential
  acceleration (halved in G64, where its terminal condition is parabolic).
- A move followed by a tangent join whose time 2 L / (v_entry + v_planned_exit) is under
  1 / ARC_BLEND_RAMP_FREQ (10 ms) is run as a ramp: constant acceleration from its entry to
  its exit speed (no peak), as LinuxCNC's tpActivateSegment chooses (not for G0).
- The path comes to rest at dwells, M0/M1/M2 and spindle or coolant changes (the task waits
  for motion to end before it runs them).
- Lines accelerate at the axis-limited acceleration along them, blend arcs at a_max / 2
  (the tangential share); every segment's speed is at most its length over 1.02 servo
  periods.
Not modelled: splines (refused: Unsupported), parabolic blends (LinuxCNC takes them only where
a blend arc fails or is slower), the servo-cycle discretisation of the runtime profile (well
under 0.1 % on the reference programs), the finite look-ahead depth (50 segments), feed
override headroom.
"""

from __future__ import annotations

import math

import numpy as np

from ...stream.items import Stop
from ...stream.segments import Arc, Line
from .blocks import (JOIN, REST, Split, Unsupported, at_nominal, axis_limited, backward_pass,
                     forward_pass, program_items, trapezoid_parts)

MAX_CHAIN = 101                  # emccanon: chained_points.size() > 100 ends a chain
TOLERANCE_RATIO = 0.25           # tcFindBlendTolerance
BLEND_DIST_FRACTION = 0.5
ACC_T = 0.5                      # BLEND_ACC_RATIO_TANGENTIAL
ACC_N = math.sqrt(1.0 - ACC_T**2)
ANGLE_EPS = 1e-6                 # TP_ANGLE_EPSILON (rad)
MIN_SEGMENT_CYCLES = 1.02
GAP_CYCLES = 4                   # [TRAJ] ARC_BLEND_GAP_CYCLES default
KINK_RATIO = 0.1                 # [TRAJ] ARC_BLEND_KINK_RATIO default
RAMP_FREQ = 100.0                # [TRAJ] ARC_BLEND_RAMP_FREQ default (Hz)
SHARP_CORNER = math.radians(2.0)  # tpSetupTangent: a reversal within this stops
PARABOLIC_SHARE = 0.5            # tcGetAccelScale under a parabolic terminal condition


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
    ``u_in``/``u_out`` its tangents (3,) at the start and end (None for a blend).
    ``acc_a`` is the acceleration along it before the kink marks (``kink``, a factor)."""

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
        self.rapid = False
        self.kink = 1.0                  # acceleration factor left by tangency checks
        self.circle = None               # G2/G3: (radius mm, plane a_max, plane v_max, feed)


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
    move = Move(length_d, min(speed_v, max_v), float(axis_limited(machine.amax, uu)[0]),
                u, length_d, tol_d, max_v)
    move.rapid = speed_v == np.inf
    return move


def circle_limits(radius_d, max_v, a_max):
    """pmCircleActualMaxVel: (speed cap mm/s, tangential share of ``a_max``) of an arc whose
    maximum speed is ``max_v``: the normal acceleration at that speed against sqrt(3)/2 of
    ``a_max`` (mm/s^2)."""
    a_n = max_v**2 / radius_d
    if a_n > ACC_N * a_max:
        return math.sqrt(ACC_N * a_max * radius_d), ACC_T
    return max_v, math.sqrt(1.0 - (a_n / a_max) ** 2)


def set_circle(move, scale):
    """Speed cap and tangential acceleration of a G2/G3 ``move``, its share computed with the
    acceleration scaled by ``scale`` (the kink mark, halved when finalised as parabolic)."""
    radius_d, a_max, max_v, speed_v = move.circle
    move.max_v, ratio = circle_limits(radius_d, max_v, a_max * scale)
    move.cap_v = min(speed_v, move.max_v)
    move.acc_a = a_max * ratio


def arc_move(seg: Arc, speed_v, tol_d, machine):
    """A G2/G3 arc as one segment (``set_circle`` gives its limits)."""
    normal = np.zeros(3)
    normal[3 - sum(seg.plane)] = 1.0
    u_in, u_out = (_padded(seg.tangent(s)) for s in (0.0, seg.length))
    move = Move(seg.length, 0.0, 0.0, u_in, seg.length, tol_d, 0.0, u_out)
    move.circle = (seg.radius, inscribed(normal, machine.amax), inscribed(normal, machine.vmax),
                   speed_v)
    set_circle(move, 1.0)
    return move


def kink_share(prev, nxt, machine):
    """tpSetupTangent: the largest axis share of the acceleration needed to turn from
    ``prev`` to ``nxt`` at their common speed within one servo period (doubled next to a
    G2/G3 arc); below KINK_RATIO LinuxCNC takes the join as tangent."""
    n = machine.n_axes
    v = min(prev.cap_v, nxt.cap_v)
    turn = (v / machine.servo_period + nxt.acc_a) * (nxt.u - prev.u_out)[:n]
    share = float(np.max(np.abs(turn) / machine.amax))
    return share / ACC_T if (prev.is_arc or nxt.is_arc) else share


def blend_arc(prev, nxt, machine):
    """blendParamKinematics + blendComputeParameters for two lines: (v_plan, R, d, phi,
    a_max), or "stop" where no arc fits."""
    theta = math.acos(max(-1.0, min(1.0, -float(prev.u_out @ nxt.u)))) / 2.0
    if math.pi / 2 - theta < ANGLE_EPS or theta < ANGLE_EPS:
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


def _mark(prev, nxt, factor):
    """Both moves of a join keep at most ``factor`` of their acceleration."""
    prev.kink = min(prev.kink, factor)
    nxt.kink = min(nxt.kink, factor)


def join(out, prev, nxt, machine):
    """Join ``nxt`` to ``prev`` (the last of ``out``) as tpHandleBlendArc does."""
    reversal = float(np.sum((prev.u_out + nxt.u) ** 2)) < SHARP_CORNER**2
    if prev.rapid != nxt.rapid or reversal:
        nxt.stop_before = True                    # handleModeChange, sharp corner
        return
    share = kink_share(prev, nxt, machine)
    if share < KINK_RATIO:
        nxt.passed = True                         # tangent, at a kink's cost
        _mark(prev, nxt, 1.0 - share)
        return
    if prev.tol_d == 0.0:
        nxt.stop_before = True                    # exact path: the kink mark stays
        _mark(prev, nxt, 1.0 - KINK_RATIO)
        return
    blend = blend_arc(prev, nxt, machine)
    if blend == "stop":
        nxt.stop_before = True
    elif nxt.is_arc or prev.is_arc:
        nxt.entry_v = blend[0]                    # a join with an arc: not blended
    else:
        _insert_blend(out, prev, nxt, blend, machine)


def plan_moves(run, machine):
    """The planner segments of one run: lines trimmed by blend arcs between them, arcs; the
    kink marks applied and the last arc finalised (parabolic in G64)."""
    out = []
    for start, end, speed_v, tol_d, arc in run:
        nxt = (line_move(start, end, speed_v, tol_d, machine) if arc is None
               else arc_move(arc, speed_v, tol_d, machine))
        if out:
            join(out, out[-1], nxt, machine)
        out.append(nxt)
    moves = [m for m in out if m.length_d > 1e-12]
    for m in moves:
        if m.circle is not None:
            last_in_g64 = m is moves[-1] and m.tol_d > 0
            set_circle(m, m.kink * (PARABOLIC_SHARE if last_in_g64 else 1.0))
        m.acc_a *= m.kink
    return moves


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


def entry_limits(moves, cap_v):
    """The largest entry speeds^2 (v2) of ``moves``: the caps of both sides of each join,
    rest at stops, and the last move's, which LinuxCNC has not finalised when it last looks
    ahead (tpCalculateOptimizationInitialVel: sqrt(a_t L), a_t halved in G64)."""
    max_entry = np.zeros(len(moves))
    max_entry[1:] = np.minimum(cap_v[1:], cap_v[:-1]) ** 2
    max_entry = np.minimum(max_entry, np.array([m.entry_v for m in moves]) ** 2)
    max_entry[[m.stop_before for m in moves]] = 0.0
    max_entry[0] = 0.0
    last = moves[-1]
    a_t = last.circle[1] * ACC_T * last.kink if last.circle is not None else last.acc_a
    if last.tol_d > 0:
        a_t *= PARABOLIC_SHARE
    max_entry[-1] = min(max_entry[-1], a_t * last.length_d)
    return max_entry


def ramps(moves, entry, planned, cap_v, length_d):
    """Which moves tpActivateSegment runs as ramps: followed by a tangent join, not G0, and
    2 L / (v_entry + v_planned_exit) under 1 / RAMP_FREQ."""
    out = np.zeros(len(moves), bool)
    for k in range(len(moves) - 1):
        if moves[k + 1].stop_before or moves[k].rapid:
            continue
        v_f = math.sqrt(min(planned[k + 1], cap_v[k] ** 2, cap_v[k + 1] ** 2))
        v_sum = math.sqrt(entry[k]) + v_f
        out[k] = v_sum > 0 and 2.0 * length_d[k] / v_sum < 1.0 / RAMP_FREQ
    return out


def run_split(run, machine, split):
    """Add one run's time (at rest at both ends) to ``split`` (blocks.Split)."""
    moves = plan_moves(run, machine)
    length_d = np.array([m.length_d for m in moves])
    acc_a = np.array([m.acc_a for m in moves])
    cap_v = np.minimum([m.cap_v for m in moves],
                       length_d / (machine.servo_period * MIN_SEGMENT_CYCLES))
    two_a_d = (2.0 * acc_a * length_d).tolist()
    planned = backward_pass(entry_limits(moves, cap_v).tolist(), two_a_d)
    entry = np.array(forward_pass(planned, two_a_d))
    exit_v2 = np.append(entry[1:], 0.0)
    up, cruise, down, peak = trapezoid_parts(entry, exit_v2, cap_v, acc_a, length_d)
    ramp = ramps(moves, entry, planned, cap_v, length_d)
    v_in, v_out = np.sqrt(entry[ramp]), np.sqrt(exit_v2[ramp])
    t_ramp = 2.0 * length_d[ramp] / (v_in + v_out)
    up[ramp] = np.where(v_out > v_in, t_ramp, 0.0)
    down[ramp] = np.where(v_out < v_in, t_ramp, 0.0)
    cruise[ramp] = np.where(v_out == v_in, t_ramp, 0.0)
    peak[ramp] = np.maximum(v_in, v_out)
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
