"""The axes a program names, as LinuxCNC's trivial kinematics has them: X Y Z and U V W linear
(mm), A B C rotary (degrees), each axis its own coordinate.

    layout = AxisLayout(machine)
    layout.width              # 3 on an XYZ machine, else 9: the interpreter's vectors
    layout.cols               # the machine's axes in those vectors (a slice or an index list)
    layout.feed_along(seg, feed_mm_s, feed_deg_s)   # seg.feed by LinuxCNC's feed rule

The interpreter keeps its positions, offsets and home vectors in LinuxCNC's order X Y Z A B C
U V W (``LETTERS``; the #5420-#5428 order), 3 long on a machine of X, Y (and Z) only (then
everything is as it was before the other axes came) and 9 long otherwise; a segment holds the
machine's own axes, in the order the machine file's axes have (config.AXIS_NAMES).

The feed rule (LinuxCNC's emccanon.cc): F applies to the XYZ length of a move where X, Y or
Z moves, else to its UVW length, else to its ABC angle (deg/min; G20 does not scale it). A
segment's ``feed`` is the speed along its own length in the machine's space (every axis its
coordinate: mm and degrees added as numbers, ``Segment.length``) at which that chosen length
is covered at F: feed * length / chosen length. The planner then needs no other notion of
feed: its path-speed limit (constraints.PathSpeed), the increments of feed * T
(interpolate.py) and the time law all work along ``length``, and on a line or an arc (whose
other axes move in proportion to its arc) the ratio is the same at every point, so the XYZ
(or UVW, or ABC) speed is F wherever the path speed is the segment's feed. G93 (inverse
time) is the interpreter's: the whole move takes 1/F minutes, all axes.

Corner tolerance (issue 23): as LinuxCNC's G64 P, the tolerance bounds the XYZ path. On a
machine with an axis beyond X Y Z, each segment carries the machine's axis letters
(``Segment.machine_axes``, set by the interpreter as it emits the stream), so that the corner
smoothers (smooth.py) measure a blend's deviation on X Y Z only (``axis_roles``) while the
other axes follow the blend as it parametrises them, within their own vmax and amax as the
planner keeps every axis. A join where an axis beyond X Y Z reverses (``reverses``), or
where one side barely moves X Y Z, is passed exact: that axis comes to rest there, within
the exact corner's CORNER_TOL (mm or deg). The band stage (band.py) leaves a move of such an
axis as programmed.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import portable_math as pm
from .segments import Arc, Line

#: Axis letters in LinuxCNC's order (the interpreter's vectors, #5420-#5428).
LETTERS = "XYZABCUVW"
#: The rotary axes (degrees): G20 does not scale their words.
ROTARY = frozenset("ABC")
#: A move shorter than this (mm) in X Y Z is not an XYZ move for the feed (LinuxCNC's tiny).
TINY = 1e-7
_GROUPS = ("XYZ", "UVW", "ABC")


class AxisLayout:
    """The machine's axes in the interpreter's vectors: ``width`` (3 or 9), ``index`` (the
    machine axis k is at ``index[k]``), ``cols`` (slice(0, n) where the machine's axes are
    the first n, else the index list), ``letters`` (the machine's axis letters, upper case),
    ``extra`` (whether it has an axis beyond X Y Z)."""

    def __init__(self, machine):
        self.index = [LETTERS.index(a.upper()) for a in machine.axes]
        self.letters = "".join(LETTERS[i] for i in self.index)
        self.extra = max(self.index) >= 3
        self.width = 9 if self.extra else 3
        n = len(self.index)
        self.cols = slice(0, n) if self.index == list(range(n)) else np.array(self.index)
        #: Machine columns of each feed group (X Y Z, U V W, A B C), for the feed rule.
        self.groups = [[k for k, i in enumerate(self.index) if LETTERS[i] in g]
                       for g in _GROUPS]
        #: Per-axis scale of a word in inch (G20): 25.4, 1 for A B C (width long).
        self.inch = np.array([1.0 if LETTERS[i] in ROTARY else 25.4
                              for i in range(self.width)])

    def scales(self, mm_per_unit: float):
        """Machine units (mm, or deg) per program unit of each axis of the vectors: the
        float ``mm_per_unit`` on an XYZ machine, else an array (1 for A B C)."""
        if not self.extra:
            return mm_per_unit
        return self.inch if mm_per_unit != 1.0 else np.ones(self.width)

    def feed_along(self, seg, feed: float, angular: float) -> float:
        """``seg``'s feed (per s along ``seg.length``) for the programmed ``feed`` (mm/s, on
        the XYZ or UVW length) or, for a move of A B C alone, ``angular`` (deg/s): see the
        module's docstring. A segment of X Y Z only keeps ``feed``."""
        if not self.extra or seg.length <= 0.0:
            return feed
        k, chosen = self._chosen(seg)
        if k is None:
            return feed
        given = angular if k == 2 else feed
        if chosen >= seg.length:
            return given
        return given * (seg.length / chosen)

    def _chosen(self, seg):
        """(k, length): the feed group of ``seg`` (0 X Y Z, 1 U V W, 2 A B C; None if it
        moves none) and the length (mm or deg, at most ``seg.length``) its axes travel."""
        for k, group in enumerate(self.groups):
            chosen = _group_length(seg, group)
            if chosen > TINY:
                return k, min(chosen, seg.length)
        return None, 0.0

    def run_in_feed(self, prev, nxt) -> float:
        """The feed (per s along the path) that the end of ``prev`` keeps to before its join
        with ``nxt`` (interpolate.py's run-in, RUN_IN servo periods): ``nxt.feed``, or less
        where at that speed ``prev``'s end would move the axes of ``nxt``'s feed group
        faster than ``nxt``'s programmed feed (``nxt.feed`` times its chosen length over its
        length): that feed over the share of those axes in ``prev``'s end tangent. The servo
        step across the join, and the exact corner's ramp (a blend of the velocities on both
        sides), then move those axes at most at the programmed feed: the norm of a share of
        the velocity is convex. ``nxt.feed`` itself on an XYZ machine."""
        if not self.extra or nxt.length <= 0.0:
            return nxt.feed
        k, chosen = self._chosen(nxt)
        if k is None:
            return nxt.feed
        programmed = nxt.feed * (chosen / nxt.length)
        share = pm.norm(prev.tangent(prev.length)[self.groups[k]])
        if share * nxt.feed <= programmed:
            return nxt.feed
        return programmed / share


def _group_length(seg, cols) -> float:
    """The length (mm or deg) that the axes ``cols`` (machine columns) of ``seg`` travel:
    a line's |delta| over them, an arc's helix with the plane's arc if the plane is theirs."""
    if not cols:
        return 0.0
    if isinstance(seg, Line):
        return pm.norm(seg.delta[cols])
    if isinstance(seg, Arc):
        linear = pm.norm(seg.linear[cols])
        if seg.plane[0] in cols:
            planar = abs(seg.sweep) * 0.5 * (seg.radius + seg.radius_end)
            return pm.hypot(planar, linear)
        return linear
    return math.inf     # splines stay in their XYZ plane (their words are refused otherwise)


@functools.lru_cache(maxsize=64)
def axis_roles(letters: str):
    """(xyz, other): the columns (int arrays, read-only) of X Y Z and of the other axes in a
    segment of a machine of axis ``letters`` (AxisLayout.letters, e.g. "XYZA")."""
    xyz = np.array([k for k, a in enumerate(letters) if a in "XYZ"], dtype=np.intp)
    other = np.array([k for k, a in enumerate(letters) if a not in "XYZ"], dtype=np.intp)
    xyz.flags.writeable = other.flags.writeable = False
    return xyz, other


def roles_of(seg, nxt):
    """``axis_roles`` of the join of ``seg`` and ``nxt`` where either carries
    ``machine_axes`` and moves an axis beyond X Y Z by more than TINY (mm or deg; the band's
    averages leave rounding noise on the axes a run does not move), else None."""
    letters = seg.machine_axes or nxt.machine_axes
    if letters is None:
        return None
    xyz, other = axis_roles(letters)
    for s in (seg, nxt):
        if np.any(np.abs(s.end[other] - s.start[other]) > TINY):
            return xyz, other
    return None


#: Share of a unit tangent below which an axis is taken as still at a join (``reverses``).
STILL = 1e-9


def reverses(t_in, t_out, other) -> bool:
    """Whether an axis of the columns ``other`` turns back at a join of unit tangents
    ``t_in`` and ``t_out``: its direction flips (a blend would cut its turning point), each
    side's share of it over STILL."""
    a, b = t_in[other], t_out[other]
    return bool(np.any(((a > STILL) & (b < -STILL)) | ((a < -STILL) & (b > STILL))))
