"""The machine file's ``[plant]`` table: the drives of the biaxial table (thesis 3.1, Table 3.2)
as data, in SI units, validated when the machine file is read.

    plant = plant_from_dict(machine.plant, machine.servo_period)    # or load_plant(machine)
    plant.axes[0].inertia                    # kg m^2

Missing keys take Table 3.2's values; unknown keys and bad numbers are ``MachineError``s naming
the key. Table 3.2's "1000 line encoders" have 1000 lines (slots) per revolution; decoded in
quadrature (every edge of both channels, as the dSPACE 1103's encoder interface does) that is
4000 counts, the default. A ``[plant]`` table gives either ``encoder_lines`` (x 4) or
``encoder_counts``. An axis table with ``resonance_hz``, ``damping`` and ``load_share`` (all
three, or none) is a flexible axis: the two-mass model of ``simulate.plant.flexible_model``.
Pure Python (no numba, no scipy), so that ``config`` checks the table
without loading the simulator; ``simulate.plant`` integrates the motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .checks import MachineError, check_keys, key_of, number

#: Table 3.2 of the thesis: the X and Y axes of the experimental table.
TABLE_3_2 = {
    "x": {"inertia": 4.4205e-4},
    "y": {"inertia": 4.7736e-4},
}
#: Closed-loop bandwidth of Table 3.2 (rad/s): where the controllers put their poles.
DEFAULT_BANDWIDTH = 126.0
#: Cut-off (rad/s) of the first-order filter on every derivative the controllers take of the
#: encoder signal. 0 means a bare backward difference.
DEFAULT_DERIVATIVE_FILTER = 1000.0


@dataclass(frozen=True)
class AxisPlant:
    """One drive: motor, screw and amplifier, in SI units."""

    inertia: float = 4.4205e-4       # kg m^2, total inertia seen by the motor
    pitch: float = 1.01e-3           # m/rad, table travel per motor radian
    kt: float = 0.463                # N m/A, torque constant
    back_emf: float = 0.463          # V s/rad, back-EMF constant (equal to kt in SI)
    resistance: float = 4.5          # ohm
    i_max: float = 5.0               # A, amplifier current limit
    u_max: float = 110.0             # V, supply voltage
    coulomb: float = 0.0             # N m, Coulomb (and breakaway) friction torque
    viscous: float = 0.0             # N m s/rad, viscous friction b of (3.2a)
    encoder_counts: int = 4 * 1000   # counts per motor revolution (1000 lines, x4); 0 = ideal
    resonance_hz: float = 0.0        # Hz, the two-mass resonance; 0 = a rigid axis (chapter 3)
    damping: float = 0.0             # damping ratio of the resonance, 0 <= damping < 1
    load_share: float = 0.0          # share of ``inertia`` beyond the spring, 0 < share < 1

    @property
    def flexible(self) -> bool:
        """Whether the axis is the two-mass model (simulate.plant.flexible_model)."""
        return self.resonance_hz > 0.0 and 0.0 < self.load_share < 1.0

    @property
    def encoder_step(self) -> float:
        """Encoder resolution (rad); 0 for an ideal sensor."""
        return 2.0 * math.pi / self.encoder_counts if self.encoder_counts else 0.0

    @property
    def current_per_acceleration(self) -> float:
        """Current (A) that gives 1 m/s^2 of table acceleration: J / (Kt pitch)."""
        return self.inertia / (self.kt * self.pitch)

    @property
    def peak_acceleration(self) -> float:
        """Table acceleration (m/s^2) at i_max with no friction."""
        return self.i_max / self.current_per_acceleration


@dataclass(frozen=True)
class Plant:
    """The table: its X and Y drives, the controllers' bandwidth (rad/s) and derivative filter
    cut-off (rad/s), and the servo period (s) they run at."""

    axes: tuple[AxisPlant, AxisPlant]
    bandwidth: float
    derivative_filter: float
    period: float

    def arrays(self) -> dict:
        """Per-axis parameters as float arrays of shape (2,), for the compiled loop."""
        names = [f.name for f in fields(AxisPlant)]
        out = {n: np.array([float(getattr(a, n)) for a in self.axes]) for n in names}
        out["encoder_step"] = np.array([a.encoder_step for a in self.axes])
        out["current_per_acceleration"] = np.array([a.current_per_acceleration
                                                    for a in self.axes])
        return out


#: Counts per line of a quadrature-decoded incremental encoder (both edges of both channels).
QUADRATURE = 4
_AXIS_KEYS = {f.name for f in fields(AxisPlant)} | {"encoder_lines"}
#: The keys of a flexible axis (all three or none): resonance (Hz), damping ratio, load share.
FLEXIBLE_KEYS = ("resonance_hz", "damping", "load_share")
#: Axis keys read by their own checks, not ``_value``'s.
_SPECIAL_KEYS = {"encoder_counts", *FLEXIBLE_KEYS}
_TOP_KEYS = {"bandwidth", "derivative_filter", "x", "y"}


def _value(table, key, where, default):
    value = table.get(key, default)
    return number(value, where, "non-negative" if key in _NONNEGATIVE else "positive")


#: Keys that may be zero: no friction, an ideal encoder, no derivative filter.
_NONNEGATIVE = {"coulomb", "viscous", "encoder_counts", "encoder_lines", "derivative_filter"}


def plant_from_dict(table: dict, period: float, source: str = "machine") -> Plant:
    """Build the plant from a ``[plant]`` table (SI units); missing keys take Table 3.2's
    values, unknown keys are errors naming the key."""
    if not isinstance(table, dict):
        raise MachineError(f"{source}: plant must be a table", "plant")
    check_keys(table, _TOP_KEYS, f"{source}: plant.")
    axes = []
    for name in ("x", "y"):
        sub = table.get(name, {})
        if not isinstance(sub, dict):
            raise MachineError(f"{source}: plant.{name} must be a table", f"plant.{name}")
        check_keys(sub, _AXIS_KEYS, f"{source}: plant.{name}.")
        defaults = AxisPlant(**TABLE_3_2[name])
        values = {f.name: _value(sub, f.name, f"{source}: plant.{name}.{f.name}",
                                 getattr(defaults, f.name))
                  for f in fields(AxisPlant) if f.name not in _SPECIAL_KEYS}
        values["encoder_counts"] = _encoder_counts(sub, f"{source}: plant.{name}",
                                                   defaults.encoder_counts)
        values.update(_flexible(sub, f"{source}: plant.{name}", values["coulomb"]))
        axes.append(AxisPlant(**values))
    bandwidth = _value(table, "bandwidth", f"{source}: plant.bandwidth", DEFAULT_BANDWIDTH)
    filt = _value(table, "derivative_filter", f"{source}: plant.derivative_filter",
                  DEFAULT_DERIVATIVE_FILTER)
    return Plant((axes[0], axes[1]), float(bandwidth), float(filt), float(period))


def _encoder_counts(table, where, default) -> int:
    """Counts per revolution from ``encoder_counts`` or ``encoder_lines`` (x ``QUADRATURE``),
    whichever ``table`` gives (not both)."""
    if "encoder_counts" in table and "encoder_lines" in table:
        raise MachineError(f"{where}: give encoder_lines or encoder_counts, not both",
                           f"{key_of(where)}.encoder_lines")
    key = "encoder_lines" if "encoder_lines" in table else "encoder_counts"
    v = _value(table, key, f"{where}.{key}", default)
    if v != int(v):
        raise MachineError(f"{where}.{key} must be a whole number, got {v!r}",
                           f"{key_of(where)}.{key}")
    return int(v) * (QUADRATURE if key == "encoder_lines" else 1)


def _flexible(table, where, coulomb) -> dict:
    """The two-mass keys of an axis table: none of them (a rigid axis), or all three, with
    0 < resonance_hz, 0 <= damping < 1, 0 < load_share < 1, and no Coulomb friction (whose
    stick-slip the exact step of the two-mass model does not take)."""
    given = [k for k in FLEXIBLE_KEYS if k in table]
    if not given:
        return {}
    key = key_of(where)
    for k in FLEXIBLE_KEYS:
        if k not in table:
            raise MachineError(f"{where}.{k}: missing; a flexible axis ({given[0]}) needs "
                               f"all of {', '.join(FLEXIBLE_KEYS)}", f"{key}.{k}")
    out = {"resonance_hz": number(table["resonance_hz"], f"{where}.resonance_hz"),
           "damping": number(table["damping"], f"{where}.damping", "non-negative"),
           "load_share": number(table["load_share"], f"{where}.load_share")}
    if out["damping"] >= 1.0:
        raise MachineError(f"{where}.damping: expected a damping ratio below 1, got "
                           f"{table['damping']!r}", f"{key}.damping")
    if out["load_share"] >= 1.0:
        raise MachineError(f"{where}.load_share: expected a share of the inertia between 0 "
                           f"and 1, got {table['load_share']!r}", f"{key}.load_share")
    if coulomb > 0.0:
        raise MachineError(f"{where}.coulomb: Coulomb friction is not modelled on a flexible "
                           f"axis ({where.rpartition(': ')[2]}.resonance_hz); set it to 0",
                           f"{key}.coulomb")
    return out


def load_plant(machine) -> Plant:
    """The plant of a :class:`config.Machine` (its ``[plant]`` table, Table 3.2 by default)."""
    return plant_from_dict(machine.plant, machine.servo_period)
