"""The table model: exact motion between samples, friction (the [plant] table is
tests/test_plant_table.py)."""

import math

import numpy as np
import pytest
from scipy import integrate, signal

from cncinterp.servo.plant import AxisPlant, step_axis, zoh_model

T = 4e-5


def test_zoh_model_matches_scipy_discretisation():
    axis = AxisPlant(viscous=2e-3)
    a = axis.viscous / axis.inertia
    A, B = zoh_model(axis, T)
    Ad, Bd, *_ = signal.cont2discrete((np.array([[0, 1], [0, -a]]), np.array([[0], [1]]),
                                       np.eye(2), np.zeros((2, 1))), T, method="zoh")
    np.testing.assert_allclose(A, Ad, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(B, Bd[:, 0], rtol=1e-9)


def _reference_motion(theta, omega, torque, J, b, tc, t_end):
    """High-accuracy integration with an event at every velocity zero (stick or reverse)."""
    t = 0.0
    while t < t_end:
        if omega == 0.0:
            if abs(torque) <= tc:
                return theta, 0.0
            s = math.copysign(1.0, torque)
        else:
            s = math.copysign(1.0, omega)

        def rhs(_, x, s=s):
            return [x[1], (torque - b * x[1] - tc * s) / J]

        def stop(_, x):
            return x[1]
        stop.terminal = True
        stop.direction = -s           # the speed falling through zero, not leaving it
        sol = integrate.solve_ivp(rhs, (t, t_end), [theta, omega], events=stop, rtol=1e-12,
                                  atol=1e-15, method="DOP853")
        theta, omega = sol.y[0, -1], sol.y[1, -1]
        if sol.status != 1:
            break
        t = sol.t_events[0][0]
        theta, omega = sol.y_events[0][0][0], 0.0
    return theta, omega


@pytest.mark.parametrize("omega0, torque, coulomb, viscous", [
    (0.0, 0.3, 0.0, 0.0),          # free double integrator
    (50.0, -0.4, 0.05, 0.0),       # braking through zero speed into reverse
    (20.0, 0.02, 0.05, 0.0),       # friction above the torque: slides to rest and sticks
    (-30.0, 0.2, 0.03, 2e-3),      # viscous and Coulomb, reversal
    (0.0, 0.01, 0.05, 1e-3),       # at rest below breakaway: stays
])
def test_step_is_exact_against_fine_integration(omega0, torque, coulomb, viscous):
    J, period = 4.4205e-4, 0.05    # a long step, so that sign changes happen inside it
    theta, omega = step_axis(1.0, omega0, torque, J, viscous, coulomb, period)
    ref_theta, ref_omega = _reference_motion(1.0, omega0, torque, J, viscous, coulomb, period)
    assert theta == pytest.approx(ref_theta, abs=1e-9)
    assert omega == pytest.approx(ref_omega, abs=1e-7)


def test_many_short_steps_equal_one_long_one_without_friction():
    J, torque = 4.4205e-4, 0.1
    theta, omega = 0.0, 3.0
    for _ in range(1000):
        theta, omega = step_axis(theta, omega, torque, J, 1e-3, 0.0, T)
    one = step_axis(0.0, 3.0, torque, J, 1e-3, 0.0, 1000 * T)
    assert theta == pytest.approx(one[0], rel=1e-11)
    assert omega == pytest.approx(one[1], rel=1e-11)
