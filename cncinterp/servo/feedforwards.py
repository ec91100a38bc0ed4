"""Feedforwards on the reference (thesis 3.1.1, 3.1.2): linear in the reference alone, so
computed per block, vectorised, before the closed loop runs.

    ff = ZpetcPrefilter(plant, regulators)     # or TorqueFeedforward, NoFeedforward
    ff.start(p0)                               # table at rest at p0 (m)
    cmd, acc = ff.apply(ref_ext, m)            # position command (m, 2) m, acceleration
                                               # added to the regulators' (m, 2) m/s^2

``ref_ext`` holds the reference (m) from one tick before the block to ``preview`` ticks after
it (at least 2). ``TFF`` adds the plant's inverse, J x_ref''/pitch + b theta_ref' as current
((3.6) with C_F = 0), here as the table acceleration x_ref'' + (b/J) x_ref' that the loop turns
into current; ``ZPETC`` prefilters each axis's reference with Tomizuka's zero-phase inverse of
the discrete closed loop, which keeps the sampling zero near z = -1 out of the inverse
(NOTES.md). A new kind of feedforward is one class here with ``preview``, ``start`` and
``apply``, named in the controller table (controllers.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .plant import AxisPlant
from .regulators import Regulator, closed_loop, transmission_zeros


def torque_feedforward(ref_ext, m, period, viscous_rate):
    """TFF: the table acceleration (m, 2) m/s^2 that makes the plant follow the reference,
    x_ref'' + (b/J) x_ref' per axis (``viscous_rate`` (2,) 1/s = b/J), from differences of
    ``ref_ext`` (m + 3, 2) m at ``period`` s."""
    r = ref_ext
    acc = (r[3:m + 3] - r[2:m + 2] - r[1:m + 1] + r[0:m]) / (2.0 * period * period)
    vel = (r[2:m + 2] - r[1:m + 1]) / period
    return acc + viscous_rate * vel


class NoFeedforward:
    """The reference is the command; nothing is added."""

    preview = 0

    def __init__(self, plant, regulators):
        pass

    def start(self, p0):
        """Nothing to reset."""

    def apply(self, ref_ext, m):
        """The reference as command (m, 2) m, and zero acceleration (m, 2) m/s^2."""
        return ref_ext[1:m + 1], np.zeros((m, 2))


class TorqueFeedforward(NoFeedforward):
    """TFF: the reference as command, plus ``torque_feedforward``."""

    def __init__(self, plant, regulators):
        self.period = plant.period
        a = plant.arrays()
        self.viscous_rate = a["viscous"] / a["inertia"]

    def apply(self, ref_ext, m):
        return ref_ext[1:m + 1], torque_feedforward(ref_ext, m, self.period,
                                                    self.viscous_rate)


class ZpetcPrefilter(NoFeedforward):
    """ZPETC: each axis's command is its reference through the axis's ``ZpetcFilter``, with the
    filter state carried from block to block (so any chunking gives the same commands)."""

    def __init__(self, plant, regulators):
        self.filters = [zpetc_design(a, r, plant.period)
                        for a, r in zip(plant.axes, regulators[:2], strict=True)]
        self.preview = max(f.preview for f in self.filters)

    def start(self, p0):
        """Filters at rest at the start position ``p0`` (2,) m."""
        self.p0 = np.asarray(p0, float)
        self.zi = [np.zeros(max(len(f.numerator), len(f.denominator)) - 1)
                   for f in self.filters]

    def apply(self, ref_ext, m):
        from scipy import signal  # here: 1.2-1.5 s of CPU to import, for ZPETC only

        cmd = np.empty((m, 2))
        for ax, f in enumerate(self.filters):
            lead = ref_ext[1 + f.delay:, ax] - self.p0[ax]
            adv = np.zeros(m)
            for j, w in enumerate(f.advance):
                adv += w * lead[j:j + m]
            out, self.zi[ax] = signal.lfilter(f.numerator, f.denominator, adv,
                                              zi=self.zi[ax])
            cmd[:, ax] = out + self.p0[ax]
        return cmd, np.zeros((m, 2))


@dataclass(frozen=True)
class ZpetcFilter:
    """Tomizuka's zero-phase error tracking prefilter for one axis.

    With the closed loop T(z^-1) = z^-d K Ba(z^-1) Bu(z^-1) / A(z^-1), Ba holding the zeros
    that can be cancelled (inside the unit circle, positive real part) and Bu the others (the
    sampling zero near -1), the command is
        r(k) = A(z^-1) / (K Ba(z^-1) Bu(1)^2) * Bu(z) y_d(k + d):
    phase zero at every frequency, unit gain at DC, and ``preview`` = d + deg Bu samples of
    the reference ahead."""

    numerator: np.ndarray        # A(z^-1), coefficients of z^0, z^-1, ...
    denominator: np.ndarray      # K Ba(z^-1) Bu(1)^2
    advance: np.ndarray          # Bu(z): weights of y_d(k + d), y_d(k + d + 1), ...
    delay: int                   # d

    @property
    def preview(self) -> int:
        return self.delay + len(self.advance) - 1


def zpetc_design(axis: AxisPlant, regulator: Regulator, period: float) -> ZpetcFilter:
    """The ZPETC prefilter of ``regulator`` on ``axis`` (see :class:`ZpetcFilter`)."""
    A, B, C, D = closed_loop(axis, regulator, period)
    zeros = transmission_zeros(A, B, C, D)
    poles = np.linalg.eigvals(A)
    delay = len(poles) - len(zeros)                # T = K z^-d Ba Bu / A in powers of z^-1
    poles = poles[np.abs(poles) > 1e-12]           # roots at 0 are a factor 1 there
    zeros_nz = zeros[np.abs(zeros) > 1e-12]
    good = (np.abs(zeros_nz) < 1.0 - 1e-9) & (zeros_nz.real > 0.0)
    ba = np.real(np.poly(zeros_nz[good])) if good.any() else np.ones(1)
    bu = np.real(np.poly(zeros_nz[~good])) if (~good).any() else np.ones(1)
    a = np.real(np.poly(poles))
    # K Bu(1)^2 from the loop's DC gain T(1) = K Ba(1) Bu(1) / A(1), computed from the state
    # space (better conditioned than K), so that the prefilter's DC gain is exactly 1 / T(1)
    dc = float((C @ np.linalg.solve(np.eye(len(A)) - A, B))[0, 0])
    scale = a.sum() * bu.sum() * dc / ba.sum()
    # Bu(z^-1) = sum_j bu_j z^-j, so Bu(z) weighs y_d(k + d + j) by bu_j
    return ZpetcFilter(numerator=a, denominator=scale * ba, advance=bu.copy(), delay=delay)
