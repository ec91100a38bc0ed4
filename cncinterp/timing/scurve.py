"""The time-optimal rest-to-rest motion along a line with speed, acceleration and jerk limits.

    curve = SCurve.rest_to_rest(length, vmax, amax, jmax)   # mm, mm/s, mm/s^2, mm/s^3
    curve.duration                                         # s
    s = curve.positions(t)                                 # path position (mm) at times t (s)

The motion from rest to rest over ``length`` in least time: the jerk at +jmax, 0 or -jmax
in seven phases (jerk up, constant acceleration, jerk down, cruise, and the mirror image),
each phase as long as the limits allow; the phases of constant acceleration or cruise drop
out where the move is too short to reach amax or vmax. This is the profile Ruckig computes
for one degree of freedom from rest to rest (benchmarks/jerk_references.py compares). Its
speed, acceleration and jerk stay within the limits at every instant, so its samples at any
period keep every finite difference within them too (a divided difference is a mean of the
derivative). Only + - * / and square and cube roots (portable_math) are used: the same
numbers on every CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import portable_math as pm


@dataclass(frozen=True)
class SCurve:
    """A symmetric rest-to-rest profile: jerk phases of ``tj`` s, constant acceleration
    ``ta`` s at ``accel`` mm/s^2, cruise ``tv`` s at ``speed`` mm/s, over ``length`` mm,
    jerk ``jerk`` mm/s^3."""

    tj: float
    ta: float
    tv: float
    accel: float
    speed: float
    jerk: float
    length: float

    @classmethod
    def rest_to_rest(cls, length, vmax, amax, jmax):
        """The least-time profile over ``length`` (mm) within ``vmax``, ``amax``, ``jmax``."""
        v, a, j, L = float(vmax), float(amax), float(jmax), float(length)
        if v * j >= a * a:                       # reaching v takes the whole amax
            d_acc = 0.5 * v * (v / a + a / j)
        else:
            d_acc = v * math.sqrt(v / j)
        if 2.0 * d_acc > L:                      # too short for v: the highest peak speed
            b = a * a / j
            v = 0.5 * (-b + math.sqrt(b * b + 4.0 * a * L))
            if v < b:                            # nor amax: jerk phases only
                v = pm.power(0.5 * L, 2.0 / 3.0) * pm.power(j, 1.0 / 3.0)
            d_acc = L / 2.0
        if v * j >= a * a:
            tj, ta, ap = a / j, v / a - a / j, a
        else:
            tj = math.sqrt(v / j)
            ta, ap = 0.0, j * tj
        tv = max((L - 2.0 * d_acc) / v, 0.0)
        return cls(tj, max(ta, 0.0), tv, ap, v, j, L)

    @property
    def ramp(self) -> float:
        """Duration (s) of the speed-up, 2 tj + ta."""
        return 2.0 * self.tj + self.ta

    @property
    def duration(self) -> float:
        return 2.0 * self.ramp + self.tv

    def _speed_up(self, tau):
        """Path position (mm) at ``tau`` s into the speed-up (arrays, 0 <= tau <= ramp)."""
        tj, ta, ap, j = self.tj, self.ta, self.accel, self.jerk
        s1, v1 = j * tj * tj * tj / 6.0, 0.5 * j * tj * tj
        out = j * tau * tau * tau / 6.0
        mid = (tau > tj) & (tau <= tj + ta)
        u = tau[mid] - tj
        out[mid] = s1 + v1 * u + 0.5 * ap * u * u
        late = tau > tj + ta
        r = self.ramp - tau[late]                # time left to the top speed
        top = self.speed * self.ramp * 0.5       # the distance of the whole speed-up
        out[late] = top - self.speed * r + j * r * r * r / 6.0
        return out

    def positions(self, t) -> np.ndarray:
        """Path position (mm) at the times ``t`` (s; clipped to the motion)."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        out = np.empty_like(t)
        up = t <= self.ramp
        out[up] = self._speed_up(t[up])
        down = t >= self.ramp + self.tv
        out[down] = self.length - self._speed_up(self.duration - t[down])
        cruise = ~up & ~down
        out[cruise] = 0.5 * self.speed * self.ramp + self.speed * (t[cruise] - self.ramp)
        return out
