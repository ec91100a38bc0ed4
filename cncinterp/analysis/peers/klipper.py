"""A model of Klipper's toolhead look-ahead (klippy/toolhead.py), for cycle-time estimates.

    split = klipper_estimate(lines, machine)          # blocks.Split
    t_s = klipper_estimate(lines, machine, KlipperSettings(...)).cycle_time

Written from Klipper's published algorithm (docs/Kinematics.md, klippy/toolhead.py's Move
and LookAheadQueue, kinematics/cartesian.py, extras/gcode_arcs.py), not its code. Units: mm,
s; _v mm/s, _v2 mm^2/s^2, _a mm/s^2, _d mm, _t s.

- Limits are the toolhead's, along the path: speed ``max_velocity``, acceleration
  ``max_accel``; a move with Z is also held to ``max_z_velocity`` and ``max_z_accel`` scaled by
  its length over its Z travel (cartesian kinematics).
- G2/G3 become chords of ``arc_resolution`` mm of arc (gcode_arcs: floor(length / resolution)
  chords, at least one). G0 moves like G1 at the modal F (Klipper has no rapid speed); before
  any F at Klipper's default 25 mm/s.
- Junction speed^2 (at the start of a move): at most both moves' cruise speeds^2, what the
  previous move can reach (its start speed^2 + 2 d a), R a jd for both moves' accelerations
  with R = sin(theta/2) / (1 - sin(theta/2)) and the junction deviation jd = scv^2 (sqrt 2 - 1)
  / max_accel (so a square corner is taken at square_corner_velocity scv), and the
  "centripetal" bound 2 d a tan(theta/2) / 4 of both moves (the circle touches neither move
  beyond its middle). theta: the angle between the moves; a reversal stops.
- minimum_cruise_ratio r: a second pass with the pseudo-acceleration max_accel (1 - r) bounds
  the peak cruise speed^2 of a stretch of accelerating and decelerating moves to the middle of
  what that pseudo-acceleration reaches from both ends, so short zig-zags cruise part of the
  way instead of accelerating and braking at every corner.
- The queue is planned backward from rest at its end, then forward for the moves that cannot
  accelerate (their cruise is the one before them, at most their start). Klipper flushes its
  queue lazily, committing only moves no later move can change: the result is a full flush's.
- The toolhead comes to rest at dwells, M0/M1/M2/M30 and (as for grbl) spindle or coolant
  changes; dwells are read in seconds, as cncinterp's interpreter reads G4 P (Klipper reads
  G4 P in milliseconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...stream.segments import Arc, Line
from .blocks import INSIDE, JOIN, REST, Split, Unsupported, at_nominal, feed_program

DEFAULT_SPEED_V = 25.0           # gcode_move's speed before any F (mm/s)
ARC_RESOLUTION_D = 1.0           # [gcode_arcs] resolution default (mm)


@dataclass(frozen=True)
class KlipperSettings:
    """[printer] limits (mm/s, mm/s^2), corner settings and [gcode_arcs] resolution (mm)."""

    max_velocity: float
    max_accel: float
    max_z_velocity: float
    max_z_accel: float
    minimum_cruise_ratio: float = 0.5
    square_corner_velocity: float = 5.0
    arc_resolution: float = ARC_RESOLUTION_D

    @classmethod
    def of(cls, machine, **overrides):
        """From the machine's ``[controller.klipper]``; what it lacks from its axis limits
        (the smaller of X and Y; Z's own, or X and Y's without a Z axis) and Klipper's
        defaults."""
        given = {**machine.controller.get("klipper", {}), **overrides}
        xy_v, xy_a = float(min(machine.vmax[:2])), float(min(machine.amax[:2]))
        z = machine.n_axes > 2
        values = {"max_velocity": xy_v, "max_accel": xy_a,
                  "max_z_velocity": float(machine.vmax[2]) if z else xy_v,
                  "max_z_accel": float(machine.amax[2]) if z else xy_a}
        values.update(given)
        return cls(**values)

    @property
    def junction_deviation(self) -> float:
        return self.square_corner_velocity**2 * (math.sqrt(2.0) - 1.0) / self.max_accel


class Moves:
    """The program's moves between rests: per run, end points (n + 1, 3), speeds, lines."""

    def __init__(self, n_axes, settings):
        self.settings, self.n = settings, n_axes
        self.pos = np.zeros(3)
        self.runs, self.rest_t = [], 0.0
        self._new()

    def _new(self):
        self.points, self.speeds, self.lines = [self.pos.copy()], [], []

    def sync(self, hold_t=0.0):
        if self.speeds:
            self.runs.append((np.array(self.points), np.array(self.speeds),
                              np.array(self.lines)))
        self.rest_t += hold_t
        self._new()

    def add(self, seg):
        if isinstance(seg, Line):
            pts = seg.end[None, :]
        elif isinstance(seg, Arc):
            n = max(1, int(math.floor(seg.length / self.settings.arc_resolution)))
            pts = seg.points(np.linspace(0.0, seg.length, n + 1)[1:])
        else:
            raise Unsupported(seg.line, f"{type(seg).__name__} (Klipper has no splines)")
        speed = seg.feed if seg.feed and seg.feed > 0 else DEFAULT_SPEED_V
        for p in pts:
            q = np.zeros(3)
            q[: self.n] = p
            if np.linalg.norm(q - self.pos) > 1e-9:
                self.points.append(q)
                self.speeds.append(speed)
                self.lines.append(seg.line)
                self.pos = q


def _limits(points, speed_v, s: KlipperSettings):
    """Per move: length (mm), unit vector, acceleration, cruise cap^2 (Move, limit_speed)."""
    delta = np.diff(points, axis=0)
    d = np.linalg.norm(delta, axis=1)
    u = delta / d[:, None]
    cruise_v2 = np.minimum(speed_v, s.max_velocity) ** 2
    accel = np.full(len(d), s.max_accel)
    dz = np.abs(delta[:, 2])
    z = dz > 0
    ratio = d[z] / dz[z]
    cruise_v2[z] = np.minimum(cruise_v2[z], (s.max_z_velocity * ratio) ** 2)
    accel[z] = np.minimum(accel[z], s.max_z_accel * ratio)
    return d, u, accel, cruise_v2


def junctions(d, u, accel, cruise_v2, s: KlipperSettings):
    """Each move's largest start speed^2 and its minimum-cruise-ratio counterpart (the
    first move starts at rest)."""
    n = len(d)
    delta_v2 = 2.0 * d * accel
    mcr_delta_v2 = np.minimum(2.0 * d * s.max_accel * (1.0 - s.minimum_cruise_ratio), delta_v2)
    start = np.zeros(n)
    mcr_start = np.zeros(n)
    jd = s.junction_deviation
    for k in range(1, n):
        v2 = min(cruise_v2[k], cruise_v2[k - 1], start[k - 1] + delta_v2[k - 1])
        cos = -float(u[k] @ u[k - 1])          # cos of the angle between the moves' lines
        sin_h = math.sqrt(max(0.5 * (1.0 - cos), 0.0))
        cos_h = math.sqrt(max(0.5 * (1.0 + cos), 0.0))
        if sin_h < 1.0 and cos_h > 0.0:
            r = sin_h / (1.0 - sin_h)
            quarter_tan = 0.25 * sin_h / cos_h
            v2 = min(v2, r * jd * accel[k], r * jd * accel[k - 1],
                     delta_v2[k] * quarter_tan, delta_v2[k - 1] * quarter_tan)
        start[k] = v2
        mcr_start[k] = min(v2, mcr_start[k - 1] + mcr_delta_v2[k - 1])
    return start, mcr_start, delta_v2, mcr_delta_v2


def flush(start_max, mcr_max, delta_v2, mcr_delta_v2, cruise_max):
    """The queue planned to rest at its end: (start, cruise, end) speeds^2 of each move."""
    n = len(start_max)
    start = np.zeros(n)
    cruise = np.full(n, np.nan)
    end = np.zeros(n)
    next_start = next_mcr = peak = 0.0
    waiting = 0                      # moves since the last one that could accelerate
    for i in range(n - 1, -1, -1):
        reach = next_start + delta_v2[i]
        start[i] = min(start_max[i], reach)
        reach_mcr = next_mcr + mcr_delta_v2[i]
        mcr = min(mcr_max[i], reach_mcr)
        waiting += 1
        if mcr < reach_mcr:          # this move can accelerate
            if mcr + mcr_delta_v2[i] > next_mcr or waiting > 1:
                peak = 0.5 * (mcr + reach_mcr)
            cruise[i] = min(0.5 * (start[i] + reach), cruise_max[i], peak)
            waiting = 0
        end[i] = next_start
        next_start, next_mcr = start[i], mcr
    before = 0.0
    for i in range(n):               # the moves that cannot accelerate keep the cruise
        if np.isnan(cruise[i]):      # before them, at most their start
            cruise[i] = min(before, start[i])
        before = cruise[i]
    return np.minimum(start, cruise), cruise, np.minimum(end, cruise)


def move_times(d, accel, start_v2, cruise_v2, end_v2):
    """(accelerating, cruising, decelerating) times (s) and cruise speed of the moves."""
    sv, cv, ev = np.sqrt(start_v2), np.sqrt(cruise_v2), np.sqrt(end_v2)
    accel_d = (cruise_v2 - start_v2) / (2.0 * accel)
    decel_d = (cruise_v2 - end_v2) / (2.0 * accel)
    cruise_d = np.maximum(d - accel_d - decel_d, 0.0)
    return (cv - sv) / accel, cruise_d / cv, (cv - ev) / accel, cv


def klipper_runs(lines, machine, settings: KlipperSettings):
    """The program cut into Klipper's moves: (runs, rest time s)."""
    moves = feed_program(Moves(machine.n_axes, settings), lines, machine, "Klipper")
    return moves.runs, moves.rest_t


def klipper_estimate(lines, machine, settings: KlipperSettings | None = None) -> Split:
    """The model's plan of a program: its time split (s) and junction velocity jumps."""
    s = settings if settings is not None else KlipperSettings.of(machine)
    runs, rest_t = klipper_runs(lines, machine, s)
    split = Split()
    split.rest(rest_t)
    for points, speed_v, move_lines in runs:
        d, u, accel, cruise_max = _limits(points, speed_v, s)
        start_max, mcr_max, delta_v2, mcr_delta_v2 = junctions(d, u, accel, cruise_max, s)
        start, cruise, end = flush(start_max, mcr_max, delta_v2, mcr_delta_v2, cruise_max)
        up, flat, down, cv = move_times(d, accel, start, cruise, end)
        joins = np.where(move_lines[1:] != move_lines[:-1], JOIN, INSIDE)
        split.blocks(up, flat, down, np.concatenate([[REST], joins]),
                     np.concatenate([joins, [REST]]), at_nominal(cv, np.sqrt(cruise_max)))
        n = machine.n_axes
        split.jumps(u[:-1, :n], u[1:, :n], np.sqrt(start[1:]), machine)
    return split
