"""Cutter radius compensation (G41/G42, G41.1/G42.1, G40) as LinuxCNC 2.9's interpreter does
it (interp_convert.cc: convert_straight_comp1/2, convert_arc_comp1/2; interp_queue.cc).

    comp = CutterComp()
    comp.start(line, "left", radius, plane)       # G41: radius (mm), plane axes (i, j)
    out = comp.process(items)                     # programmed Line/Arc and Stops, in order
    comp.cancel(line); out = comp.process([])     # G40: the held move is released
    out = comp.finish(line)                       # program end

A look-ahead stage of one move: the last offset move is held back (LinuxCNC's queue), because
its end point is only known once the next move fixes the corner. Lengths in mm, angles in rad.

The first move after G41/G42 is the entry: a straight move whose end is the programmed end
offset by the radius, perpendicular to the move (an entry arc ends offset along its radius,
its centre moved so that it still starts at the tool). Then each move is offset by the radius to
the left or right of the programmed path (arcs change radius, R +- r). At an outside
(convex) corner an arc of radius r around the programmed corner point is inserted; at an
inside (concave) corner the held move is cut back to where the next offset move starts.
The move after G40 is the exit: from the offset point straight to the programmed end.
All computations are in the plane's own 2D frame: (X, Y) in G17, (Z, X) in G18.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..stream.segments import Arc, Line
from ..stream.items import Stop
from ..stream.errors import GCodeError

#: LinuxCNC's TOLERANCE_CONCAVE_CORNER (rad): below it a corner counts as tangent.
CORNER_TOLERANCE = 0.05
#: LinuxCNC's TOLERANCE_EQUAL: a cosine below it makes the entry arc's centre undefined.
TOLERANCE_EQUAL = 0.0001
_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi


def _unit(angle):
    return np.array([pm.cos(angle), pm.sin(angle)])


def _angle(v):
    return pm.atan2(v[1], v[0])


def sweep_of(p1, center, turn, p2, tol=0.0):
    """Signed swept angle (rad) from ``p1`` to ``p2`` (2D, mm) around ``center`` with
    ``turn`` full or partial turns (positive counter-clockwise), as LinuxCNC's find_turn:
    equal start and end angles (within ``tol`` rad) make a full turn."""
    a, b = _angle(p1 - center), _angle(p2 - center)
    if turn > 0:
        if b <= a + tol:
            b += _TWO_PI
        return b - a + (turn - 1) * _TWO_PI
    if a <= b + tol:
        a += _TWO_PI
    return b - a + (turn + 1) * _TWO_PI


def arc_turns(sweep):
    """LinuxCNC's ``turn`` of an arc of ``sweep`` rad: +-1 for up to one turn, +-P for P."""
    n = 1 + int(math.floor((abs(sweep) - 1e-9) / _TWO_PI))
    return n if sweep > 0 else -n


class _Move:
    """A held offset move: ``end`` (mm, all axes), ``src`` the programmed segment (feed, line,
    rapid, blend). Lines keep ``direction`` (2D) for the gouging test; arcs ``center``
    (2D, mm), ``turn`` and ``original`` (the programmed sweep, rad; 0 for a corner arc)."""

    def __init__(self, end, src, direction=None, center=None, turn=0, original=0.0,
                 rapid=False):
        self.end, self.src, self.direction = end, src, direction
        self.center, self.turn, self.original = center, turn, original
        self.rapid = rapid

    @property
    def is_arc(self):
        return self.center is not None


class CutterComp:
    """The compensation stage: ``side`` ("left" for G41, "right" for G42, None off),
    ``radius`` (mm), ``plane`` (in-plane axis indices). See the module docstring."""

    def __init__(self):
        self.side = None
        self.radius = 0.0
        self.plane = (0, 1)
        self.first = True                # the next move is the entry move
        self.arc_not_allowed = False     # the move after G40 must be straight
        self.queue = []                  # held _Move and Stop items
        self.endpoint = None             # start (2D) of the last held move: gouging test
        self.cur = None                  # offset (tool) position, all axes (mm)
        self.prog = None                 # programmed position, all axes (mm)
        self.tool = None                 # end of the last segment given out (mm)
        self._pending = []

    @property
    def active(self):
        return self.side is not None and self.radius > 0.0

    # -- modal ---------------------------------------------------------------------------
    def start(self, line, side, radius, plane):
        """G41/G42: ``side`` "left"/"right", ``radius`` (mm, a negative one swaps sides)."""
        if self.side is not None:
            raise GCodeError(line, "Cannot turn cutter radius comp on when on")
        if radius < 0:
            side, radius = ("right" if side == "left" else "left"), -radius
        self.side, self.radius, self.plane = side, float(radius), tuple(plane)
        self.first = True

    def cancel(self, line):
        """G40: release the held moves (their ends stay); the next move is the exit."""
        if self.active and not self.first:
            self._pending.extend(self._flush_to(self._xy(self.cur), line))
            self.arc_not_allowed = True
        self._pending.extend(self._dequeue())
        self.side, self.radius, self.first = None, 0.0, True

    def finish(self, line):
        """Program end: G40 and everything held."""
        self.cancel(line)
        out, self._pending = self._pending, []
        return out

    # -- the stream ----------------------------------------------------------------------
    def process(self, items):
        """Offset segments and Stops (in order) for programmed ``items``."""
        out, self._pending = self._pending, []
        for item in items:
            if isinstance(item, Stop):
                (self.queue if self.queue else out).append(item)
            elif self.active:
                out.extend(self._compensated(item))
            else:
                out.extend(self._plain(item))
        return out

    def _plain(self, seg):
        """Compensation off: the exit move starts where the offset path ended."""
        if self.arc_not_allowed and not isinstance(seg, Line):
            raise GCodeError(seg.line, "The move just after exiting cutter compensation mode "
                                       "must be straight, not an arc")
        if isinstance(seg, Line):
            self.arc_not_allowed = False
            # (lists: np.array_equal's checks cost more than the rest of a plain line)
            if self.tool is not None and self.tool.tolist() != seg.start.tolist():
                seg = _copy_attrs(Line(self.tool, seg.end, seg.feed, seg.line, seg.rapid), seg)
        self.tool = seg.end
        return [seg] if seg.length > 1e-12 else []

    def _compensated(self, seg):
        if isinstance(seg, Line):
            return self._straight_entry(seg) if self.first else self._straight(seg)
        if isinstance(seg, Arc):
            return self._arc_entry(seg) if self.first else self._arc(seg)
        raise GCodeError(seg.line, "Cannot convert spline with cutter radius compensation")

    # -- plane helpers -------------------------------------------------------------------
    def _xy(self, v):
        return np.array([v[self.plane[0]], v[self.plane[1]]])

    def _with(self, v, xy):
        out = np.array(v, float)
        out[self.plane[0]], out[self.plane[1]] = xy
        return out

    @property
    def _gamma(self):
        """Angle from the direction of motion to the tool side (rad)."""
        return _HALF_PI if self.side == "left" else -_HALF_PI

    def _inside(self, turn):
        """LinuxCNC's TOOL_INSIDE_ARC: the tool is on the centre's side of an arc."""
        return (self.side == "left" and turn > 0) or (self.side == "right" and turn < 0)

    def _front(self):
        return next((m for m in self.queue if isinstance(m, _Move)), None)

    # -- straight moves ------------------------------------------------------------------
    def _straight_entry(self, seg):
        """The entry move: end offset by r perpendicular to the move (convert_straight_comp1)."""
        c, p = self._xy(seg.start), self._xy(seg.end)
        if pm.norm(p - c) <= self.radius:
            raise GCodeError(seg.line, "Length of cutter compensation entry move is not greater "
                                       "than the tool radius")
        normal = _unit(_angle(p - c) + self._gamma)
        self.endpoint = c
        if self.tool is None:
            self.tool = seg.start
        end = self._with(seg.end, p + self.radius * normal)
        # LinuxCNC records the normal as this move's direction for the gouging test.
        self.queue.append(_Move(end, seg, direction=normal, rapid=seg.rapid))
        self.first = False
        self.cur, self.prog = end, seg.end
        return []

    def _straight(self, seg):
        """A line after the entry: corner with the held move, then the offset line."""
        c, op, p = self._xy(self.cur), self._xy(self.prog), self._xy(seg.end)
        out = []
        if np.array_equal(p, op):            # no motion in the plane
            end = self._with(seg.end, c)
            self.queue.append(_Move(end, seg, direction=np.zeros(2), rapid=seg.rapid))
        else:
            theta, alpha = _angle(c - op), _angle(p - op)
            if self.side == "left":
                theta += _TWO_PI if theta < alpha else 0.0
                beta = theta - alpha - _HALF_PI
            else:
                alpha += _TWO_PI if alpha < theta else 0.0
                beta = alpha - theta - _HALF_PI
            normal = _unit(alpha + self._gamma)
            out = self._line_corner(seg, beta, theta, op + self.radius * normal, c)
            end = self._with(seg.end, p + self.radius * normal)
            self.queue.append(_Move(end, seg, direction=p - op, rapid=seg.rapid))
        self.cur, self.prog = end, seg.end
        return out

    def _line_corner(self, seg, beta, theta, mid, c):
        """The corner before a line: an arc (convex), a cut-back (concave) or nothing."""
        small, front = CORNER_TOLERANCE, self._front()
        concave = beta < -small or beta > math.pi + small or (
            beta > math.pi - small and front is not None and front.is_arc
            and not self._inside(front.turn))
        if not concave and beta > small:
            out = self._flush_to(c, seg.line)
            corner = self._with(self.cur, mid)
            if seg.rapid:
                self.queue.append(_Move(corner, seg, direction=np.zeros(2), rapid=True))
            else:
                self.queue.append(_Move(corner, seg, center=self._xy(self.prog),
                                        turn=-1 if self.side == "left" else 1))
            out += self._dequeue()
            self.endpoint = mid
            return out
        if not concave:
            out = self._dequeue()
            self.endpoint = c
            return out
        if front is None or not front.is_arc:
            half = (beta + math.pi) / 2.0
            if half == 0.0:
                raise GCodeError(seg.line, "Zero degree inside corner is invalid for cutter "
                                           "compensation")
            retreat = self.radius / pm.tan(half)
            return self._flush_to(c + retreat * _unit(theta + self._gamma), seg.line)
        return self._flush_to(self._arc_line_corner(seg, front), seg.line)

    def _arc_line_corner(self, seg, prev):
        """Concave arc -> line: where the held (offset) arc meets the offset line."""
        r, op = self.radius, self._xy(self.prog)
        old = pm.norm((prev.center - self._xy(prev.end)))
        base = _angle(self._xy(seg.end) - op)
        theta = base + _HALF_PI if prev.turn > 0 else base - _HALF_PI
        phi = _angle(prev.center - op)
        inside = self._inside(prev.turn)
        d = (old + r if inside else old - r) * pm.cos(theta - phi)
        ratio = (d - r if inside else d + r) / old
        if abs(ratio) > 1.0:
            raise GCodeError(seg.line, "Arc to straight motion makes a corner the compensated "
                                       "tool can't fit in without gouging")
        turn_sign = 1.0 if (prev.turn > 0) != inside else -1.0
        return prev.center + old * _unit(turn_sign * pm.acos(ratio) + theta + math.pi)

    # -- arcs ----------------------------------------------------------------------------
    def _arc_entry(self, seg):
        """An arc as the entry move (convert_arc_comp1): the end is offset by r along the
        radius; the new arc runs from the tool to it, its centre on that radius."""
        r, c = self.radius, self._xy(seg.start)
        center, end = np.asarray(seg.center, float), self._xy(seg.end)
        if pm.norm(end - c) <= r:
            raise GCodeError(seg.line, "Radius of cutter compensation entry arc is not greater "
                                       "than the tool radius")
        turn = arc_turns(seg.sweep)
        inside = self._inside(turn)
        if inside and pm.norm(center - end) <= r:
            raise GCodeError(seg.line, "Tool radius not less than arc radius with comp")
        toward = center - end if inside else end - center
        end = end + r * _unit(_angle(toward))
        half_chord = pm.norm((c - end)) / 2.0
        to_center = _angle(center - end)
        cos_a = pm.cos(_angle(c - end) - to_center)
        if abs(cos_a) < TOLERANCE_EQUAL:
            raise GCodeError(seg.line, "Tool radius not less than arc radius with comp")
        new_center = end + (half_chord / cos_a) * _unit(to_center)
        if self.tool is None:
            self.tool = seg.start
        self.endpoint = None                 # LinuxCNC sets no end point: no gouging test
        new_end = self._with(seg.end, end)
        self.queue.append(_Move(new_end, seg, center=new_center, turn=turn,
                                original=sweep_of(c, new_center, turn, end)))
        self.first = False
        self.cur, self.prog = new_end, seg.end
        return []

    def _arc(self, seg):
        """An arc after the entry (convert_arc_comp2): radius R -+ r, corner before it."""
        r, op, c = self.radius, self._xy(self.prog), self._xy(self.cur)
        center, end = np.asarray(seg.center, float), self._xy(seg.end)
        turn = arc_turns(seg.sweep)
        arc_radius = pm.norm((center - end))
        theta = _angle(c - op) - self._gamma
        delta = _angle(center - op)
        alpha = delta - _HALF_PI if turn > 0 else delta + _HALF_PI
        beta = theta - alpha if self.side == "left" else alpha - theta
        if beta > 1.5 * math.pi:
            beta -= _TWO_PI
        elif beta < -_HALF_PI:
            beta += _TWO_PI
        inside = self._inside(turn)
        if inside:
            if arc_radius <= r:
                raise GCodeError(seg.line, f"Tool radius not less than arc radius with comp "
                                           f"(tool radius {r:g} mm, arc radius "
                                           f"{arc_radius:g} mm)")
            gamma = _angle(center - end)
        else:
            gamma = _angle(end - center)
            delta += math.pi
        new_end = self._with(seg.end, end + r * _unit(gamma))
        out = self._arc_corner(seg, beta, theta, delta, center, arc_radius, turn, c)
        self.queue.append(_Move(new_end, seg, center=center, turn=turn,
                                original=sweep_of(op, center, turn, end)))
        self.cur, self.prog = new_end, seg.end
        return out

    def _arc_corner(self, seg, beta, theta, delta, center, arc_radius, turn, c):
        """The corner before an arc: a cut-back (concave), an arc (convex) or nothing."""
        small, front, op = CORNER_TOLERANCE, self._front(), self._xy(self.prog)
        if beta < -small or beta > math.pi + small or (
                abs(beta - math.pi) < small and not self._inside(turn)):
            if front is None or not front.is_arc:
                mid = self._line_arc_corner(seg, beta, theta, center, arc_radius, turn)
            else:
                mid = self._arc_arc_corner(seg, front, center, arc_radius, turn)
            return self._flush_to(mid, seg.line)
        out = self._dequeue()
        if beta > small:
            mid = op + self.radius * _unit(delta)
            self.queue.append(_Move(self._with(self.cur, mid), seg, center=op,
                                    turn=-1 if self.side == "left" else 1))
            out += self._dequeue()
            self.endpoint = mid
        else:
            self.endpoint = c
        return out

    def _line_arc_corner(self, seg, beta, theta, center, arc_radius, turn):
        """Concave line -> arc: where the held offset line meets the offset arc."""
        r = self.radius
        across = arc_radius * pm.sin(beta - _HALF_PI)
        if self._inside(turn):
            dist, toward = arc_radius - r, across + r
        else:
            dist, toward = arc_radius + r, across - r
        ratio = toward / dist
        if abs(ratio) > 1.0:
            raise GCodeError(seg.line, "Arc move in concave corner cannot be reached by the "
                                       "tool without gouging")
        s = pm.asin(ratio) if turn > 0 else -pm.asin(ratio)
        angle = theta + s if self._inside(turn) else theta + math.pi - s
        return center + dist * _unit(angle)

    def _arc_arc_corner(self, seg, prev, center, arc_radius, turn):
        """Concave arc -> arc: where the two offset circles cross."""
        old = pm.norm((prev.center - self._xy(prev.end)))
        new = arc_radius - self.radius if self._inside(turn) else arc_radius + self.radius
        apart = pm.norm((prev.center - center))
        if old == 0.0 or apart == 0.0:
            raise GCodeError(seg.line, "Arc to arc motion is invalid because the arcs have "
                                       "the same center")
        a = (old * old + apart * apart - new * new) / (2.0 * old * apart)
        if abs(a) > 1.0:
            raise GCodeError(seg.line, "Arc to arc motion makes a corner the compensated tool "
                                       "can't fit in without gouging")
        pullback = pm.acos(a)
        toward = _angle(center - prev.center)
        sign = 1.0 if (turn > 0) == self._inside(prev.turn) else -1.0
        return prev.center + old * _unit(toward + sign * pullback)

    # -- the queue -----------------------------------------------------------------------
    def _flush_to(self, xy, line):
        """LinuxCNC's move_endpoint_and_flush: move the held moves' ends to ``xy`` (2D, mm),
        refusing a move that would turn back (gouging), and give everything out."""
        for m in self.queue:
            if not isinstance(m, _Move):
                continue
            if self.endpoint is None:
                pass
            elif m.is_arc:
                swept = sweep_of(self.endpoint, m.center, m.turn, xy)
                if m.original and abs(swept) > abs(m.original) + 0.001:
                    raise GCodeError(line, "Arc move in concave corner cannot be reached by "
                                           "the tool without gouging")
            elif pm.dot(m.direction, xy - self.endpoint) < 0.0:
                kind = "traverse" if m.rapid else "feed"
                raise GCodeError(line, f"Straight {kind} in concave corner cannot be reached "
                                       f"by the tool without gouging")
            m.end = self._with(m.end, xy)
        out = self._dequeue()
        self.endpoint = xy
        return out

    def _dequeue(self):
        """The held items as segments (mm) and Stops, each move from the last one's end."""
        out = []
        for m in self.queue:
            if not isinstance(m, _Move):
                out.append(m)
                continue
            start = m.end.copy() if self.tool is None else self.tool
            src = m.src
            if m.is_arc:
                sweep = sweep_of(self._xy(start), m.center, m.turn, self._xy(m.end), tol=1e-9)
                seg = Arc(start, m.end, self.plane, m.center, sweep, src.feed, src.line)
            else:
                seg = Line(start, m.end, src.feed, src.line, rapid=m.rapid)
            self.tool = m.end
            if seg.length > 1e-12:
                out.append(_copy_attrs(seg, src))
        self.queue = []
        return out


def _copy_attrs(seg, src):
    """The programmed segment's corner tolerance, merge band and jerk mode on its offset
    segment."""
    seg.blend, seg.jerk = src.blend, src.jerk
    if hasattr(src, "merge"):
        seg.merge = src.merge
    return seg


_COMP_CODES = {"G41": "left", "G42": "right", "G41.1": "left", "G42.1": "right"}
_CYCLE_CODES = {"G73", "G81", "G82", "G83", "G85", "G86", "G89"}
# Codes LinuxCNC refuses while compensation is on, with its message.
_REFUSED_WHILE_ON = {
    **{c: "Cannot use G28 or G30 with cutter radius comp" for c in ("G28", "G30")},
    **{c: "Cannot change axis offsets with cutter radius comp"
       for c in ("G52", "G92", "G92.1", "G92.2", "G92.3")},
    "G53": "Cannot use G53 with cutter radius comp",
    "M6": "Cannot change tools with cutter radius compensation on",
    **{c: "Cannot convert spline with cutter radius compensation"
       for c in ("G5", "G5.1", "G5.2", "G5.3")},
}


def comp_block(comp, interp, block):
    """The cutter compensation words of one block (after its plane is set): G40 releases,
    G41/G42 (D a tool of ``interp.tools``, its diameter) and G41.1/G42.1 (D the diameter,
    program units) start; what LinuxCNC refuses with compensation on is refused."""
    number, names = block.line, [*block.g, *block.m]
    if "G40" in names:
        comp.cancel(number)
    code = next((n for n in block.g if n in _COMP_CODES), None)
    if code is not None:
        if interp.plane[:2] not in ((0, 1), (2, 0)):
            raise GCodeError(number, "cutter radius compensation is only possible in the XY "
                                     "(G17) and XZ (G18) planes")
        comp.start(number, _COMP_CODES[code], _comp_radius(interp, block, code),
                   interp.plane[:2])
    if comp.side is None:
        return
    if tuple(interp.plane[:2]) != comp.plane:
        raise GCodeError(number, "Cannot change planes with cutter radius compensation on")
    for name in names:
        if name in _REFUSED_WHILE_ON:
            raise GCodeError(number, _REFUSED_WHILE_ON[name])
    motion = next((n for n in block.g if n in _CYCLE_CODES), interp.motion)
    if motion in _CYCLE_CODES and (set(block.g) & _CYCLE_CODES or set(block.words) & set("XYZ")):
        raise GCodeError(number, f"canned cycle {motion} with cutter radius compensation on: "
                                 f"cancel it with G40 first")


def _comp_radius(interp, block, code):
    """Tool radius (mm; negative swaps the side) for G41/G42/G41.1/G42.1."""
    number, d = block.line, block.words.get("D")
    if code.endswith(".1"):
        if d is None:
            raise GCodeError(number, f"{code} with no D word")
        return d * interp.mm_per_unit() / 2.0
    if d is not None and d != int(d):
        raise GCodeError(number, f"{code} requires D word to be a whole number")
    if d is not None and d < 0:
        raise GCodeError(number, "Negative D word tool radius index used")
    tool = interp.tool if d is None else int(d)
    entry = interp.tools.get(tool)
    if entry is None:
        raise GCodeError(number, f"cutter radius compensation {code} D{tool}: tool {tool} is "
                                 f"not in the machine file's [tools] table (its diameter) nor in "
                                 f"a --tool-table file")
    return entry.diameter / 2.0
