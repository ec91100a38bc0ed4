"""The [plant] table of the machine file: Table 3.2's defaults, every key, the refusals, and
its reading without the simulator."""

import math
import subprocess
import sys

import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.machine.checks import MachineError
from cncinterp.machine.plant_table import AxisPlant, load_plant, plant_from_dict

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


def test_a_plant_table_is_checked_without_loading_the_simulator():
    """config reads the [plant] table through plant_table alone: no numba, no scipy, no
    cncinterp.servo at start-up."""
    code = ("import sys; from cncinterp.machine.config import machine_from_dict; "
            "machine_from_dict({'servo_period': 4e-5, 'axes': {'x': {'vmax': 1.0, 'amax': 1.0},"
            " 'y': {'vmax': 1.0, 'amax': 1.0}}, 'plant': {'bandwidth': 50.0}}); "
            "print(sorted(m for m in ('numba', 'scipy', 'cncinterp.servo')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
