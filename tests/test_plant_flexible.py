"""The flexible axis (servo/plant.py's two-mass model): exact against an integration of
its equations, the resonance and damping it is given, a stiff spring as the rigid table, and
its keys checked (the rigid plant's bytes are tests/test_simulate_identity.py)."""

import math

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import integrate

from cncinterp.cli import main
from cncinterp.machine.checks import MachineError
from cncinterp.servo.plant import (AxisPlant, flexible_model, plant_from_dict, step_axis,
                                   step_flexible)

from .conftest import SAMPLES
from .servo import linear_plant, simulate

T = 4e-5
J = 4.4205e-4


def _axis(f=60.0, zeta=0.05, share=0.5, viscous=0.0):
    return AxisPlant(inertia=J, viscous=viscous, resonance_hz=f, damping=zeta,
                     load_share=share)


def _torque_step(axis, torque, seconds, period=T):
    """Motor and load angles (rad) at each period from rest under a held torque (N m)."""
    phi, gamma = flexible_model(axis, period)
    n = round(seconds / period)
    theta, omega, twist, rate = 0.0, 0.0, 0.0, 0.0
    motor, load = np.empty(n + 1), np.empty(n + 1)
    motor[0] = load[0] = 0.0
    for k in range(n):
        theta, omega, twist, rate = step_flexible(theta, omega, twist, rate, torque, phi, gamma)
        motor[k + 1], load[k + 1] = theta, theta + twist
    return motor, load


def _ringing(axis, torque, seconds):
    """The load's motion about the centre of mass's (torque t^2 / 2J, no friction) and about
    its static lag there, (1 - s) times the static twist -torque / (J_m w^2): the residual
    vibration (rad) at each period."""
    _, load = _torque_step(axis, torque, seconds)
    t = np.arange(len(load)) * T
    static = -torque / (axis.inertia * (2 * math.pi * axis.resonance_hz) ** 2)
    return load - torque * t ** 2 / (2 * axis.inertia) - static


def test_step_is_exact_against_fine_integration_of_the_two_masses():
    """The equations of motion written out per mass (not the model's matrices), k and c from
    the coupled resonance, integrated finely, agree with the exact steps."""
    axis = _axis(f=45.0, zeta=0.1, share=0.3, viscous=2e-3)
    jm, jl = 0.7 * J, 0.3 * J
    mu = jm * jl / J
    w = 2 * math.pi * 45.0
    k, c, b, torque = mu * w * w, 2 * 0.1 * mu * w, 2e-3, 0.4

    def rhs(_, x):
        spring = k * (x[0] - x[2]) + c * (x[1] - x[3])
        return [x[1], (torque - b * x[1] - spring) / jm, x[3], spring / jl]

    period, steps = 1e-3, 60
    sol = integrate.solve_ivp(rhs, (0, period * steps), [0.0, 0.0, 0.0, 0.0], rtol=1e-12,
                              atol=1e-15, method="DOP853", t_eval=[period * steps])
    motor, load = _torque_step(axis, torque, period * steps, period)
    assert motor[-1] == pytest.approx(sol.y[0, -1], rel=1e-9)
    assert load[-1] == pytest.approx(sol.y[2, -1], rel=1e-9)


@pytest.mark.parametrize("f", [40.0, 80.0, 250.0])
def test_a_torque_step_rings_the_load_at_the_resonance(f):
    """Zero crossings of the residual vibration: the damped resonance f sqrt(1 - zeta^2),
    within 0.5 % of the given frequency."""
    zeta = 0.02
    r = _ringing(_axis(f=f, zeta=zeta), 0.5, 8.0 / f)
    t = np.arange(len(r)) * T
    i = np.flatnonzero(np.signbit(r[1:]) != np.signbit(r[:-1]))
    crossings = t[i] - r[i] * T / (r[i + 1] - r[i])          # linear interpolation
    measured = (len(crossings) - 1) / (2 * (crossings[-1] - crossings[0]))
    assert measured == pytest.approx(f * math.sqrt(1 - zeta ** 2), rel=5e-3)
    assert measured == pytest.approx(f, rel=5e-3)


@pytest.mark.parametrize("zeta", [0.01, 0.05, 0.2])
def test_the_damping_ratio_shows_in_the_decay(zeta):
    """Logarithmic decrement over the positive peaks: zeta within 2 %."""
    f = 60.0
    r = _ringing(_axis(f=f, zeta=zeta), 0.5, 3.0 / f)
    peaks = np.array([np.max(r[int(n / f / T):int((n + 1) / f / T)]) for n in range(3)])
    decrement = math.log(peaks[0] / peaks[2]) / 2
    measured = decrement / math.sqrt(4 * math.pi ** 2 + decrement ** 2)
    assert measured == pytest.approx(zeta, rel=2e-2)


def test_the_total_inertia_is_the_rigid_axis_and_a_stiff_spring_moves_as_it_does():
    """The centre of mass moves as the rigid axis at any stiffness; at 2 kHz the load stays
    within a few nm of the rigid axis's position after 0.2 s of full torque."""
    rigid = (0.0, 0.0)
    for _ in range(5000):
        rigid = step_axis(rigid[0], rigid[1], 2.3, J, 0.0, 0.0, T)
    motor, load = _torque_step(_axis(f=2000.0, zeta=0.05, share=0.5), 2.3, 0.2)
    assert 0.5 * (motor[-1] + load[-1]) == pytest.approx(rigid[0], rel=1e-11)
    assert abs(load[-1] - rigid[0]) * 1.01e-3 < 5e-8      # m


def _corner_reference():
    """Two 10 mm legs, along X then along Y, each from rest to rest at 100 mm/s and
    5000 mm/s^2 (a trapezoid of 0.12 s), sampled at T (mm)."""
    t = np.arange(0.0, 0.12, T)
    v, a, length = 100.0, 5000.0, 10.0
    ramp = v / a
    s = np.where(t < ramp, 0.5 * a * t ** 2, v * t - v * ramp / 2)
    s = np.where(t > 0.12 - ramp, length - 0.5 * a * np.maximum(0.12 - t, 0.0) ** 2, s)
    leg = np.minimum(s, length)
    return np.concatenate([np.column_stack([leg, 0 * leg]),
                           np.column_stack([0 * leg + length, leg])])


@pytest.mark.parametrize("f, bound_um", [(1000.0, 0.35), (4000.0, 0.025)])
def test_a_stiff_spring_approaches_the_rigid_table_in_closed_loop(f, bound_um):
    """The tool under tff-csc-pid, ideal sensor: within ``bound_um`` of the rigid table's
    position at every tick (the deflection a / ((1 - s) w^2) falls as 1 / f^2: 0.25 um at
    1 kHz and 5 m/s^2), its largest contour error as close to the rigid table's; at 80 Hz the
    tool is far off."""
    ref = _corner_reference()
    rigid, rigid_summary = simulate(linear_plant(), "tff-csc-pid", ref, settle=0.02)
    flex = {"resonance_hz": f, "damping": 0.05, "load_share": 0.5}
    stiff, summary = simulate(linear_plant(**flex), "tff-csc-pid", ref, settle=0.02)
    gap = np.max(np.abs(stiff["pos"] - rigid["pos"])) * 1e6      # um
    assert 0.0 < gap < bound_um
    assert abs(summary["max_contour_error_mm"] - rigid_summary["max_contour_error_mm"]) \
        < 1e-3 * bound_um
    soft, _ = simulate(linear_plant(**dict(flex, resonance_hz=80.0)), "tff-csc-pid", ref,
                       settle=0.02)
    assert np.max(np.abs(soft["pos"] - rigid["pos"])) * 1e6 > 100 * gap


@pytest.mark.parametrize("axis, message", [
    ({"resonance_hz": 50.0}, "plant.x.damping: missing"),
    ({"damping": 0.05, "load_share": 0.5}, "plant.x.resonance_hz: missing"),
    ({"resonance_hz": 0.0, "damping": 0.05, "load_share": 0.5}, "plant.x.resonance_hz"),
    ({"resonance_hz": 50.0, "damping": -0.1, "load_share": 0.5}, "plant.x.damping"),
    ({"resonance_hz": 50.0, "damping": 1.0, "load_share": 0.5}, "plant.x.damping"),
    ({"resonance_hz": 50.0, "damping": 0.05, "load_share": 1.0}, "plant.x.load_share"),
    ({"resonance_hz": 50.0, "damping": 0.05, "load_share": 0.0}, "plant.x.load_share"),
    ({"resonance_hz": "fast", "damping": 0.05, "load_share": 0.5}, "plant.x.resonance_hz"),
    ({"resonance_hz": 50.0, "damping": 0.05, "load_share": 0.5, "coulomb": 0.1},
     "plant.x.coulomb"),
])
def test_bad_flexible_keys_are_named(axis, message):
    with pytest.raises(MachineError, match=message.replace(".", r"\.")) as err:
        plant_from_dict({"x": axis}, T)
    assert err.value.key == message.split(":")[0]


def test_a_bad_flexible_key_is_one_line_from_the_command(tmp_path):
    machine = tmp_path / "m.toml"
    machine.write_text('servo_period = 4e-5\n[axes.x]\nvmax = 100.0\namax = 1000.0\n'
                       '[axes.y]\nvmax = 100.0\namax = 1000.0\n[plant.y]\nresonance_hz = 50.0\n'
                       'damping = 0.05\nload_share = 1.5\n')
    r = CliRunner().invoke(main, ["simulate", str(SAMPLES / "thesis_corners.nc"), "--machine",
                                  str(machine), "--controller", "tff-csc-pid", "-q"])
    assert r.exit_code == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "plant.y.load_share" in r.stderr


def test_flexible_axes_show_in_the_summary_and_only_there():
    """The summary names the flexible axes; a rigid plant's has no such key."""
    ref = _corner_reference()[:2000]
    flex = {"resonance_hz": 80.0, "damping": 0.05, "load_share": 0.5}
    plant = plant_from_dict({"x": flex}, T)
    _, summary = simulate(plant, "tff-csc-pid", ref)
    assert summary["flexible_axes"] == {"x": flex}
    _, rigid = simulate(plant_from_dict({}, T), "tff-csc-pid", ref)
    assert "flexible_axes" not in rigid


def test_the_sample_machine_is_flexible_with_jerk_limits():
    """samples/table_flexible.toml (the benchmark's): X and Y flexible, jmax on every axis."""
    from cncinterp.machine.config import load_machine
    from cncinterp.servo.plant import load_plant

    machine = load_machine(SAMPLES / "table_flexible.toml")
    assert [a.flexible for a in load_plant(machine).axes] == [True, True]
    assert list(machine.jmax) == [1e6, 1e6, 5e5]
