"""The motion codes of the interpreter (the mixin :class:`MotionCodes` of
:class:`interpreter.Interpreter`): G0/G1 straight moves, G2/G3 arcs and helices within
LinuxCNC's radius and spiral tolerances, G5/G5.1 Bezier splines, G5.2/G5.3 NURBS, the G28/G30
moves home, G53, and the feed rules of each feed move (a feed set, not zero, at least
bounds.FEED_MIN; G95 needs S). Positions in machine coordinates (mm, deg for A B C), angles of
arcs in rad, feeds in mm/s.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.axes import LETTERS
from .bounds import FEED_MIN, TURNS_LIMIT, weight_refusal
from .codes import CYCLES
from .cycles import run_cycle
from ..stream.segments import Arc, Bezier, Line
from .nurbs import Nurbs, NurbsBlock
from .offsets import rotate_xy
from ..stream.errors import GCodeError

AXES = "XYZ"
# LinuxCNC's arc tolerances (interp_arc.cc): the radius-format slack and the allowed "spiral"
# of a centre-format arc (absolute, in program units, and relative).
RADIUS_TOLERANCE = {"mm": 0.00127, "inch": 0.00005}
SPIRAL_TOLERANCE = {"mm": 0.02 * math.sqrt(2.0), "inch": 0.002 * math.sqrt(2.0)}
SPIRAL_RELATIVE = 0.001


class MotionCodes:
    """Mixin of :class:`interpreter.Interpreter`: the segments (mm) of each motion code.
    Needs the interpreter's modal state (``pos``, ``plane``, ``units``, ``absolute``, ``feed``,
    ...), ``end_point``, ``check_travel``, ``word_mm`` and the offsets' ``to_machine`` and
    ``to_program``."""

    def _home(self, number, name, axes):
        """G28/G30: rapid through the optional intermediate point to the home position."""
        home = (self.home if name == "G28" else self.home_g30).copy()
        items = []
        if axes:
            mid = self.end_point(axes, number)
            items.extend(self.straight_to(number, mid, rapid=True))
            end = self.pos.copy()
            for letter in axes:
                end[LETTERS.index(letter)] = home[LETTERS.index(letter)]
        else:
            end = home
        for i in self.wrapped:          # the stored angle, the way its sign says
            if not axes or LETTERS[i] in axes:
                end[i] = self.absolute_angle(number, LETTERS[i], float(end[i]),
                                             float(self.pos[i]))
        items.extend(self.straight_to(number, end, rapid=True))
        return items

    def _check_feed(self, number):
        if self.feed_mode == "G95" and not self.spindle_word:
            raise GCodeError(number, "feed per revolution (G95) needs a spindle speed S")
        if self.feed_word is None:
            raise GCodeError(number, "feed move with no feed rate set (F)")
        if self.feed == 0 and self.feed_mode != "G93":
            raise GCodeError(number, "feed move with a zero feed rate")
        if self.feed_mode != "G93" and self.feed * 60.0 < FEED_MIN:
            per_rev = f" at S{self.spindle_word:g}" if self.feed_mode == "G95" else ""
            raise GCodeError(number, f"feed F{self.feed_word:g}{per_rev} ({self.feed * 60.0:.3g} "
                                     f"mm/min) is below the least feed of {FEED_MIN:g} mm/min")

    def straight_to(self, number, target, rapid):
        """The straight move (G0 when ``rapid``, else G1 at the feed in force) of program line
        ``number`` from the current position to ``target`` (mm, machine coordinates, shape
        (width,), already checked against the travel): ``[Line]``, or ``[]`` when it does
        not move. The position becomes ``target``."""
        if not rapid:
            self._check_feed(number)
        start = self.pos.copy()
        self.pos = target
        if self.layout.extra:
            if float(np.max(np.abs(target - start))) <= 1e-12:
                return []
            seg = Line(start[self.cols], target[self.cols], self.feed or 0.0, number, rapid=rapid)
            if not rapid:               # a rapid carries the feed in force, as on XYZ
                seg.feed = self.feed_of(seg)
            return [seg]
        (x0, y0, z0), (x1, y1, z1) = start.tolist(), target.tolist()
        if max(abs(x0 - x1), abs(y0 - y1), abs(z0 - z1)) <= 1e-12:
            return []
        return [Line(start[: self.n], target[: self.n], self.feed or 0.0, number, rapid=rapid)]

    def _motion(self, number, code, args, machine_coords):
        if code in CYCLES:
            if machine_coords:
                raise GCodeError(number, "G53 needs G0 or G1")
            return run_cycle(self, number, code, args)
        self.cycle_initial = None         # a motion that is not a cycle ends the series
        axes = {k: v for k, v in args.items() if k in self.axis_letters}
        if machine_coords and code not in ("G0", "G1"):
            raise GCodeError(number, "G53 needs G0 or G1")
        if machine_coords and not self.absolute:
            raise GCodeError(number, "G53 is not allowed with G91")
        other = sorted(set(axes) - set("XYZ"))
        if other and self.cutter.active:
            raise GCodeError(number, f"axis {other[0]} moving with cutter radius compensation "
                                     f"on is not supported")
        extra = set(args) - self.axis_letters
        if code in ("G0", "G1"):
            if extra:
                raise GCodeError(number, f"word {sorted(extra)[0]} has no meaning with {code}")
            target = self.end_point(axes, number, machine_coords)
            return self.straight_to(number, target, rapid=(code == "G0"))
        self._check_feed(number)
        if code in ("G5.2", "G5.3"):
            return self._nurbs(number, code, args)
        if code in ("G2", "G3"):
            return self._arc(number, code, args)
        return self._spline(number, code, args)

    def _arc(self, number, code, args):
        i0, i1, i2 = self.plane
        names = AXES[i0] + AXES[i1]
        offset_letters = {0: "I", 1: "J", 2: "K"}
        allowed = self.axis_letters | {"R", "P", offset_letters[i0], offset_letters[i1]}
        extra = set(args) - allowed
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code} "
                                     f"in this plane")
        axes = {k: v for k, v in args.items() if k in self.axis_letters}
        if not (self.has_axis(i0) and self.has_axis(i1)):
            raise GCodeError(number, f"arc plane {names} needs an axis this machine lacks")
        if self.rotation and self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} in the {names} plane in a rotated coordinate "
                                     f"system (G10 L2 R) is not supported: the rotation about Z "
                                     f"turns the arc out of the {names} plane")
        start = self.pos.copy()
        end = self.end_point(axes, number)
        turns = args.get("P", 1)
        if turns != int(turns) or turns < 1:
            raise GCodeError(number, f"P (turns) must be a positive integer, got {turns:g}")
        if turns > TURNS_LIMIT:
            raise GCodeError(number, f"P{turns:g} (turns) is beyond the sanity bound of "
                                     f"{TURNS_LIMIT:g} turns")
        scale = self.mm_per_unit()
        a0, b0, a1, b1 = start[i0], start[i1], end[i0], end[i1]
        ccw = code == "G3"
        if "R" in args:
            if offset_letters[i0] in args or offset_letters[i1] in args:
                raise GCodeError(number, "arc with both R and I/J/K")
            ca, cb = self._r_centre(number, args["R"] * scale, (a0, b0), (a1, b1), ccw)
        else:
            if offset_letters[i0] not in args and offset_letters[i1] not in args:
                raise GCodeError(number, f"{code} needs I/J/K or R")
            offsets = (args.get(offset_letters[i0], 0.0) * scale,
                       args.get(offset_letters[i1], 0.0) * scale)
            ca, cb = self._ijk_centre(number, offsets, (a0, b0), (a1, b1))
        t0 = pm.atan2(b0 - cb, a0 - ca)
        t1 = pm.atan2(b1 - cb, a1 - ca)
        if ccw:
            sweep = (t1 - t0) % (2 * math.pi)
        else:
            sweep = -((t0 - t1) % (2 * math.pi))
        if abs(sweep) < 1e-12 or pm.hypot(a1 - a0, b1 - b0) < 1e-9:
            sweep = 2 * math.pi if ccw else -2 * math.pi
            if "R" in args:
                raise GCodeError(number, "R-format arc cannot be a full circle")
        sweep += (turns - 1) * (2 * math.pi if ccw else -2 * math.pi)
        self.check_travel(number, _arc_extremes(start, end, self.plane, (ca, cb), t0, sweep))
        self.pos = end
        plane2 = (i0, i1)
        seg = Arc(start[self.cols], end[self.cols], plane2, (ca, cb), sweep, self.feed, number)
        if not self.has_axis(i2) and abs(end[i2] - start[i2]) > 0:
            raise GCodeError(number, "helical arc needs an axis this machine lacks")
        if self.layout.extra:
            seg.feed = self.feed_of(seg)
        return [seg]

    def _r_centre(self, number, r, p0, p1, ccw):
        """Centre (mm, in the plane) of an R-format arc of signed radius ``r`` (mm)."""
        (a0, b0), (a1, b1) = p0, p1
        chord = pm.hypot(a1 - a0, b1 - b0)
        if chord < 1e-12:
            raise GCodeError(number, "R-format arc with start equal to end "
                                     "(a full circle needs I/J/K)")
        half = chord / 2.0
        tol = RADIUS_TOLERANCE[self.units] * self.mm_per_unit()
        if half > abs(r) + tol:
            raise GCodeError(number, f"arc radius {abs(r):g} mm is too small for a "
                                     f"chord of {chord:g} mm")
        h = math.sqrt(max(r * r - half * half, 0.0))
        ma, mb = (a0 + a1) / 2.0, (b0 + b1) / 2.0
        ua, ub = (a1 - a0) / chord, (b1 - b0) / chord
        # Centre to the left of the chord for a short CCW arc (or a long CW one).
        side = 1.0 if (ccw == (r > 0)) else -1.0
        return ma - side * h * ub, mb + side * h * ua

    def _ijk_centre(self, number, offsets, p0, p1):
        """Centre (mm, in the plane) of a centre-format arc, checked against LinuxCNC's
        radius and spiral tolerances; ``offsets`` (mm) are I J K in the plane's order."""
        (a0, b0), (a1, b1) = p0, p1
        scale = self.mm_per_unit()
        i0, i1, _ = self.plane
        if self.arc_absolute:
            centre = self.to_program(self.pos)
            centre[i0], centre[i1] = offsets
            centre = self.to_machine(centre)
            ca, cb = centre[i0], centre[i1]
        else:
            offsets = self._rotated(offsets)
            ca, cb = a0 + offsets[0], b0 + offsets[1]
        r0 = pm.hypot(a0 - ca, b0 - cb)
        r1 = pm.hypot(a1 - ca, b1 - cb)
        if r0 < RADIUS_TOLERANCE[self.units] * scale:
            raise GCodeError(number, "arc radius is zero (centre at the start point)")
        spiral = SPIRAL_TOLERANCE[self.units] * scale
        err = abs(r1 - r0)
        if err > 100 * spiral or (err > spiral and err / max(r0, r1) > SPIRAL_RELATIVE):
            raise GCodeError(number, f"radius to end of arc ({r1:.6g} mm) differs from "
                                     f"radius to start ({r0:.6g} mm)")
        return ca, cb

    def _rotated(self, xy):
        """An XY vector (mm) of the program frame in machine axes (the active rotation)."""
        if not self.rotation:
            return np.asarray(xy, float)
        return rotate_xy(np.array([xy[0], xy[1], 0.0]), self.rotation)[:2]

    def _nurbs(self, number, code, args):
        """G5.2 collects control points (the plane's two axis words: X Y in G17, X Z in G18,
        Y Z in G19; weight P, order L on the first line); G5.3 closes the block into one
        :class:`nurbs.Nurbs` segment (mm) in that plane, as LinuxCNC master's convert_nurbs."""
        i0, i1, _ = self.plane
        first, second = AXES[i0], AXES[i1]
        if self.nurbs is not None and self.nurbs.plane != self.plane:
            raise GCodeError(number, "plane changed inside a NURBS block (G5.2)")
        if not (self.has_axis(i0) and self.has_axis(i1)):
            raise GCodeError(number, f"{code} in the {first}{second} plane needs an axis this "
                                     f"machine lacks")
        if self.rotation and self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} in the {first}{second} plane in a rotated "
                                     f"coordinate system (G10 L2 R) is not supported")
        if not self.absolute:
            raise GCodeError(number, "NURBS (G5.2) with incremental distances (G91) is not "
                                     "supported")
        extra = set(args) - ({first, second, "P", "L"} if code == "G5.2" else set())
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code}"
                                     + ("" if extra - set(AXES) else " in this plane"))
        if code == "G5.3":
            return self._close_nurbs(number)
        point = f"a NURBS control point needs both {first} and {second}"
        if (first in args) != (second in args):
            raise GCodeError(number, point)
        weight = args.get("P", 1.0)
        if weight <= 0:
            raise GCodeError(number, f"NURBS weight P must be positive, got P{weight:g}")
        if self.nurbs is None:
            order = args.get("L", 3)
            if order != int(order) or order < 2:
                raise GCodeError(number, f"NURBS order L must be a whole number >= 2, got "
                                         f"L{order:g}")
            start = self.program_position()[[i0, i1]]
            self.nurbs = NurbsBlock(number, start, weight if first not in args else 1.0,
                                    int(order), self.plane)
            if first not in args:
                return []
        elif "L" in args:
            raise GCodeError(number, "NURBS order L belongs on the G5.2 line")
        if first not in args:
            raise GCodeError(number, point)
        reason = weight_refusal(weight, self.nurbs.weights)
        if reason is not None:
            raise GCodeError(number, reason)
        self.nurbs.add(np.array([args[first], args[second]]), weight)
        return []

    def _close_nurbs(self, number):
        block, self.nurbs, self.motion = self.nurbs, None, None
        if block is None:
            raise GCodeError(number, "G5.3 without an open NURBS block (G5.2)")
        if len(block.points) < block.order:
            raise GCodeError(number, f"NURBS of order {block.order} needs at least "
                                     f"{block.order} control points, got {len(block.points)}")
        i0, i1, i2 = self.plane
        points = np.zeros((len(block.points), self.width))
        points[:, [i0, i1]] = np.array(block.points) * self.mm_per_unit()
        points = self.to_machine(points)[:, [i0, i1]]
        start = self.pos.copy()
        end = start.copy()
        end[[i0, i1]] = points[-1]
        reach = np.zeros((len(points), self.width))
        reach[:, [i0, i1]], reach[:, i2] = points, end[i2]
        self.check_travel(number, reach)
        self.pos = end
        return [Nurbs(start[self.cols], end[self.cols], (i0, i1), points, block.weights,
                      block.order, self.feed, number)]

    def _spline(self, number, code, args):
        if self.plane != (0, 1, 2):
            raise GCodeError(number, f"{code} is only defined in the XY plane (G17)")
        allowed = set("XY") | ({"I", "J", "P", "Q"} if code == "G5" else {"I", "J"})
        extra = set(args) - allowed
        if extra:
            raise GCodeError(number, f"word {sorted(extra)[0]} is not valid for {code}")
        scale = self.mm_per_unit()
        start = self.pos.copy()
        end = self.end_point({k: v for k, v in args.items() if k in "XY"}, number)
        p0 = start[:2]
        p3 = end[:2]
        if code == "G5":
            if "P" not in args or "Q" not in args:
                raise GCodeError(number, "G5 needs P and Q")
            if "I" in args or "J" in args:
                if "I" not in args or "J" not in args:
                    raise GCodeError(number, "G5 needs both I and J (or neither, after a G5)")
                c1 = p0 + self._rotated((args["I"] * scale, args["J"] * scale))
            elif self.last_spline_pq is not None:
                c1 = p0 - self.last_spline_pq
            else:
                raise GCodeError(number, "G5 needs I and J (no previous G5 to continue)")
            pq = self._rotated((self.word_mm(number, "P", args["P"]),
                                self.word_mm(number, "Q", args["Q"])))
            c2 = p3 + pq
            ctrl = np.array([p0, c1, c2, p3])
            self.last_spline_pq = pq
        else:
            if "I" not in args and "J" not in args:
                raise GCodeError(number, "G5.1 needs I and J")
            c1 = p0 + self._rotated((args.get("I", 0.0) * scale, args.get("J", 0.0) * scale))
            ctrl = np.array([p0, c1, p3])
        self.pos = end
        if np.allclose(ctrl, ctrl[0], atol=1e-12, rtol=0):
            return []
        return [Bezier(start[self.cols], end[self.cols], (0, 1), ctrl, self.feed, number)]


def _arc_extremes(start, end, plane, center, t0, sweep):
    """Start, end and the points where an arc (angles in rad) is extreme along its plane's
    axes: the arc's bounding box (mm), shape (m, 3)."""
    i0, i1, _ = plane
    r = pm.hypot(start[i0] - center[0], start[i1] - center[1])
    lo, hi = sorted((t0, t0 + sweep))
    points = [start, end]
    for k in range(math.ceil(lo / (math.pi / 2)), math.floor(hi / (math.pi / 2)) + 1):
        p = start.copy()
        p[i0] = center[0] + r * pm.cos(k * math.pi / 2)
        p[i1] = center[1] + r * pm.sin(k * math.pi / 2)
        points.append(p)
        if len(points) > 6:
            break
    return np.array(points)

