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
rounded to 2 pi / encoder_counts rad. The parameters and the ``[plant]`` table's reading live in
``cncinterp.plant_table`` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from ..plant_table import (DEFAULT_BANDWIDTH, DEFAULT_DERIVATIVE_FILTER, QUADRATURE, TABLE_3_2,
                           AxisPlant, Plant, load_plant, plant_from_dict)

__all__ = ["DEFAULT_BANDWIDTH", "DEFAULT_DERIVATIVE_FILTER", "QUADRATURE", "TABLE_3_2",
           "AxisPlant", "Plant", "encoder_angle", "load_plant", "plant_from_dict", "step_axis",
           "zoh_model"]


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
