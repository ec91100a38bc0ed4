"""A reference model of grbl 1.1's motion planner, for cycle-time comparisons.

    from benchmarks.grbl_model import grbl_cycle_time
    t_s = grbl_cycle_time(lines, machine, junction_deviation=0.01)   # lines: (number, text)

    python benchmarks/grbl_model.py        # the hand-checked self-test

Written from grbl 1.1's published algorithm (planner.c, motion_control.c), not its code.
Units: mm, s; suffixes _v (mm/s), _v2 (mm^2/s^2), _a (mm/s^2), _d (mm), _t (s).

- Every G1/G0 is one block; a G2/G3 (also helical) becomes chords as mc_arc cuts it: n =
  floor(|sweep| r / 2 / sqrt(tol (2 r - tol))) chords (at least one), arc_tolerance 0.002 mm.
- A block's acceleration and speed cap are the axis limits along its unit vector u:
  min_i limit_i / |u_i| (limit_value_by_axis_maximum). G0 runs at the rapid cap.
- Junction speed: v^2 = a_j d sin(theta/2) / (1 - sin(theta/2)), cos(theta) = -u_prev . u,
  a_j the axis-limited acceleration along u - u_prev, d the junction deviation; a reversal
  (cos > 0.999999) stops, a straight join (cos < -0.999999) is unlimited. The entry speed is
  also at most both blocks' nominal speeds.
- Full look-ahead: a backward pass from rest at the end, a forward pass from rest at the
  start; every block is then a trapezoid (or triangle) at its constant acceleration.
- The planner comes to rest where grbl synchronises its buffer: dwells, M0/M1/M2/M30 and the
  other stops cncinterp's interpreter marks, and spindle or coolant state changes.
The real firmware uses a finite block buffer (16 on an Uno) and steps the velocity at 100 Hz;
the model has unbounded look-ahead and exact trapezoids.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cncinterp.gcode import Interpreter  # noqa: E402
from cncinterp.geometry import Arc, Line  # noqa: E402
from cncinterp.interpolate import Stop  # noqa: E402

ARC_TOLERANCE_D = 0.002          # grbl $12 default (mm)
MINIMUM_FEED_V = 1.0 / 60.0      # grbl MINIMUM_FEED_RATE, 1 mm/min
COS_LIMIT = 0.999999             # grbl's reversal / straight-join thresholds
SPINDLE_WORDS = ("M3", "M4", "M5")
COOLANT_WORDS = {"M7": {"mist"}, "M8": {"flood"}}


class Unsupported(ValueError):
    """The program uses a motion grbl 1.1 does not have (G5 splines, NURBS)."""


def axis_limited(limit, u):
    """grbl's limit_value_by_axis_maximum: min_i limit_i / |u_i| over the moving axes.

    ``limit`` (n_axes,), ``u`` (m, n_axes) unit vectors -> (m,)."""
    with np.errstate(divide="ignore"):
        per_axis = np.where(np.abs(u) > 0, limit / np.abs(u), np.inf)
    return per_axis.min(axis=1)


def arc_chords(seg: Arc, arc_tolerance=ARC_TOLERANCE_D):
    """Chord end points (n, n_axes) mm of an arc as mc_arc cuts it (the last is the end)."""
    r = seg.radius
    per = math.sqrt(arc_tolerance * (2.0 * r - arc_tolerance)) if r > arc_tolerance else 0.0
    n = max(1, int(math.floor(abs(0.5 * seg.sweep * r) / per))) if per > 0 else 1
    return seg.points(np.linspace(0.0, seg.length, n + 1)[1:])


class Runs:
    """Blocks between synchronisations: per run, end points, programmed speed, deviation."""

    def __init__(self, start, junction_deviation, arc_tolerance):
        self.pos = np.asarray(start, float)
        self.dev, self.arc_tol = junction_deviation, arc_tolerance
        self.runs, self.holds_t = [], 0.0
        self._new()

    def _new(self):
        self.ends, self.speeds, self.devs, self.rapid = [], [], [], []

    def sync(self, hold_t=0.0):
        if self.ends:
            self.runs.append((np.vstack([self.pos_start] + self.ends),
                              np.array(self.speeds), np.array(self.devs),
                              np.array(self.rapid, bool)))
        self.holds_t += hold_t
        self._new()

    def add(self, seg):
        if not self.ends:
            self.pos_start = self.pos
        if isinstance(seg, Line):
            pts = seg.end[None, :]
        elif isinstance(seg, Arc):
            pts = arc_chords(seg, self.arc_tol)
        else:
            raise Unsupported(f"line {seg.line}: {type(seg).__name__} (grbl has no splines)")
        d = self.dev if seg.blend is None else seg.blend
        for p in pts:
            if np.any(p != self.pos):          # grbl drops empty blocks
                self.ends.append(p)
                self.speeds.append(np.inf if seg.rapid else seg.feed)
                self.devs.append(d)
                self.rapid.append(seg.rapid)
                self.pos = p


def _changes(state: dict, word: str) -> bool:
    """Update the spindle / coolant ``state`` with an event word; True if it changed (grbl
    synchronises its buffer on such changes)."""
    if word in SPINDLE_WORDS or word[0] == "S":
        key, value = ("spindle", word) if word[0] == "M" else ("speed", word)
    elif word in COOLANT_WORDS or word == "M9":
        key = "coolant"
        value = frozenset() if word == "M9" else state.get(key, frozenset()) | COOLANT_WORDS[word]
    else:
        return False
    changed = state.get(key, None if key != "coolant" else frozenset()) != value
    state[key] = value
    return changed


def program_items(lines, machine):
    """Segments and stops of a program of (number, text) ``lines``, with a Stop before the
    motion of a line that changes the spindle or coolant state (grbl synchronises its
    buffer there; LinuxCNC's task waits for motion to end)."""
    interp = Interpreter(machine)
    state = {}
    for number, text in lines:
        if interp.ended:
            break
        n_events = len(interp.events)
        items = list(interp.line(number, text))
        if any([_changes(state, ev.word) for ev in interp.events[n_events:]]):
            yield Stop(number, reason="sync")
        yield from items


def grbl_runs(lines, machine, junction_deviation, arc_tolerance=ARC_TOLERANCE_D):
    """Parse (number, text) ``lines`` and cut them into grbl blocks: (runs, dwell time s)."""
    runs = Runs(np.zeros(machine.n_axes), junction_deviation, arc_tolerance)
    for item in program_items(lines, machine):
        if isinstance(item, Stop):
            runs.sync(item.hold)
        else:
            runs.add(item)
    runs.sync()
    return runs.runs, runs.holds_t


def plan_run(points, speed_v, dev_d, rapid, machine):
    """Entry speeds^2 (n,), nominal speeds, accelerations and lengths of one run of blocks."""
    delta = np.diff(points, axis=0)
    length_d = np.linalg.norm(delta, axis=1)
    u = delta / length_d[:, None]
    acc_a = axis_limited(machine.amax, u)
    cap_v = np.where(rapid, axis_limited(machine.rapid, u), axis_limited(machine.vmax, u))
    nom_v = np.maximum(np.minimum(speed_v, cap_v), MINIMUM_FEED_V)
    cos = -np.sum(u[:-1] * u[1:], axis=1)
    ju = u[1:] - u[:-1]
    jn = np.linalg.norm(ju, axis=1)
    ju = ju / np.where(jn > 0, jn, 1.0)[:, None]
    sin_h = np.sqrt(0.5 * (1.0 - np.maximum(cos, -COS_LIMIT)))
    junction_v2 = axis_limited(machine.amax, ju) * dev_d[1:] * sin_h / (1.0 - sin_h)
    junction_v2 = np.where(cos > COS_LIMIT, 0.0, np.where(cos < -COS_LIMIT, np.inf, junction_v2))
    max_entry = np.zeros(len(length_d))
    max_entry[1:] = np.minimum(junction_v2, np.minimum(nom_v[1:], nom_v[:-1]) ** 2)
    entry = look_ahead(max_entry.tolist(), (2.0 * acc_a * length_d).tolist())
    return np.array(entry), nom_v, acc_a, length_d


def look_ahead(max_entry, two_a_d):
    """grbl's backward pass (from rest at the end) then forward pass (from rest at the start)."""
    n = len(max_entry)
    entry = [0.0] * n
    nxt = 0.0
    for k in range(n - 1, -1, -1):
        nxt = entry[k] = min(max_entry[k], nxt + two_a_d[k])
    for k in range(1, n):
        entry[k] = min(entry[k], entry[k - 1] + two_a_d[k - 1])
    return entry


def trapezoid_time(entry_v2, exit_v2, nom_v, acc_a, length_d):
    """Time (s) of blocks that accelerate at ``acc_a`` from the entry speed towards the nominal
    speed and decelerate to the exit speed within ``length_d`` (arrays, mm and mm/s)."""
    peak_v2 = np.minimum(nom_v**2, 0.5 * (2.0 * acc_a * length_d + entry_v2 + exit_v2))
    peak_v2 = np.maximum(peak_v2, np.maximum(entry_v2, exit_v2))
    peak_v = np.sqrt(peak_v2)
    ramp_d = (2.0 * peak_v2 - entry_v2 - exit_v2) / (2.0 * acc_a)
    cruise_d = np.maximum(length_d - ramp_d, 0.0)
    return ((2.0 * peak_v - np.sqrt(entry_v2) - np.sqrt(exit_v2)) / acc_a + cruise_d / peak_v)


def grbl_cycle_time(lines, machine, junction_deviation, arc_tolerance=ARC_TOLERANCE_D):
    """Cycle time (s) of a program under the model: the sum of all block times and dwells."""
    runs, total_t = grbl_runs(lines, machine, junction_deviation, arc_tolerance)
    for points, speed_v, dev_d, rapid in runs:
        entry, nom_v, acc_a, length_d = plan_run(points, speed_v, dev_d, rapid, machine)
        exit_v2 = np.append(entry[1:], 0.0)
        total_t += float(np.sum(trapezoid_time(entry, exit_v2, nom_v, acc_a, length_d)))
    return total_t


def router():
    """The 1 kHz router of issue 10: x/y 100 mm/s, 1000 mm/s^2; z 50 mm/s, 500 mm/s^2."""
    from cncinterp.config import machine_from_dict
    return machine_from_dict({"servo_period": 0.001, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0},
        "z": {"vmax": 50.0, "amax": 500.0}}}, source="router")


def _program(text):
    return list(enumerate(text.splitlines(), start=1))


def self_check():
    """Compare the model with closed-form times on simple paths; raise on a mismatch."""
    m = router()
    v, a = 100.0, 1000.0
    rest = lambda d, v, a: d / v + v / a if d >= v * v / a else 2 * math.sqrt(d / a)  # noqa: E731
    checks = [("line 10 mm", "G1 X10 F6000", 0.0, rest(10, v, a)),
              ("line 0.5 mm (triangle)", "G1 X0.5 F6000", 0.0, rest(0.5, v, a)),
              ("diagonal 10 mm", "G1 X7.0710678 Y7.0710678 F9000", 0.0,
               rest(10, 100 * math.sqrt(2), a * math.sqrt(2))),
              ("z line 5 mm", "G1 Z-5 F6000", 0.0, rest(5, 50, 500)),
              ("square 20 mm, d=0", "G1 X20 F6000\nY20\nX0\nY0", 0.0, 4 * rest(20, v, a))]
    # 90-degree corner, 10 mm legs, d = 0.01: a_j = a sqrt(2) along (-1, 1)/sqrt(2).
    vj2 = a * math.sqrt(2) * 0.01 * math.sqrt(0.5) / (1 - math.sqrt(0.5))
    leg = v / a + (v - math.sqrt(vj2)) / a + (10 - v * v / (2 * a) - (v * v - vj2) / (2 * a)) / v
    checks.append(("90-degree corner, d=0.01", "G1 X10 F6000\nY10", 0.01, 2 * leg))
    # A full circle r = 10 mm at 10 mm/s: 157 chords, junctions far above 10 mm/s; the end
    # chords lean pi/157 off the y axis, so they accelerate at a / cos(pi/157).
    checks.append(("circle r=10 F600, d=0.01", "G2 X0 Y0 I10 F600", 0.01,
                   157 * 2 * 10 * math.sin(math.pi / 157) / 10
                   + 10 / (a / math.cos(math.pi / 157))))
    checks.append(("G0 10 mm + dwell 0.5 s", "G0 X10\nG4 P0.5", 0.0, rest(10, v, a) + 0.5))
    checks.append(("coolant on between lines", "G1 X10 F6000\nM8\nX20", 0.01, 2 * rest(10, v, a)))
    checks.append(("coolant already on", "M8\nG1 X10 F6000\nM8\nX20", 0.01, rest(20, v, a)))
    for name, text, d, want in checks:
        got = grbl_cycle_time(_program("G21 G90 G17\n" + text + "\nM2"), m, d)
        status = "ok" if abs(got - want) <= 1e-9 * max(1.0, want) else "MISMATCH"
        print(f"{name:28s} model {got:.9f} s  by hand {want:.9f} s  {status}")
        if status != "ok":
            raise AssertionError(f"{name}: model {got} s, by hand {want} s")
    n = len(arc_chords(next(s for s in Interpreter(m).run(_program("G2 X0 Y0 I10 F600"))
                            if isinstance(s, Arc))))
    assert n == 157, n
    print(f"circle r=10 mm: {n} chords at arc_tolerance {ARC_TOLERANCE_D} mm (by hand 157)")


if __name__ == "__main__":
    self_check()
