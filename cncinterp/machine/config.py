"""Machine description: servo period and per-axis limits, read from TOML.

Units: mm and s everywhere (``vmax`` in mm/s, ``amax`` in mm/s^2, ``servo_period`` in s); the
rotary axes ``[axes.a]``, ``[axes.b]``, ``[axes.c]`` are in degrees instead (deg/s, deg/s^2,
deg/s^3, travel in deg). Axes are kept in the order x y z a b c u v w (``AXIS_NAMES``), those
the file declares; x and y are required.

    machine = load_machine("mill.toml")        # or preset("table5.1")
    machine.vmax                                # np.ndarray, shape (n_axes,), mm/s

The built-in presets (``PRESETS``; ``cncinterp presets`` prints them): the default
``table5.1-xyz`` is the thesis's table with Table 5.1's limits in X and Y and a Z axis of
60 mm/s, 2000 mm/s^2 (a ball-screw Z of the table's class: half its XY speed and under half its
acceleration, carrying the spindle); the thesis's biaxial tables with the limits of its
Tables 3.2, 4.1 and 5.1, all at a 25 kHz servo rate; a 1 kHz hobby router (issue 8's
test machine) and a 1 kHz industrial mill (catalogue figures of a small vertical machining
centre: 24 m/min rapids and about 0.4 g on X and Y, 0.3 g on Z).

An optional ``[times]`` table gives the seconds the machine rests outside motion
(``tool_change``, ``spindle_start``, ``spindle_stop``, ``pause``; machine/times.py).
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checks import MachineError, check_keys, key_of, number
from .plant_table import plant_from_dict

AXIS_NAMES = ("x", "y", "z", "a", "b", "c", "u", "v", "w")
#: The rotary axes (degrees: vmax deg/s, amax deg/s^2, jmax deg/s^3; positions in deg).
ROTARY_AXES = ("a", "b", "c")


def axis_unit(axis: str) -> str:
    """The unit of axis ``axis`` (a name of AXIS_NAMES): "deg" for a b c, else "mm"."""
    return "deg" if axis in ROTARY_AXES else "mm"


def linear_columns(axes) -> list | None:
    """The columns of the linear axes among ``axes`` (names) where one of them is rotary: a
    path length and speed are theirs (mm, mm/s), no degrees added to millimetres; None where
    every axis is linear."""
    linear = [k for k, a in enumerate(axes) if axis_unit(a) == "mm"]
    return linear if len(linear) < len(axes) else None

#: Preset name -> (servo period s, {axis: (vmax mm/s, amax mm/s^2[, jmax mm/s^3])},
#: description). The ``-jerk`` presets add jerk limits of the size real drives have
#: (LinuxCNC advises MAX_JERK of 10-100x MAX_ACCELERATION): 200x on the thesis table, whose
#: 25 kHz loop and light axes are stiff, 100x on the router and 50x on the mill.
PRESETS = {
    "table5.1-xyz": (4.0e-5, {"x": (120.0, 5000.0), "y": (120.0, 5000.0), "z": (60.0, 2000.0)},
                     "thesis table, Table 5.1 limits in XY, with a Z axis"),
    "table3.2": (4.0e-5, {"x": (200.0, 5000.0), "y": (200.0, 5000.0)},
                 "thesis biaxial table, Table 3.2 limits"),
    "table4.1": (4.0e-5, {"x": (120.0, 3680.0), "y": (120.0, 3680.0)},
                 "thesis biaxial table, Table 4.1 limits"),
    "table5.1": (4.0e-5, {"x": (120.0, 5000.0), "y": (120.0, 5000.0)},
                 "thesis biaxial table, Table 5.1 limits"),
    "router1k": (1.0e-3, {"x": (100.0, 1000.0), "y": (100.0, 1000.0), "z": (50.0, 500.0)},
                 "hobby router, 1 kHz servo"),
    "mill1k": (1.0e-3, {"x": (400.0, 4000.0), "y": (400.0, 4000.0), "z": (400.0, 3000.0)},
               "industrial vertical mill, 1 kHz servo (24 m/min rapids)"),
    "table5.1-xyz-jerk": (4.0e-5, {"x": (120.0, 5000.0, 1.0e6), "y": (120.0, 5000.0, 1.0e6),
                                   "z": (60.0, 2000.0, 5.0e5)},
                          "table5.1-xyz with jerk limits"),
    "router1k-jerk": (1.0e-3, {"x": (100.0, 1000.0, 1.0e5), "y": (100.0, 1000.0, 1.0e5),
                               "z": (50.0, 500.0, 5.0e4)},
                      "router1k with jerk limits"),
    "mill1k-jerk": (1.0e-3, {"x": (400.0, 4000.0, 2.0e5), "y": (400.0, 4000.0, 2.0e5),
                             "z": (400.0, 3000.0, 1.5e5)},
                    "mill1k with jerk limits"),
}
DEFAULT_PRESET = "table5.1-xyz"

_TOP_KEYS = {"servo_period", "axes", "home", "home_g30", "work_offsets", "tool_lengths", "tools",
             "plant", "parameters", "times", "controller"}
#: The keys of the ``[times]`` table: seconds the machine rests for each M6, M3/M4 from a
#: stopped spindle, M5 of a turning one, M0/M1 (machine/times.py).
TIME_KINDS = ("tool_change", "spindle_start", "spindle_stop", "pause")
#: The ``[controller.<name>]`` tables: another controller's planner settings, for
#: ``cncinterp estimate --like <name>`` (cncinterp.analysis.peers) and written by ``machine import``:
#: grbl's $11, $12 (mm) and planner buffer (blocks); LinuxCNC's MAX_JERK per axis
#: (mm/s^3, recorded: not planned yet); Klipper's [printer] limits (mm/s, mm/s^2) and corner
#: settings. The key -> "positive", "non-negative" or "axes" (a table of axis -> number > 0).
CONTROLLER_KEYS = {
    "grbl": {"junction_deviation": "non-negative", "arc_tolerance": "positive",
             "planner_blocks": "positive"},
    "linuxcnc": {"max_jerk": "axes"},
    "klipper": {"max_velocity": "positive", "max_accel": "positive",
                "max_z_velocity": "positive", "max_z_accel": "positive",
                "minimum_cruise_ratio": "non-negative", "square_corner_velocity": "non-negative",
                "arc_resolution": "positive"},
}
_TOOL_KEYS = {"length", "diameter"}
_AXIS_KEYS = {"vmax", "amax", "jmax", "rapid", "min", "max", "wrapped"}


@dataclass(frozen=True)
class Machine:
    """Servo period (s), axis names and per-axis limits (mm/s, mm/s^2; deg/s, deg/s^2 for
    the rotary a b c, whose positions, travel and offsets are in degrees).

    ``rapid`` is the G0 speed of each axis (mm/s), at most ``vmax``. ``home`` and ``home_g30``
    are the G28/G30 positions in machine coordinates (mm); ``work_offsets`` maps "G54".."G59.3"
    to offsets (mm); ``tool_lengths`` maps a tool number H to its length (mm, applied to the
    last axis by G43). ``plant`` keeps the raw ``[plant]`` table for the simulator.
    ``tools`` maps a tool number to ``{"length": mm, "diameter": mm}`` (the ``[tools]``
    table; ``[tool_lengths]`` is its older form with lengths only).
    ``times`` is the ``[times]`` table (kind -> s, the kinds of TIME_KINDS it gives), None
    without one. ``controller`` maps a controller name to its ``[controller.<name>]``
    settings (CONTROLLER_KEYS). ``jmax`` is each axis's jerk limit (mm/s^3; inf where the
    file gives none): with one given, ``jerk.JerkFilter`` shapes the plan to it.
    ``travel_min`` and ``travel_max`` are the soft limits of each axis in machine coordinates
    (mm; -inf and inf where the file gives none), as LinuxCNC's MIN_LIMIT and MAX_LIMIT.
    ``wrapped`` holds, per axis, whether it is a wrapped rotary axis (``wrapped = true``,
    LinuxCNC's WRAPPED_ROTARY): its program-visible position is taken modulo 360 deg.
    ``parameters`` maps the folded names ``_hal[NAME]`` and ``_ini[SECTION]NAME`` to their
    values (program units; the ``[parameters]`` table and ``--param``); ``notes`` are lines
    for the summary's warnings about where the machine's values came from (``--tool-table``).
    """

    servo_period: float
    axes: tuple[str, ...]
    vmax: np.ndarray
    amax: np.ndarray
    rapid: np.ndarray
    home: np.ndarray
    home_g30: np.ndarray
    work_offsets: dict = field(default_factory=dict)
    tool_lengths: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    travel_min: np.ndarray = None
    travel_max: np.ndarray = None
    tools: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    notes: tuple = ()
    times: dict | None = None
    controller: dict = field(default_factory=dict)
    jmax: np.ndarray = None
    wrapped: tuple = None
    #: Where the machine came from, for messages: its file or preset name ("" if unknown).
    name: str = ""

    def __post_init__(self):
        n = len(self.axes)
        for name, default in (("travel_min", -math.inf), ("travel_max", math.inf),
                              ("jmax", math.inf)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, default))
        if self.wrapped is None:
            object.__setattr__(self, "wrapped", (False,) * n)

    @property
    def n_axes(self) -> int:
        return len(self.axes)

    @property
    def jerk_limited(self) -> bool:
        """Whether any axis has a jerk limit (``jmax``, mm/s^3; inf where none is given)."""
        return bool(np.any(np.isfinite(self.jmax)))

    @property
    def stopping_distance(self) -> float:
        """Upper bound (mm) on the path length needed to stop from the fastest path speed.
        With a rotary axis the planner's path is the curve of all axes' coordinates (mm and
        deg added as numbers, segments.Segment.length), and this bound is along it."""
        return float(np.sum(self.vmax**2) / (2.0 * np.min(self.amax)))


def _number(value, where: str, positive: bool = True) -> float:
    return number(value, where, "positive" if positive else None)


def _vector(value, where: str, n: int) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise MachineError(f"{where}: expected a list of {n} numbers, got {value!r}",
                           key_of(where))
    return np.array([_number(v, f"{where}[{i}]", positive=False) for i, v in enumerate(value)])


def machine_from_dict(data: dict, source: str = "machine") -> Machine:
    """Validate a parsed TOML table and build a :class:`Machine`; unknown keys are errors.
    ``source`` (its file, or preset name) starts each message and becomes ``Machine.name``
    (the default "machine" names no file: ``name`` is then "")."""
    check_keys(data, _TOP_KEYS, f"{source}: ")
    if "servo_period" not in data:
        raise MachineError(f"{source}: missing key 'servo_period'", "servo_period")
    period = _number(data["servo_period"], f"{source}: servo_period")
    axes_table = data.get("axes")
    if not isinstance(axes_table, dict) or not axes_table:
        raise MachineError(f"{source}: missing table [axes.x], [axes.y]", "axes")
    unknown = set(axes_table) - set(AXIS_NAMES)
    if unknown:
        key = f"axes.{sorted(unknown)[0]}"
        raise MachineError(f"{source}: unknown axis '{key}'", key)
    for required in ("x", "y"):
        if required not in axes_table:
            raise MachineError(f"{source}: missing table [axes.{required}]", f"axes.{required}")
    names = tuple(a for a in AXIS_NAMES if a in axes_table)
    vmax, amax, jmax, rapid, lo, hi, wrapped = zip(*(_axis(axes_table[name], name, source)
                                                     for name in names))
    n = len(names)
    home = _vector(data["home"], f"{source}: home", n) if "home" in data else np.zeros(n)
    home30 = _vector(data["home_g30"], f"{source}: home_g30", n) if "home_g30" in data else home
    offsets = {}
    for key, value in (data.get("work_offsets") or {}).items():
        code = key.upper()
        if code not in WORK_OFFSET_CODES:
            raise MachineError(f"{source}: unknown key 'work_offsets.{key}'",
                               f"work_offsets.{key}")
        offsets[code] = _vector(value, f"{source}: work_offsets.{key}", n)
    tools = {}
    for key, value in (data.get("tool_lengths") or {}).items():
        if not str(key).isdigit():
            raise MachineError(f"{source}: tool_lengths key {key!r} is not a tool number",
                               f"tool_lengths.{key}")
        tools[int(key)] = _number(value, f"{source}: tool_lengths.{key}", positive=False)
    plant = data.get("plant", {})
    tool_table = _tools(data.get("tools") or {}, source)
    both = set(tools) & set(tool_table)
    if both:
        raise MachineError(f"{source}: tool {min(both)} is in both [tool_lengths] and [tools] "
                           f"(give its length as tools.{min(both)}.length)",
                           f"tools.{min(both)}")
    if "plant" in data:
        plant_from_dict(plant, period, source)
    return Machine(period, names, np.array(vmax), np.array(amax), np.array(rapid), home, home30,
                   offsets, tools, plant, np.array(lo), np.array(hi), tool_table,
                   parameters(data.get("parameters") or {}, source),
                   times=_times(data["times"], source) if "times" in data else None,
                   controller=_controllers(data.get("controller", {}), source),
                   jmax=np.array(jmax), wrapped=wrapped,
                   name="" if source == "machine" else source)


_PARAMETER_NAME = re.compile(r"_hal\[[^\[\]]+\]|_ini\[[^\[\]]+\][^\[\]]+")


def parameter_name(key: str) -> str | None:
    """``key`` folded as the macro layer folds names (case, spaces; a ``#<...>`` around it
    dropped), or None unless it is ``_hal[NAME]`` or ``_ini[SECTION]NAME``."""
    name = "".join(str(key).split()).lower()
    if name.startswith("#<") and name.endswith(">"):
        name = name[2:-1]
    return name if _PARAMETER_NAME.fullmatch(name) else None


def with_parameters(machine: Machine, pairs) -> Machine:
    """``machine`` with ``--param NAME=VALUE`` values (``pairs``, strings) over its
    ``[parameters]``; NAME as a ``[parameters]`` key."""
    given = {}
    for pair in pairs:
        key, eq, text = pair.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not eq or not math.isfinite(value):
            raise MachineError(f"--param {pair}: expected NAME=VALUE, VALUE a finite number")
        name = parameter_name(key)
        if name is None:
            raise MachineError(f"--param {pair}: {key.strip()!r} is not a LinuxCNC HAL or INI "
                               f"name (_hal[NAME] or _ini[SECTION]NAME)")
        given[name] = value
    if not given:
        return machine
    return dataclasses.replace(machine, parameters={**machine.parameters, **given})


def parameters(table: dict, source: str) -> dict:
    """The ``[parameters]`` table: folded name -> value (a finite number)."""
    if not isinstance(table, dict):
        raise MachineError(f"{source}: parameters must be a table of name = number")
    out = {}
    for key, value in table.items():
        name = parameter_name(key)
        if name is None:
            raise MachineError(f"{source}: parameters key {key!r} is not a LinuxCNC HAL or INI "
                               f"name (\"_hal[NAME]\" or \"_ini[SECTION]NAME\")")
        out[name] = number(value, f"{source}: parameters.{key}", None)
    return out


def _controllers(table, source: str) -> dict:
    """The ``[controller.<name>]`` tables, checked against CONTROLLER_KEYS."""
    if not isinstance(table, dict):
        raise MachineError(f"{source}: controller must be a table")
    check_keys(table, CONTROLLER_KEYS, f"{source}: controller.")
    out = {}
    for name, settings in table.items():
        where = f"{source}: controller.{name}"
        if not isinstance(settings, dict):
            raise MachineError(f"{where} must be a table")
        kinds = CONTROLLER_KEYS[name]
        check_keys(settings, kinds, f"{where}.")
        out[name] = {}
        for key, value in settings.items():
            if kinds[key] != "axes":
                out[name][key] = number(value, f"{where}.{key}", kinds[key])
                continue
            if not isinstance(value, dict):
                raise MachineError(f"{where}.{key} must be a table of axis = number")
            check_keys(value, AXIS_NAMES, f"{where}.{key}.")
            out[name][key] = {a: number(v, f"{where}.{key}.{a}") for a, v in value.items()}
    return out


def _times(table, source: str) -> dict:
    """The ``[times]`` table: kind -> seconds (>= 0) for the kinds it gives."""
    if not isinstance(table, dict):
        raise MachineError(f"{source}: times must be a table")
    check_keys(table, TIME_KINDS, f"{source}: times.")
    return {k: number(table[k], f"{source}: times.{k}", "non-negative")
            for k in TIME_KINDS if k in table}


def _tools(table: dict, source: str) -> dict:
    """The ``[tools]`` table: tool number -> {"length": mm, "diameter": mm}."""
    out = {}
    for key, entry in table.items():
        if not str(key).isdigit():
            raise MachineError(f"{source}: tools key {key!r} is not a tool number",
                               f"tools.{key}")
        if not isinstance(entry, dict):
            raise MachineError(f"{source}: tools.{key} must be a table (length, diameter)",
                               f"tools.{key}")
        check_keys(entry, _TOOL_KEYS, f"{source}: tools.{key}.")
        length = _number(entry.get("length", 0.0), f"{source}: tools.{key}.length",
                         positive=False)
        diameter = _number(entry.get("diameter", 0.0), f"{source}: tools.{key}.diameter",
                           positive=False)
        if diameter < 0:
            raise MachineError(f"{source}: tools.{key}.diameter must not be negative",
                               f"tools.{key}.diameter")
        out[int(key)] = {"length": length, "diameter": diameter}
    return out


def _axis(table, name: str, source: str) -> tuple:
    """One ``[axes.<name>]`` table: (vmax mm/s, amax mm/s^2, jmax mm/s^3 or inf, rapid mm/s,
    min mm, max mm, wrapped)."""
    if not isinstance(table, dict):
        raise MachineError(f"{source}: axes.{name} must be a table", f"axes.{name}")
    check_keys(table, _AXIS_KEYS, f"{source}: axes.{name}.")
    for key in ("vmax", "amax"):
        if key not in table:
            raise MachineError(f"{source}: missing key 'axes.{name}.{key}'",
                               f"axes.{name}.{key}")
    v = _number(table["vmax"], f"{source}: axes.{name}.vmax")
    a = _number(table["amax"], f"{source}: axes.{name}.amax")
    j = _number(table["jmax"], f"{source}: axes.{name}.jmax") if "jmax" in table else math.inf
    r = _number(table.get("rapid", v), f"{source}: axes.{name}.rapid")
    if r > v:
        raise MachineError(f"{source}: axes.{name}.rapid ({r}) exceeds vmax ({v})",
                           f"axes.{name}.rapid")
    lo = _number(table["min"], f"{source}: axes.{name}.min", positive=False) \
        if "min" in table else -math.inf
    hi = _number(table["max"], f"{source}: axes.{name}.max", positive=False) \
        if "max" in table else math.inf
    if lo >= hi:
        raise MachineError(f"{source}: axes.{name}.min ({lo}) must be below axes.{name}.max "
                           f"({hi})", f"axes.{name}.min")
    return v, a, j, r, lo, hi, _wrapped(table, name, source)


def _wrapped(table: dict, name: str, source: str) -> bool:
    """The ``wrapped`` key of ``[axes.<name>]``: true only on a rotary axis (a b c), and
    never with travel limits (LinuxCNC's WRAPPED_ROTARY axis turns without end)."""
    if "wrapped" not in table:
        return False
    key = f"axes.{name}.wrapped"
    if name not in ROTARY_AXES:
        raise MachineError(f"{source}: {key}: only a rotary axis (a, b, c) can be wrapped, "
                           f"{name} is linear", key)
    if not isinstance(table["wrapped"], bool):
        raise MachineError(f"{source}: {key} must be true or false, got {table['wrapped']!r}",
                           key)
    limit = next((k for k in ("min", "max") if k in table), None)
    if table["wrapped"] and limit:
        raise MachineError(f"{source}: {key}: a wrapped axis has no travel limits (remove "
                           f"axes.{name}.{limit})", f"axes.{name}.{limit}")
    return table["wrapped"]


WORK_OFFSET_CODES = ("G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3")


def preset(name: str = DEFAULT_PRESET) -> Machine:
    """A built-in machine by name (see ``PRESETS``)."""
    if name not in PRESETS:
        raise MachineError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    period, axes, _ = PRESETS[name]
    return machine_from_dict({"servo_period": period, "axes": {
        axis: dict(zip(("vmax", "amax", "jmax"), limits)) for axis, limits in axes.items()}},
        source=name)


def preset_table() -> str:
    """Every preset and its values, one line each (mm/s, mm/s^2, servo rate in Hz)."""
    rows = []
    for name, (period, axes, description) in PRESETS.items():
        limits = "  ".join(f"{axis} {lim[0]:g} mm/s {lim[1]:g} mm/s^2"
                           + (f" {lim[2]:g} mm/s^3" if len(lim) > 2 else "")
                           for axis, lim in axes.items())
        mark = " (default)" if name == DEFAULT_PRESET else ""
        rows.append(f"{name:<18} {1.0 / period:>6.0f} Hz  {limits}  {description}{mark}")
    return "\n".join(rows)


def load_machine(path: str | Path) -> Machine:
    """Read a machine TOML file; errors name the file and the key."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise MachineError(f"{path}: {exc}") from None
    except OSError as exc:
        raise MachineError(f"{path}: {exc.strerror}") from None
    return machine_from_dict(data, source=str(path))
