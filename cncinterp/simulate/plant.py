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
rounded to 2 pi / encoder_counts rad. Table 3.2's "1000 line encoders" have 1000 lines (slots)
per revolution; decoded in quadrature (every edge of both channels, as the dSPACE 1103's
encoder interface does) that is 4000 counts, the default. A ``[plant]`` file gives either
``encoder_lines`` (x 4) or ``encoder_counts``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..config import MachineError, check_keys, number
from ..jit import kernel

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
        raise MachineError(f"{source}: plant must be a table")
    check_keys(table, _TOP_KEYS, f"{source}: plant.")
    axes = []
    for name in ("x", "y"):
        sub = table.get(name, {})
        if not isinstance(sub, dict):
            raise MachineError(f"{source}: plant.{name} must be a table")
        check_keys(sub, _AXIS_KEYS, f"{source}: plant.{name}.")
        defaults = AxisPlant(**TABLE_3_2[name])
        values = {f.name: _value(sub, f.name, f"{source}: plant.{name}.{f.name}",
                                 getattr(defaults, f.name))
                  for f in fields(AxisPlant) if f.name != "encoder_counts"}
        values["encoder_counts"] = _encoder_counts(sub, f"{source}: plant.{name}",
                                                   defaults.encoder_counts)
        axes.append(AxisPlant(**values))
    bandwidth = _value(table, "bandwidth", f"{source}: plant.bandwidth", DEFAULT_BANDWIDTH)
    filt = _value(table, "derivative_filter", f"{source}: plant.derivative_filter",
                  DEFAULT_DERIVATIVE_FILTER)
    return Plant((axes[0], axes[1]), float(bandwidth), float(filt), float(period))


def _encoder_counts(table, where, default) -> int:
    """Counts per revolution from ``encoder_counts`` or ``encoder_lines`` (x ``QUADRATURE``),
    whichever ``table`` gives (not both)."""
    if "encoder_counts" in table and "encoder_lines" in table:
        raise MachineError(f"{where}: give encoder_lines or encoder_counts, not both")
    key = "encoder_lines" if "encoder_lines" in table else "encoder_counts"
    v = _value(table, key, f"{where}.{key}", default)
    if v != int(v):
        raise MachineError(f"{where}.{key} must be a whole number, got {v!r}")
    return int(v) * (QUADRATURE if key == "encoder_lines" else 1)


def load_plant(machine) -> Plant:
    """The plant of a :class:`config.Machine` (its ``[plant]`` table, Table 3.2 by default)."""
    return plant_from_dict(machine.plant, machine.servo_period)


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
