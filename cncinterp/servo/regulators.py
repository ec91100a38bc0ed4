"""Discrete regulators of thesis chapter 3 (Table 3.1), and the linear closed loop of one axis.

    reg = proportional_integral_derivative(wc, period, filter_cutoff)
    A, B, C, D = closed_loop(axis, reg, period)     # command r (m) -> table position (m)

A regulator is a state-space block with input w = (error m, measured position m) and output a
table acceleration (m/s^2); the loop turns it into current with each axis's own
J / (Kt pitch), so every gain below is Table 3.1's (A/rad) in table units. SF:
u = wc^2 e - 2 wc x'; PD: u = wc^2 e + 2 wc e'; PID: u = 3 wc^2 e + 3 wc e' + wc^3 int e.
Derivatives are backward differences through a first-order filter (``filter_cutoff``, rad/s);
the integral is the running sum T e.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .plant import AxisPlant, zoh_model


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
    from scipy import linalg  # here: only ZPETC needs it (0.3-0.4 s of CPU to import)

    n = len(A)
    M = np.block([[A, B], [C, D]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    z = linalg.eigvals(M, N)
    return z[np.isfinite(z) & (np.abs(z) < 1e8)]
