"""The biaxial table (thesis 3.1, Table 3.2): per axis a current amplifier, a DC motor and a
ball screw, simulated exactly between servo samples.

    plant = load_plant(machine)             # from the machine file's [plant] table
    plant.axes[0].inertia                    # kg m^2

SI units inside the plant, as the thesis writes them: motor angle theta (rad), table position
x = pitch * theta (m), current (A), torque (N m), voltage (V). Each axis obeys

    J theta'' = Kt i - b theta' - friction(theta', Kt i)

with the current i held constant over a servo period (zero-order hold). ``step_axis``
integrates this in closed form, including the instants where Coulomb friction makes the motor
stop and stick, so there is no Euler step at any servo rate. The amplifier delivers the
commanded current clipped to +-i_max and to what the supply voltage allows against the back-EMF,
|R i + Ke theta'| <= u_max (evaluated at the sample instant; the amplifier's own current loop
is taken as ideal, as in the thesis). The position the controller sees is the encoder's count,
rounded to 2 pi / encoder_counts rad.

An axis with ``resonance_hz`` is flexible (``flexible_model``): the motor side (rotor and
screw, with the encoder) and the load side (table and tool) joined by a spring-damper, the
total inertia unchanged; the table position, and every error measured on it, is then the
load side's. The parameters and the ``[plant]`` table's reading live in
``cncinterp.machine.plant_table`` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from ..machine.plant_table import (DEFAULT_BANDWIDTH, DEFAULT_DERIVATIVE_FILTER, QUADRATURE,
                                   TABLE_3_2, AxisPlant, Plant, load_plant, plant_from_dict)

__all__ = ["DEFAULT_BANDWIDTH", "DEFAULT_DERIVATIVE_FILTER", "QUADRATURE", "TABLE_3_2",
           "AxisPlant", "Plant", "encoder_angle", "flexible_matrices", "flexible_model",
           "load_plant", "plant_from_dict", "step_axis", "step_flexible", "zoh_model"]


def flexible_matrices(axis: AxisPlant):
    """The continuous two-mass model of a flexible axis: (A (4, 4), B (4,)) with
    state' = A state + B torque, state = (theta_m rad, omega_m rad/s, twist rad, twist rate
    rad/s), twist = theta_l - theta_m, and the motor torque Kt i (N m) as input.

    The total inertia J (``inertia``, at the motor) is split into the motor side
    J_m = (1 - s) J and the load side J_l = s J (s = ``load_share``, the load's inertia
    referred to the motor through the screw), joined by a spring k and a damper c; viscous
    friction b acts on the motor side, as the screw's bearings:

        J_m theta_m'' = Kt i - b theta_m' + k twist + c twist'
        J_l theta_l'' = -(k twist + c twist')

    ``resonance_hz`` f is the coupled (free-free) resonance, the peak of the response from
    torque to motor speed: with the reduced inertia mu = J_m J_l / J = s (1 - s) J,
    k = mu (2 pi f)^2 and c = 2 zeta mu (2 pi f), zeta = ``damping``, so that the twist obeys
    twist'' + 2 zeta w twist' + w^2 twist = -(Kt i - b theta_m') / J_m, w = 2 pi f. (The
    anti-resonance, the load ringing against a locked motor, is f sqrt(1 - s).) The load side's
    position is pitch (theta_m + twist)."""
    inertia, share = axis.inertia, axis.load_share
    j_motor = (1.0 - share) * inertia
    w = 2.0 * math.pi * axis.resonance_hz
    reduced = share * (1.0 - share) * inertia
    k, c, b = reduced * w * w, 2.0 * axis.damping * reduced * w, axis.viscous
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, -b / j_motor, k / j_motor, c / j_motor],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, b / j_motor, -w * w, -2.0 * axis.damping * w]])
    B = np.array([0.0, 1.0 / j_motor, 0.0, -1.0 / j_motor])
    return A, B


def flexible_model(axis: AxisPlant, period: float):
    """Exact zero-order-hold discretisation of ``flexible_matrices`` over ``period`` (s),
    the torque held: (Phi (4, 4), Gamma (4,)) with state_{k+1} = Phi state_k + Gamma torque.
    The motion does not depend on theta_m itself, so Phi's first column is set to (1, 0, 0, 0)
    exactly (``step_flexible`` adds theta_m unscaled). Computed once per run (scipy's expm of
    the augmented matrix), not per tick."""
    from scipy.linalg import expm

    A, B = flexible_matrices(axis)
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = A * period, B * period
    e = expm(aug)
    phi, gamma = e[:4, :4].copy(), e[:4, 4].copy()
    phi[:, 0] = (1.0, 0.0, 0.0, 0.0)
    return phi, gamma


@kernel
def step_flexible(theta, omega, twist, rate, torque, phi, gamma):
    """Advance a flexible axis by one period with the motor torque (N m) held: ``phi`` and
    ``gamma`` from ``flexible_model``. Returns (theta_m rad, omega_m rad/s, twist rad, twist
    rate rad/s)."""
    d_theta = gamma[0] * torque + phi[0, 1] * omega + phi[0, 2] * twist + phi[0, 3] * rate
    new_omega = gamma[1] * torque + phi[1, 1] * omega + phi[1, 2] * twist + phi[1, 3] * rate
    new_twist = gamma[2] * torque + phi[2, 1] * omega + phi[2, 2] * twist + phi[2, 3] * rate
    new_rate = gamma[3] * torque + phi[3, 1] * omega + phi[3, 2] * twist + phi[3, 3] * rate
    return theta + d_theta, new_omega, new_twist, new_rate


def zoh_model(axis: AxisPlant, period: float):
    """Exact zero-order-hold discretisation of one linear axis (no friction, ideal sensor) with
    the commanded table acceleration u (m/s^2) as input: state (x m, v m/s), returns (A, B)
    with state_{k+1} = A state_k + B u_k."""
    a = axis.viscous / axis.inertia
    phi1, phi2 = _phi(a, period)
    A = np.array([[1.0, phi1], [0.0, math.exp(-a * period)]])
    B = np.array([phi2, phi1])
    return A, B


@kernel
def encoder_angle(theta, step):
    """The motor angle (rad) the encoder reports: ``theta`` rounded to the count ``step``
    (rad; 0 = ideal sensor)."""
    if step > 0.0:
        return step * math.floor(theta / step + 0.5)
    return theta


@kernel
def _phi(a, t):
    """phi1 = (1 - e^{-a t}) / a and phi2 = (t - phi1) / a, with their limits as a -> 0."""
    x = a * t
    if x < 1e-3:
        phi1 = t * (1.0 - x / 2.0 + x * x / 6.0 - x * x * x / 24.0)
        phi2 = t * t * (0.5 - x / 6.0 + x * x / 24.0 - x * x * x / 120.0)
    else:
        phi1 = -math.expm1(-x) / a
        phi2 = (t - phi1) / a
    return phi1, phi2


@kernel
def _advance(theta, omega, accel, a, t):
    """Exact motion for time t (s) under constant acceleration term ``accel`` (rad/s^2) and
    viscous rate a = b/J (1/s): theta'' = accel - a theta'."""
    phi1, phi2 = _phi(a, t)
    return theta + omega * phi1 + accel * phi2, omega * math.exp(-a * t) + accel * phi1


@kernel
def step_axis(theta, omega, torque, inertia, viscous, coulomb, period):
    """Advance one axis by ``period`` (s) with the motor torque (N m) held constant, exactly:
    Coulomb friction opposes the motion, and at standstill holds the motor as long as
    |torque| <= coulomb. Returns (theta rad, omega rad/s)."""
    a = viscous / inertia
    left = period
    for _ in range(4):                 # a sign change or a stick can happen at most once each
        if omega == 0.0:
            if abs(torque) <= coulomb:
                return theta, 0.0
            net = torque - coulomb * (1.0 if torque > 0.0 else -1.0)
        else:
            net = torque - coulomb * (1.0 if omega > 0.0 else -1.0)
        acc = net / inertia
        if omega != 0.0 and acc * omega < 0.0:
            # decelerating: does the motor come to rest within the time left?
            if a * left < 1e-12:
                t0 = -omega / acc
            else:
                ratio = 1.0 - omega * a / acc       # > 1 when decelerating
                t0 = math.log(ratio) / a
            if t0 < left:
                theta, _ = _advance(theta, omega, acc, a, t0)
                omega = 0.0
                left -= t0
                continue
        return _advance(theta, omega, acc, a, left)
    return theta, omega
