"""The table model: exact motion between samples, friction, the [plant] table."""

import math

import numpy as np
import pytest
from scipy import integrate, signal

from cncinterp.config import MachineError, machine_from_dict
from cncinterp.simulate.plant import AxisPlant, load_plant, plant_from_dict, step_axis, zoh_model

T = 4e-5


def test_defaults_are_table_3_2():
    plant = plant_from_dict({}, T)
    x, y = plant.axes
    assert (x.inertia, y.inertia) == (4.4205e-4, 4.7736e-4)
    for a in (x, y):
        assert (a.pitch, a.kt, a.resistance, a.i_max, a.u_max) == (1.01e-3, 0.463, 4.5, 5, 110)
        assert (a.coulomb, a.viscous, a.encoder_counts) == (0.0, 0.0, 4000)   # 1000 lines
    assert plant.bandwidth == 126.0
    # NOTES.md: Kt Imax pitch / Jx = 5.29 m/s^2
    assert x.peak_acceleration == pytest.approx(5.29, abs=0.005)


def test_every_key_is_settable_and_zero_where_it_means_off():
    table = {"bandwidth": 94.0, "derivative_filter": 0.0,
             "x": {"inertia": 1e-3, "pitch": 2e-3, "kt": 0.5, "back_emf": 0.4,
                   "resistance": 3.0, "i_max": 8.0, "u_max": 48.0, "coulomb": 0.0,
                   "viscous": 0.0, "encoder_counts": 0},
             "y": {"coulomb": 0.02, "viscous": 1e-4, "encoder_counts": 4000}}
    plant = plant_from_dict(table, T)
    assert plant.bandwidth == 94.0 and plant.derivative_filter == 0.0
    x, y = plant.axes
    assert x == AxisPlant(1e-3, 2e-3, 0.5, 0.4, 3.0, 8.0, 48.0, 0.0, 0.0, 0)
    assert x.encoder_step == 0.0
    assert (y.coulomb, y.viscous, y.encoder_counts) == (0.02, 1e-4, 4000)
    assert y.encoder_step == pytest.approx(2 * math.pi / 4000)


def test_encoder_lines_are_decoded_in_quadrature():
    """Issue 8.18: Table 3.2's "1000 line encoders" give 4000 counts per revolution."""
    plant = plant_from_dict({"x": {"encoder_lines": 1000}, "y": {"encoder_counts": 1000}}, T)
    x, y = plant.axes
    assert (x.encoder_counts, y.encoder_counts) == (4000, 1000)
    assert x.encoder_step == pytest.approx(2 * math.pi / 4000)
    assert plant_from_dict({"x": {"encoder_lines": 0}}, T).axes[0].encoder_step == 0.0


@pytest.mark.parametrize("table, message", [
    ({"gain": 1}, "plant.gain"),
    ({"x": {"mass": 1}}, "plant.x.mass"),
    ({"z": {}}, "plant.z"),
    ({"x": {"inertia": 0.0}}, "plant.x.inertia"),
    ({"y": {"coulomb": -1.0}}, "plant.y.coulomb"),
    ({"x": {"encoder_counts": 10.5}}, "plant.x.encoder_counts"),
    ({"x": {"encoder_lines": 10.5}}, "plant.x.encoder_lines"),
    ({"y": {"encoder_lines": -1}}, "plant.y.encoder_lines"),
    ({"x": {"encoder_lines": 1000, "encoder_counts": 4000}}, "not both"),
    ({"x": {"kt": "big"}}, "plant.x.kt"),
    ({"bandwidth": -3.0}, "plant.bandwidth"),
])
def test_bad_plant_keys_are_named(table, message):
    with pytest.raises(MachineError, match=message.replace(".", r"\.")):
        plant_from_dict(table, T)


def test_machine_file_plant_table_reaches_the_simulator():
    machine = machine_from_dict({"servo_period": T, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0}},
        "plant": {"bandwidth": 50.0, "y": {"coulomb": 0.01}}})
    plant = load_plant(machine)
    assert plant.bandwidth == 50.0 and plant.axes[1].coulomb == 0.01
    assert plant.period == T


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
