"""Position controllers of thesis chapter 3: regulators, the frame they act in, feedforward.

    ctrl = CONTROLLERS["tff-csc-pid"]
    ctrl.frame, ctrl.regulators, ctrl.feedforward

A controller is three choices, so a new one is one more entry in ``CONTROLLERS``:

- **frame**: where the errors are measured and the regulators act.
  ``AXES`` (CSC): one regulator per axis on the axis error E = r - x.
  ``TANGENT_NORMAL`` (TC, thesis 3.3): one regulator on the tangential error t.E and one on the
  contour error n.E, t the unit tangent of the reference and n = t turned +90 deg; their
  outputs are turned back to the axes. TC+PD and TC+PID use the named regulator in both
  directions: that is what makes the thesis's TC+PD worse than CSC+PD on the circle (a PD
  across the path has a steady error under the constant centripetal acceleration) and its
  TC+PID as good as LCCC+SF.
  ``CROSS_COUPLED`` (CCC, Koren 1980, thesis (3.7)-(3.9)): the axis regulators plus a contour
  regulator on n.E (the linear-contour estimate), its output added along n.
  ``CROSS_COUPLED_CIRCLE`` (LCCC): as CCC, with the contour error measured to the osculating
  circle of the reference (centre from the reference's own velocity and acceleration, so the
  part program's radius is not needed) and the correction along the circle's radius through
  the actual point: the exact contour error linearised about the actual position. This follows
  the variable-gain cross-coupling of Koren and Lo, "Variable-gain cross-coupling controller
  for contouring", CIRP Annals 40(1):371-374, 1991; the thesis's ref. [62] (Rahaman et al.)
  does not say more than that LCCC needs no radius of curvature.
- **regulators**: discrete linear state-space blocks, input w = (error, measured position)
  and output a table acceleration (m/s^2); the loop turns it into current with each axis's own
  J / (Kt pitch), so every gain below is Table 3.1's (A/rad) in table units. SF:
  u = wc^2 e - 2 wc x'; PD: u = wc^2 e + 2 wc e'; PID: u = 3 wc^2 e + 3 wc e' + wc^3 int e.
  Derivatives are backward differences through a first-order filter (``derivative_filter``);
  the integral is the running sum T e.
- **feedforward** on the reference: ``TFF`` adds the plant's inverse, J x_ref''/pitch + b
  theta_ref' as current (3.1.1, (3.6) with C_F = 0); ``ZPETC`` prefilters each axis's reference
  with Tomizuka's zero-phase inverse of the discrete closed loop (3.1.2), which keeps the
  sampling zero near z = -1 out of the inverse (NOTES.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from .plant import AxisPlant, zoh_model

# frames (codes shared with the compiled loop in simulate.py)
AXES = 0
TANGENT_NORMAL = 1
CROSS_COUPLED = 2
CROSS_COUPLED_CIRCLE = 3

# feedforward
NO_FEEDFORWARD = "none"
TFF = "tff"
ZPETC = "zpetc"


@dataclass(frozen=True)
class Regulator:
    """x_{k+1} = A x_k + B w_k, u_k = C x_k + D w_k with w = (error m, measured position m)
    and u a table acceleration (m/s^2)."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def initial_state(self, w0) -> np.ndarray:
        """State at rest with the constant input ``w0`` (integrators empty)."""
        n = len(self.A)
        x, *_ = np.linalg.lstsq(np.eye(n) - self.A, self.B @ np.asarray(w0, float), rcond=None)
        return x


def pid_family(name, kp, kd, ki, period, filter_cutoff, derivative_of_measurement=False):
    """u = kp e + ki sum(T e) + kd d, d the filtered backward difference of e (or of -x when
    ``derivative_of_measurement``, as state feedback takes velocity from the encoder).

    d_k = (tau d_{k-1} + s_k - s_{k-1}) / (T + tau), tau = 1 / filter_cutoff (0: no filter).
    State (s_{k-1}, d_{k-1}[, sum up to k-1])."""
    tau = 1.0 / filter_cutoff if filter_cutoff > 0 else 0.0
    alpha, beta = tau / (period + tau), 1.0 / (period + tau)
    src = np.array([0.0, -1.0]) if derivative_of_measurement else np.array([1.0, 0.0])
    err = np.array([1.0, 0.0])
    A = np.array([[0.0, 0.0, 0.0], [-beta, alpha, 0.0], [0.0, 0.0, 1.0]])
    B = np.vstack([src, beta * src, period * err])
    C = np.array([-kd * beta, kd * alpha, ki])
    D = kp * err + kd * beta * src + ki * period * err
    keep = slice(0, 3 if ki else 2)               # no integrator state without ki
    return Regulator(name, A[keep, keep], B[keep], C[keep], D)


def state_feedback(wc, period, filter_cutoff):
    """SF of Table 3.1: Kp = wc^2 J/Kt on the error, Kd = 2 wc J/Kt on the measured velocity."""
    return pid_family("sf", wc**2, 2 * wc, 0.0, period, filter_cutoff, True)


def proportional_derivative(wc, period, filter_cutoff):
    """PD of Table 3.1: Kp = wc^2 J/Kt, Kd = 2 wc J/Kt, both on the error."""
    return pid_family("pd", wc**2, 2 * wc, 0.0, period, filter_cutoff)


def proportional_integral_derivative(wc, period, filter_cutoff):
    """PID of Table 3.1: Kp = 3 wc^2 J/Kt, Kd = 3 wc J/Kt, Ki = wc^3 J/Kt: a triple pole at
    -wc."""
    return pid_family("pid", 3 * wc**2, 3 * wc, wc**3, period, filter_cutoff)


def contour_pid(wc, period, filter_cutoff):
    """The cross-coupled contour regulator: PID with Kp = 2 wc^2, Kd = wc, Ki = wc^3 so that,
    on top of the axes' SF loops, the dynamics normal to a straight path are (s + wc)^3, the
    PID's triple pole (the thesis gives no gains for it)."""
    return pid_family("contour-pid", 2 * wc**2, wc, wc**3, period, filter_cutoff)


SF, PD, PID = state_feedback, proportional_derivative, proportional_integral_derivative


@dataclass(frozen=True)
class Controller:
    """A named controller: frame, one regulator builder per channel, feedforward."""

    name: str
    frame: int
    regulators: tuple
    feedforward: str
    description: str

    def build(self, plant):
        """The regulators for ``plant`` (its bandwidth, period and derivative filter)."""
        return [r(plant.bandwidth, plant.period, plant.derivative_filter)
                for r in self.regulators]


_CONTROLLERS = [
    Controller("csc-sf", AXES, (SF, SF), NO_FEEDFORWARD, "axis state feedback"),
    Controller("csc-pd", AXES, (PD, PD), NO_FEEDFORWARD, "axis PD"),
    Controller("csc-pid", AXES, (PID, PID), NO_FEEDFORWARD, "axis PID"),
    Controller("ccc-sf", CROSS_COUPLED, (SF, SF, contour_pid), NO_FEEDFORWARD,
               "axis SF + Koren's cross-coupled contour PID (linear contour)"),
    Controller("lccc-sf", CROSS_COUPLED_CIRCLE, (SF, SF, contour_pid), NO_FEEDFORWARD,
               "axis SF + cross-coupled contour PID on the osculating circle"),
    Controller("tc-pd", TANGENT_NORMAL, (PD, PD), NO_FEEDFORWARD,
               "PD along and across the path"),
    Controller("tc-pid", TANGENT_NORMAL, (PID, PID), NO_FEEDFORWARD,
               "PID along and across the path"),
    Controller("tff-csc-pd", AXES, (PD, PD), TFF, "torque feedforward + axis PD"),
    Controller("tff-csc-pid", AXES, (PID, PID), TFF, "torque feedforward + axis PID"),
    Controller("tff-tc-pid", TANGENT_NORMAL, (PID, PID), TFF,
               "torque feedforward + PID along and across the path"),
    Controller("zpetc-csc-sf", AXES, (SF, SF), ZPETC, "ZPETC prefilter + axis SF"),
    Controller("zpetc-csc-pd", AXES, (PD, PD), ZPETC, "ZPETC prefilter + axis PD"),
    Controller("zpetc-csc-pid", AXES, (PID, PID), ZPETC, "ZPETC prefilter + axis PID"),
]
CONTROLLERS = {c.name: c for c in _CONTROLLERS}


def get_controller(name: str) -> Controller:
    """The controller called ``name``; an unknown name raises KeyError listing the valid
    ones."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; choose one of "
                       f"{', '.join(CONTROLLERS)}") from None


def closed_loop(axis: AxisPlant, regulator: Regulator, period: float):
    """Discrete state-space (A, B, C, D) from the position command r (m) to the table position
    (m) of one axis under ``regulator``: exact ZOH plant, ideal encoder, no friction and no
    current limit (the linear loop the ZPETC inverts and the tests compare with)."""
    Ap, Bp = zoh_model(axis, period)
    Cp = np.array([1.0, 0.0])
    Gr = np.array([1.0, 0.0])                      # w = Gr r + Gx xp
    Gx = np.array([[-1.0, 0.0], [1.0, 0.0]])
    Ac, Bc, Cc, Dc = regulator.A, regulator.B, regulator.C, regulator.D
    top = np.hstack([Ap + np.outer(Bp, Dc @ Gx), np.outer(Bp, Cc)])
    bottom = np.hstack([Bc @ Gx, Ac])
    A = np.vstack([top, bottom])
    B = np.concatenate([Bp * (Dc @ Gr), Bc @ Gr])[:, None]
    C = np.concatenate([Cp, np.zeros(len(Ac))])[None, :]
    return A, B, C, np.zeros((1, 1))


def transmission_zeros(A, B, C, D):
    """Finite zeros of a single-input single-output state-space model: the generalised
    eigenvalues of its Rosenbrock pencil (better conditioned than the roots of the transfer
    function's numerator when poles cluster near z = 1, as they do at 25 kHz)."""
    n = len(A)
    M = np.block([[A, B], [C, D]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    z = linalg.eigvals(M, N)
    return z[np.isfinite(z) & (np.abs(z) < 1e8)]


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
