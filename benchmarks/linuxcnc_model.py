"""A model of LinuxCNC's G64 P Q path (naive-CAM merge, circular blend arcs), for straight moves.

    from benchmarks.linuxcnc_model import linuxcnc_cycle_time
    t_s = linuxcnc_cycle_time(lines, machine, tolerance=0.01)   # as G64 P0.01 (Q = P)

    python benchmarks/linuxcnc_model.py     # the hand-checked self-test

Written from the published algorithm of LinuxCNC's trajectory planner (2.8/2.9 series:
emccanon.cc linkable, tc.c tcFindBlendTolerance, blendmath.c blendParamKinematics and
blendComputeParameters), not its code. Units: mm, s; _v mm/s, _a mm/s^2, _d mm.

- Naive-CAM merge (G64 Q, Q = P when not given): consecutive G1 moves at one feed are chained
  while every chained point lies within Q of the straight move from the chain's start to the
  new end point (at most 101 points); the chain becomes one move to its last point.
- Every join of two moves gets a circular blend arc: half-angle theta, blend tolerance
  T = min(P, L1_nominal / 4, L2_nominal / 4), at most half of each move consumed, radius from
  T and the lengths, speed sqrt(a_n R) with a_n = sqrt(3)/2 a_max (a_max: the axis limits in
  the plane of the join), radius widened as far as the parabolic-equivalent rule allows.
  A move left shorter than 4 servo periods at the blend speed is consumed into the arc.
  Straight joins (within 1e-6 rad) pass without an arc; reversals stop.
- The path comes to rest at dwells, M0/M1/M2 and spindle or coolant changes (the task waits
  for motion to end before it runs them).
- Lines accelerate at the axis-limited acceleration along them, blend arcs at a_max / 2
  (the tangential share); every segment's speed is at most its length over 1.02 servo
  periods; full look-ahead with trapezoids (as benchmarks/grbl_model.py).
Not modelled, so programs with them are refused (Unsupported): G2/G3 arcs (LinuxCNC blends
them with line-arc and arc-arc projections), splines. Also not modelled: the servo-cycle
discretisation of the runtime profile, the finite look-ahead depth, feed override headroom
(max feed scale 1.0 is assumed).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from grbl_model import (Unsupported, axis_limited, look_ahead, program_items,  # noqa: E402
                        trapezoid_time)

from cncinterp.gcode import Interpreter  # noqa: E402
from cncinterp.geometry import Line  # noqa: E402
from cncinterp.interpolate import Stop  # noqa: E402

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
    """Runs (between stops) of moves (start, end, speed mm/s or inf for G0, P mm) after the
    naive-CAM merge; ``tolerance`` is P (and Q) unless a G64 P in the program sets it."""
    runs, run, chain, pos, key = [], [], [], None, None

    def flush():
        nonlocal chain, pos
        if chain:
            run.append((pos, chain[-1]) + key)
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
        if not isinstance(item, Line):
            raise Unsupported(f"line {item.line}: {type(item).__name__} "
                              "(the model blends straight moves only)")
        if item.length == 0.0:
            continue
        pos = item.start if pos is None else pos
        new_key = (np.inf if item.rapid else item.feed,
                   tolerance if item.blend is None else item.blend)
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
    """One planner segment: a line (trimmed by its blends) or a blend arc."""

    def __init__(self, length_d, cap_v, acc_a, u=None, nominal_d=0.0, tol_d=0.0, max_v=0.0):
        self.length_d, self.cap_v, self.acc_a = length_d, cap_v, acc_a
        self.u, self.nominal_d, self.tol_d, self.max_v = u, nominal_d, tol_d, max_v
        self.stop_before = False


def line_move(start, end, speed_v, tol_d, machine):
    """A line segment: axis-limited speed cap and acceleration along it."""
    d = np.zeros(3)
    d[: len(end)] = np.asarray(end) - np.asarray(start)
    length_d = float(np.linalg.norm(d))
    u = d / length_d
    uu = u[None, : machine.n_axes]
    max_v = float(axis_limited(machine.rapid if speed_v == np.inf else machine.vmax, uu)[0])
    return Move(length_d, min(speed_v, max_v), float(axis_limited(machine.amax, uu)[0]),
                u, length_d, tol_d, max_v)


def blend_arc(prev, nxt, machine):
    """blendParamKinematics + blendComputeParameters for two lines: (v_plan, R, d, phi,
    a_max), "tangent" or "stop"."""
    theta = math.acos(max(-1.0, min(1.0, -float(prev.u @ nxt.u)))) / 2.0
    if math.pi / 2 - theta < ANGLE_EPS:
        return "tangent"
    if theta < ANGLE_EPS:
        return "stop"
    phi = math.pi - 2.0 * theta
    binormal = np.cross(prev.u, nxt.u)
    binormal /= np.linalg.norm(binormal)
    t1 = prev.tol_d if prev.tol_d > 0 else prev.nominal_d * TOLERANCE_RATIO
    t2 = nxt.tol_d if nxt.tol_d > 0 else nxt.nominal_d * TOLERANCE_RATIO
    tol = min(t1, t2, prev.nominal_d * TOLERANCE_RATIO, nxt.nominal_d * TOLERANCE_RATIO)
    a_max = inscribed(binormal, machine.amax)
    a_n = a_max * ACC_N
    phi_eff = min(phi, math.pi * 0.49)
    v1 = min(prev.max_v, nxt.max_v / math.cos(phi_eff))
    v2 = min(nxt.max_v, prev.max_v / math.cos(phi_eff))
    v_alt = v1 * v2 * math.sin(phi) / np.linalg.norm(nxt.u * v2 - prev.u * v1)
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
    """The planner segments of one run: lines trimmed by blend arcs between them."""
    out = []
    for start, end, speed_v, tol_d in run:
        nxt = line_move(start, end, speed_v, tol_d, machine)
        prev = out[-1] if out else None
        blend = blend_arc(prev, nxt, machine) if prev is not None else "tangent"
        if blend == "stop":
            nxt.stop_before = True
        elif blend != "tangent":
            v_plan, r, d, phi, a_max = blend
            prev.length_d -= d
            nxt.length_d -= d
            arc = Move(r * phi, v_plan, a_max * ACC_T)
            if prev.length_d / v_plan < GAP_CYCLES * machine.servo_period:
                arc.length_d += prev.length_d        # the rest of prev is consumed
                arc.stop_before = prev.stop_before
                out.pop()
            out.append(arc)
        out.append(nxt)
    return [m for m in out if m.length_d > 1e-12]


def run_time(run, machine):
    """Time (s) of one run, at rest at both ends."""
    moves = plan_moves(run, machine)
    length_d = np.array([m.length_d for m in moves])
    acc_a = np.array([m.acc_a for m in moves])
    cap_v = np.minimum([m.cap_v for m in moves],
                       length_d / (machine.servo_period * MIN_SEGMENT_CYCLES))
    max_entry = np.zeros(len(moves))
    max_entry[1:] = np.minimum(cap_v[1:], cap_v[:-1]) ** 2
    max_entry[[m.stop_before for m in moves]] = 0.0
    entry = np.array(look_ahead(max_entry.tolist(), (2.0 * acc_a * length_d).tolist()))
    exit_v2 = np.append(entry[1:], 0.0)
    return float(np.sum(trapezoid_time(entry, exit_v2, cap_v, acc_a, length_d)))


def linuxcnc_cycle_time(lines, machine, tolerance):
    """Cycle time (s) of a program of straight moves under the model, dwells included."""
    items = list(program_items(lines, machine))
    total = sum(i.hold for i in items if isinstance(i, Stop))
    return total + sum(run_time(r, machine) for r in merged_moves(items, tolerance))


def self_check():
    """Closed-form times on simple paths; raise on a mismatch."""
    from grbl_model import _program, router
    m = router()
    v, a = 100.0, 1000.0
    # 90-degree corner, 20 mm legs, P = 0.01: theta = pi/4, d_tol = R = 0.01 (1 + sqrt 2),
    # v = sqrt(a_n R) with a_n = sqrt(3)/2 a; the arc at that speed, lines accelerate at a.
    r = 0.01 * (1 + math.sqrt(2))
    vb = math.sqrt(math.sqrt(3) / 2 * a * r)
    leg_d = 20 - r
    leg = v / a + (v - vb) / a + (leg_d - v * v / (2 * a) - (v * v - vb * vb) / (2 * a)) / v
    checks = [("line 10 mm", "G1 X10 F6000", 0.01, 10 / v + v / a),
              ("90-degree corner, P=0.01", "G1 X20 F6000\nY20", 0.01,
               2 * leg + r * math.pi / 2 / vb),
              ("pieces within Q merge", "G1 X2 F6000\nX4\nX6 Y0.005\nX10", 0.01,
               10 / v + v / a)]
    for name, text, tol, want in checks:
        got = linuxcnc_cycle_time(_program("G21 G90 G17\n" + text + "\nM2"), m, tol)
        ok = abs(got - want) <= 1e-9 * want
        print(f"{name:28s} model {got:.9f} s  by hand {want:.9f} s  {'ok' if ok else 'MISMATCH'}")
        if not ok:
            raise AssertionError(f"{name}: model {got} s, by hand {want} s")
    zig = "\n".join(f"G1 X{0.1 * k:.1f} Y{0.05 * (k % 2):.2f} F6000" for k in range(1, 201))
    runs = merged_moves(Interpreter(m).run(_program(zig + "\nM2")), 0.1)
    n = [len(r) for r in runs]
    assert n == [2], n
    print(f"zig-zag of 200 moves within Q: merged into {n[0]} moves (101 points, then 99)")


if __name__ == "__main__":
    self_check()
