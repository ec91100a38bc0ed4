"""A model of grbl 1.1's motion planner, for cycle-time estimates.

    split = grbl_estimate(lines, machine)              # blocks.Split: time parts, jumps
    t_s = grbl_cycle_time(lines, machine, junction_deviation=0.01)

Written from grbl 1.1's published algorithm (planner.c, motion_control.c), not its code.
Units: mm, s; suffixes _v (mm/s), _v2 (mm^2/s^2), _a (mm/s^2), _d (mm), _t (s).

- Every G1/G0 is one block; a G2/G3 (also helical) becomes chords as mc_arc cuts it: n =
  floor(|sweep| r / 2 / sqrt(tol (2 r - tol))) chords (at least one), tol = $12.
- A block's acceleration and speed cap are the axis limits along its unit vector u:
  min_i limit_i / |u_i| (limit_value_by_axis_maximum). G0 runs at the rapid cap.
- Junction speed: v^2 = a_j d sin(theta/2) / (1 - sin(theta/2)), cos(theta) = -u_prev . u,
  a_j the axis-limited acceleration along u - u_prev, d the junction deviation $11; a
  reversal (cos > 0.999999) stops, a straight join (cos < -0.999999) is unlimited. The entry
  speed is also at most both blocks' nominal speeds.
- Look-ahead: a backward pass from rest, a forward pass from rest at the start; every block
  is then a trapezoid (or triangle) at its constant acceleration. With a buffer of
  ``planner_blocks`` (BLOCK_BUFFER_SIZE, 16 on an Uno: it holds 15, one of them running),
  a block's entry speed is planned while the block before it runs, with the buffer's last
  block ending at rest: at most the speed from which the ``planner_blocks - 2`` blocks from
  it on can stop. None: unlimited (as grbl-sim's data in ../shared/peers were taken).
- The planner comes to rest where grbl synchronises its buffer: dwells, M0/M1/M2/M30 and the
  other stops cncinterp's interpreter marks, and spindle or coolant state changes.
The real firmware also steps the velocity at 100 Hz (ACCELERATION_TICKS_PER_SECOND); the
model has exact trapezoids.
"""

from __future__ import annotations

import math

import numpy as np

from ...stream.segments import Arc, Line
from .blocks import (INSIDE, JOIN, REST, Split, Unsupported, at_nominal, axis_limited,
                     look_ahead, feed_program, trapezoid_parts)

ARC_TOLERANCE_D = 0.002          # grbl $12 default (mm)
JUNCTION_DEVIATION_D = 0.01      # grbl $11 default (mm)
PLANNER_BLOCKS = 16              # BLOCK_BUFFER_SIZE on an Uno
MINIMUM_FEED_V = 1.0 / 60.0      # grbl MINIMUM_FEED_RATE, 1 mm/min
COS_LIMIT = 0.999999             # grbl's reversal / straight-join thresholds

__all__ = ["ARC_TOLERANCE_D", "Unsupported", "arc_chords", "grbl_cycle_time", "grbl_estimate",
           "grbl_runs", "plan_run"]


def arc_chords(seg: Arc, arc_tolerance=ARC_TOLERANCE_D):
    """Chord end points (n, n_axes) mm of an arc as mc_arc cuts it (the last is the end)."""
    r = seg.radius
    per = math.sqrt(arc_tolerance * (2.0 * r - arc_tolerance)) if r > arc_tolerance else 0.0
    n = max(1, int(math.floor(abs(0.5 * seg.sweep * r) / per))) if per > 0 else 1
    return seg.points(np.linspace(0.0, seg.length, n + 1)[1:])


class Runs:
    """Blocks between synchronisations: per run, end points, programmed speed, deviation,
    whether a rapid, and the source line of each block."""

    def __init__(self, start, junction_deviation, arc_tolerance):
        self.pos = np.asarray(start, float)
        self.dev, self.arc_tol = junction_deviation, arc_tolerance
        self.runs, self.holds_t = [], 0.0
        self._new()

    def _new(self):
        self.ends, self.speeds, self.devs, self.rapid, self.lines = [], [], [], [], []

    def sync(self, hold_t=0.0):
        if self.ends:
            self.runs.append((np.vstack([self.pos_start] + self.ends),
                              np.array(self.speeds), np.array(self.devs),
                              np.array(self.rapid, bool), np.array(self.lines)))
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
            raise Unsupported(seg.line, f"{type(seg).__name__} (grbl has no splines)")
        d = self.dev if seg.blend is None else seg.blend
        for p in pts:
            if np.any(p != self.pos):          # grbl drops empty blocks
                self.ends.append(p)
                self.speeds.append(np.inf if seg.rapid else seg.feed)
                self.devs.append(d)
                self.rapid.append(seg.rapid)
                self.lines.append(seg.line)
                self.pos = p


def grbl_runs(lines, machine, junction_deviation, arc_tolerance=ARC_TOLERANCE_D):
    """Parse (number, text) ``lines`` and cut them into grbl blocks: (runs, rest time s)."""
    runs = feed_program(Runs(np.zeros(machine.n_axes), junction_deviation, arc_tolerance),
                        lines, machine, "grbl 1.1")
    return runs.runs, runs.holds_t


def plan_run(points, speed_v, dev_d, rapid, machine, planner_blocks=None):
    """Entry speeds^2 (n,), nominal speeds, accelerations, lengths and unit vectors of one
    run of blocks (``planner_blocks``: the buffer, None unlimited)."""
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
    # a reversal's cos may round to 1 + eps
    sin_h = np.sqrt(np.maximum(0.5 * (1.0 - np.maximum(cos, -COS_LIMIT)), 0.0))
    junction_v2 = axis_limited(machine.amax, ju) * dev_d[1:] * sin_h / (1.0 - sin_h)
    junction_v2 = np.where(cos > COS_LIMIT, 0.0, np.where(cos < -COS_LIMIT, np.inf, junction_v2))
    max_entry = np.zeros(len(length_d))
    max_entry[1:] = np.minimum(junction_v2, np.minimum(nom_v[1:], nom_v[:-1]) ** 2)
    two_a_d = 2.0 * acc_a * length_d
    if planner_blocks is not None:
        max_entry = np.minimum(max_entry, buffer_limit(max_entry, two_a_d,
                                                       max(planner_blocks - 2, 1)))
    entry = look_ahead(max_entry.tolist(), two_a_d.tolist())
    return np.array(entry), nom_v, acc_a, length_d, u


def buffer_limit(max_entry, two_a_d, chain):
    """Per block j, the largest entry speed^2 from which blocks j .. j + chain - 1 can come
    to rest at the end of the last (the program's end, if sooner)."""
    n = len(max_entry)
    limit = np.zeros(n)
    j = np.arange(n)
    for k in range(chain - 1, -1, -1):
        idx = j + k
        inside = idx < n
        at = np.minimum(idx, n - 1)
        limit = np.where(inside, np.minimum(max_entry[at], limit + two_a_d[at]), 0.0)
    return limit


def grbl_estimate(lines, machine, junction_deviation=JUNCTION_DEVIATION_D,
                  arc_tolerance=ARC_TOLERANCE_D, planner_blocks=None) -> Split:
    """The model's plan of a program: its time split (s) and junction velocity jumps."""
    runs, rest_t = grbl_runs(lines, machine, junction_deviation, arc_tolerance)
    split = Split()
    split.rest(rest_t)
    for points, speed_v, dev_d, rapid, block_lines in runs:
        entry, nom_v, acc_a, length_d, u = plan_run(points, speed_v, dev_d, rapid, machine,
                                                    planner_blocks)
        exit_v2 = np.append(entry[1:], 0.0)
        up, cruise, down, peak = trapezoid_parts(entry, exit_v2, nom_v, acc_a, length_d)
        joins = np.where(block_lines[1:] != block_lines[:-1], JOIN, INSIDE)
        split.blocks(up, cruise, down, np.concatenate([[REST], joins]),
                     np.concatenate([joins, [REST]]), at_nominal(peak, nom_v))
        split.jumps(u[:-1], u[1:], np.sqrt(entry[1:]), machine)
    return split


def grbl_cycle_time(lines, machine, junction_deviation, arc_tolerance=ARC_TOLERANCE_D,
                    planner_blocks=None):
    """Cycle time (s) of a program under the model: the sum of all block times and rests."""
    return grbl_estimate(lines, machine, junction_deviation, arc_tolerance,
                         planner_blocks).cycle_time
