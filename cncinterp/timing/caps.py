"""Path-speed caps of the nominal interpolation (mm/s), apart from where its knots lie.

    caps = SpeedCaps(machine, budget)       # budget: path.budget.ToleranceBudget
    caps.path_speed(seg)                    # the feed, capped where a servo chord would sag
    caps.flank(seg_in, seg_out)             # an exact corner's flank (mm) and speed cap
    caps.at_knots(seg, s, s_prev)           # the cap of each increment ending at s (mm)

A cap bounds the speed at which the servo samples stay within the budget's sags: a servo
period's chord on a curve within ``budget.servo_sag``, the samples on an exact corner's
blend within ``budget.corner_sag``. ``SpeedCaps`` keeps the figures of the last few
segments it was asked about (``RECENT``; the interpolator looks at two at a time), in a
table of its own: nothing is stored on the segments.
"""

from __future__ import annotations

import math

import numpy as np

from .. import portable_math as pm
from ..path.budget import ToleranceBudget
from ..path.parabola import Parabola, Trimmed
from ..stream.segments import Arc, Segment, turn_angle
from .knot_windows import CURVED_EDGE_SHARE, EDGE_SHARE

#: Turns smaller than this (rad) are treated as smooth joins.
SMOOTH_TURN = 1e-7
#: Bisection steps of a blend's local sag cap: within 1/64 of the span between the safe
#: speed and the next (router star 1.431 -> 1.406 s, 0f536ca).
SAG_BISECTIONS = 6
#: Segments whose figures ``SpeedCaps`` keeps: the interpolator asks about the segment it
#: holds back and the one after it.
RECENT = 4
#: Flanks shorter than this (um, times 1 / sin(theta/2)) make a smooth join: the corner is
#: cut by less than 0.2 nm (span flank sin(theta/2) / 4 <= 1e-10 mm, span <= 1.75).
SMOOTH_FLANK_UM = 4e-7


def sag_speed(curvature, period: float, sag: float, circle=False):
    """Path speed (mm/s) at which one servo period's chord l of a curve of (largest)
    ``curvature`` (1/mm; a float or an array) sags by ``sag`` (mm): l^2 curvature / 8 on a
    circle; on another curve the chord may span its sharpest bend, where l^2 curvature / 4
    bounds the sag. The servo samples, and the ramps between them, then stay within it."""
    share = 8.0 if circle else 4.0
    return np.sqrt(share * sag / curvature) / period


def ramp_span(seg_in, seg_out) -> float:
    """How many flank times the ramp of an exact corner spans, 2 - s (kinds.WIDE): s =
    CURVED_EDGE_SHARE where either leg is curved (the corner is then WIDE + CURVED), else
    EDGE_SHARE."""
    curved = seg_in.curvature > 0 or seg_out.curvature > 0
    return 2.0 - (CURVED_EDGE_SHARE if curved else EDGE_SHARE)


def accel_along(t, amax) -> float:
    """The path acceleration (mm/s^2) the axis limits ``amax`` allow along the unit tangent
    ``t``."""
    t = np.abs(t)
    return float(np.min(np.where(t > 1e-12, amax / np.maximum(t, 1e-300), np.inf)))


class SpeedCaps:
    """The caps of one plan's segments on ``machine`` within ``budget``."""

    def __init__(self, machine, budget: ToleranceBudget):
        self.machine, self.budget = machine, budget
        self.period = machine.servo_period
        self._recent: dict = {}        # id(seg) -> (seg, path speed, end figures or None)

    def _entry(self, seg):
        entry = self._recent.get(id(seg))
        if entry is None or entry[0] is not seg:
            if len(self._recent) >= RECENT:
                del self._recent[next(iter(self._recent))]    # the oldest
            entry = self._recent[id(seg)] = [seg, self._own_speed(seg), None]
        return entry

    def base_speed(self, seg: Segment) -> float:
        """The feed (mm/s), or for G0 the fastest speed the rapid limits allow."""
        if not seg.rapid:
            return seg.feed
        t = np.abs(seg.tangent(0.0))
        with np.errstate(divide="ignore"):
            limits = np.where(t > 1e-12, self.machine.rapid / np.maximum(t, 1e-300), np.inf)
        return float(np.min(limits))

    def _own_speed(self, seg: Segment) -> float:
        speed = self.base_speed(seg)
        if seg.curvature > 0:
            circle = isinstance(seg.base if isinstance(seg, Trimmed) else seg, Arc)
            speed = min(speed, sag_speed(seg.curvature, self.period, self.budget.servo_sag,
                                         circle=circle))
        return speed

    def path_speed(self, seg: Segment) -> float:
        """Nominal path speed (mm/s): ``base_speed``, capped on a curved segment so that a
        servo period's chord sags by at most the budget's ``servo_sag`` where the segment is
        most curved."""
        return self._entry(seg)[1]

    def local(self, seg: Segment, s0, s1) -> np.ndarray:
        """Path speed caps (mm/s) over the spans [s0, s1] of ``seg`` (mm; arrays): on a blend
        (parabola.Parabola, whose curvature is known along it) the sag cap of the largest
        curvature within one servo period's chord of the span, elsewhere ``path_speed``. A
        chord near a knot then runs at no more than the caps on both sides allow, each of
        which covers it."""
        speed = self.path_speed(seg)
        if not isinstance(seg, Parabola):
            return np.full(np.size(s0), speed)
        base = self.base_speed(seg)
        if speed >= base:
            return np.full(np.size(s0), speed)     # the apex's cap already allows the feed
        s0, s1 = np.atleast_1d(s0), np.atleast_1d(s1)
        period, sag = self.period, self.budget.servo_sag

        def cap(speed):
            """The sag cap over each span widened by the chord ``speed`` T (mm/s)."""
            reach = speed * period
            kappa = seg.curvature_between(np.maximum(s0 - reach, 0.0),
                                          np.minimum(s1 + reach, seg.length))
            return np.minimum(sag_speed(np.maximum(kappa, 1e-300), period, sag), base)
        # A speed c is safe where c <= cap(c): the chords it makes stay on the spans it
        # covers. cap() falls as the speed rises, so the safe speeds are those below its
        # fixed point; cap(base) is one, and bisection towards cap(cap(base)) finds a higher.
        lo = cap(base)
        hi = np.maximum(cap(lo), lo)
        for _ in range(SAG_BISECTIONS):
            mid = 0.5 * (lo + hi)
            safe = mid <= cap(mid)
            lo, hi = np.where(safe, mid, lo), np.where(safe, hi, mid)
        return lo

    def ends(self, seg: Segment) -> tuple:
        """Path speed caps (mm/s) at the start and the end of ``seg`` (``local``), and the
        curvatures (1/mm) there (a curve's bound, a blend's own)."""
        entry = self._entry(seg)
        if entry[2] is None:
            speed = entry[1]
            if isinstance(seg, Parabola):
                if speed < self.base_speed(seg):
                    at = np.array([0.0, seg.length])
                    caps = self.local(seg, at, at)
                else:
                    caps = (speed, speed)      # local's where the apex's cap allows the feed
                kappa = seg.end_curvatures()
            else:
                caps = (speed, speed)
                kappa = (seg.curvature, seg.curvature)
            entry[2] = (float(caps[0]), float(caps[1]), float(kappa[0]), float(kappa[1]))
        return entry[2]

    def at_knots(self, seg, s, s_prev=0.0) -> np.ndarray:
        """``local`` over the increments that end at the knots ``s`` (m,) mm of ``seg`` (the
        first from ``s_prev`` mm)."""
        if isinstance(seg, Parabola) and self.path_speed(seg) < self.base_speed(seg):
            starts = np.empty(len(s))
            starts[0] = s_prev
            starts[1:] = s[:-1]
            return self.local(seg, starts, s)
        return np.full(len(s), self.path_speed(seg))

    def flank(self, seg_in, seg_out):
        """Length (mm) of the increments that flank a corner between ``seg_in`` and
        ``seg_out``, and the highest path speed (mm/s) at which the servo samples pass the
        corner's blend within the budget (inf for a smooth join)."""
        t_in, t_out = seg_in.tangent(seg_in.length), seg_out.tangent(0.0)
        theta = turn_angle(t_in, t_out)
        if theta < SMOOTH_TURN:
            return 0.0, np.inf
        period, budget = self.period, self.budget
        span = ramp_span(seg_in, seg_out)    # flank times in the corner's ramp
        flank = 4.0 * budget.corner / (span * pm.sin(0.5 * theta))
        # No longer than what the corner needs to be passed at the feed (per-axis Delta-w <=
        # A W, W = span * flank / v), but at least a servo period at the feed, so that the
        # blend spans a servo sample.
        v = min(self.path_speed(seg_in), self.path_speed(seg_out))
        need = float(np.max(v * v * np.abs(t_out - t_in) / self.machine.amax)) / span
        flank = min(flank, max(need, v * period, 1e-9))
        for seg in (seg_in, seg_out):
            flank = min(flank, 0.5 * seg.length)
            if seg.curvature > 0:
                flank = min(flank, math.sqrt(8.0 * budget.chord / seg.curvature))
        if flank <= SMOOTH_FLANK_UM / max(pm.sin(0.5 * theta), 1e-300) * 1e-3:
            return 0.0, np.inf
        # The chords between servo samples on the blend (curvature 2 sin(theta/2) / (span
        # flank)) must sag by corner_sag at most.
        bend = 2.0 * pm.sin(0.5 * theta) / (span * flank)
        # A servo period's chord that jumps the whole blend cuts the corner by (v T / 2)
        # sin(theta/2) at most: that too stays within corner_sag.
        jump = 2.0 * budget.corner_sag / (period * pm.sin(0.5 * theta))
        return flank, min(sag_speed(bend, period, budget.corner_sag), jump)

    def join_speed(self, seg_in, seg_out, flank, corner_speed, amin) -> float:
        """Estimated path speed (mm/s) at which the path passes the join of ``seg_in`` and
        ``seg_out``: the lower feed, the corner's speed cap, what the axes' accelerations
        allow over the corner's flanks (``flank`` mm; the velocity change v * |t_out - t_in|
        over about (2 - s) flank / v), and the centripetal limit of a curved neighbour
        (``amin``: the smallest axis limit, mm/s^2). It sets how finely the knots next to
        the join are spaced (interpolate._end_grid), not the speed itself."""
        _, cap_in, _, kappa_in = self.ends(seg_in)
        cap_out, _, kappa_out, _ = self.ends(seg_out)
        v = min(cap_in, cap_out, corner_speed)
        amax = self.machine.amax
        if flank > 0:
            turn = np.abs(seg_out.tangent(0.0) - seg_in.tangent(seg_in.length))
            span = ramp_span(seg_in, seg_out)
            v = min(v, math.sqrt(span * float(np.min(amax / np.maximum(turn, 1e-300))) * flank))
        for kappa in (kappa_in, kappa_out):
            if kappa > 0:
                v = min(v, math.sqrt(amin / kappa))
        return v
