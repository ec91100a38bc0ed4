"""A machine file from a controller's own settings: grbl's ``$$``, a LinuxCNC INI, Klipper's
printer.cfg.

    text = import_machine("printer.cfg", "klipper")   # TOML for config.load_machine
    settings = read_settings("grbl.txt", "grbl")      # the same as an Imported

Every value the written file holds comes with a comment naming the setting it was read from,
or saying it is a default because the file lacks it. Units of the written file: mm, s, mm/s,
mm/s^2 (grbl's mm/min rates are divided by 60; a LinuxCNC inch configuration is converted).

- grbl (a ``$$`` dump, ``$N=value`` lines; others such as ``ok`` are skipped): $110-$112 max
  rate (mm/min), $120-$122 acceleration (mm/s^2); $130-$132 max travel (mm) become the travel
  [-$13x, 0] (grbl's machine coordinates after homing) where soft limits are on ($20=1), as
  grbl checks them only then; $11 junction deviation and $12 arc tolerance (mm) go to
  ``[controller.grbl]``. A missing setting takes grbl 1.1's default (DEFAULTS_GENERIC).
- LinuxCNC (INI): [EMCMOT] SERVO_PERIOD (ns); per axis [AXIS_X] (2.8 on), else [AXIS_0]
  (2.7), else [JOINT_0] (X, Y, Z the first three joints): MAX_VELOCITY, MAX_ACCELERATION,
  MIN_LIMIT, MAX_LIMIT, and MAX_JERK as the axis's ``jmax`` (the planner's jerk limit) and in
  ``[controller.linuxcnc.max_jerk]`` (the LinuxCNC model's); [TRAJ] LINEAR_UNITS (inch configurations are converted);
  [AXIS_A] .. [AXIS_W] the same for the other axes (A B C in degrees, deg/s, deg/s^2, as
  LinuxCNC's default ANGULAR_UNITS); [AXIS_A] .. [AXIS_C] WRAPPED_ROTARY = 1 as
  ``wrapped = true`` (their MIN_LIMIT and MAX_LIMIT then left out, with a note).
- Klipper (printer.cfg): [printer] max_velocity, max_accel (toolhead limits, used for X and
  Y), max_z_velocity, max_z_accel, minimum_cruise_ratio, square_corner_velocity (to
  ``[controller.klipper]``), [gcode_arcs] resolution; [stepper_x] (y, z) position_min,
  position_max. Klipper needs max_velocity, max_accel and position_max: a file without them
  is refused.
Stepper firmware (grbl, Klipper) has no servo period: the file gets 1 ms, and says so.
Anything unreadable raises SettingsError(path, line, message).
"""

from __future__ import annotations

import configparser
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

INCH = 25.4
#: Servo period (s) written for stepper firmware, which has none.
STEPPER_PERIOD = 1e-3
FORMATS = ("grbl", "linuxcnc", "klipper")
AXES = ("x", "y", "z")
#: The LinuxCNC axes read from [AXIS_A] .. [AXIS_W] (2.8 on) only: A B C in degrees.
OTHER_AXES = ("a", "b", "c", "u", "v", "w")
#: grbl 1.1's defaults (defaults.h, DEFAULTS_GENERIC) for a setting a dump lacks.
GRBL_DEFAULTS = {11: 0.010, 12: 0.002, 20: 0.0, **{110 + i: 500.0 for i in range(3)},
                 **{120 + i: 10.0 for i in range(3)}, **{130 + i: 200.0 for i in range(3)}}
#: LinuxCNC's defaults where an INI lacks a setting (emc/ini: 1 user unit/s and /s^2, 1 ms).
LINUXCNC_DEFAULTS = {"MAX_VELOCITY": 1.0, "MAX_ACCELERATION": 1.0, "SERVO_PERIOD": 1000000.0}
#: Klipper's defaults for the optional [printer] corner settings.
KLIPPER_DEFAULTS = {"minimum_cruise_ratio": 0.5, "square_corner_velocity": 5.0}


class SettingsError(ValueError):
    """A settings file that cannot be read: ``path``, ``line`` (1-based; None: the file as a
    whole, one that cannot be opened) and ``message``."""

    def __init__(self, path, line: int | None, message: str):
        super().__init__(f"{path}:{line}: {message}" if line else f"{path}: {message}")
        self.path, self.line, self.message = path, line, message


@dataclass(frozen=True)
class Value:
    """A number of the machine file and where it came from (a comment for the file)."""

    number: float
    source: str


@dataclass
class Imported:
    """What a settings file gives: servo period (s), per axis {"vmax", "amax", "min", "max"}
    (mm/s, mm/s^2, mm), the controller's own settings (config.CONTROLLER_KEYS) and notes."""

    fmt: str
    servo_period: Value
    axes: dict
    controller: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


# -- grbl --------------------------------------------------------------------------------

_GRBL_LINE = re.compile(r"^\$(\d+)\s*=\s*(\S+)")


def read_grbl(text: str, path) -> Imported:
    """A grbl ``$$`` dump (``$N=value``, other lines skipped) as an Imported."""
    found = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line.startswith("$"):
            continue
        m = _GRBL_LINE.match(line)
        if m is None:
            raise SettingsError(path, number, f"not a grbl setting '$N=value': {line!r}")
        found[int(m.group(1))] = (_float(m.group(2), path, number, f"${m.group(1)}"), number)
    if not found:
        raise SettingsError(path, 1, "no grbl setting ($N=value) in the file")

    def get(n, scale=1.0, what=""):
        if n in found:
            return Value(found[n][0] * scale, f"${n}{what} (line {found[n][1]})")
        return Value(GRBL_DEFAULTS[n] * scale, f"${n}{what} not in the file: grbl 1.1's "
                                               f"default {GRBL_DEFAULTS[n]:g}")

    soft = get(20).number != 0.0
    axes = {}
    for i, axis in enumerate(AXES):
        entry = {"vmax": get(110 + i, 1 / 60, " mm/min / 60"), "amax": get(120 + i)}
        travel = get(130 + i)
        if soft:
            entry["min"] = Value(-travel.number, f"-{travel.source}, soft limits on ($20=1)")
            entry["max"] = Value(0.0, "grbl's machine zero is at home, the top of the travel")
        axes[axis] = entry
    _positive(axes, path)
    travel = ", ".join(f"{a} {get(130 + i).number:g}" for i, a in enumerate(AXES))
    notes = [] if soft else [f"travel {travel} mm ($130-$132) not written as min/max: soft "
                             f"limits are off ($20=0), grbl does not check them"]
    return Imported("grbl", Value(STEPPER_PERIOD, "grbl steps without a servo period: 1 ms"),
                    axes, {"junction_deviation": get(11), "arc_tolerance": get(12)}, notes)


# -- LinuxCNC ----------------------------------------------------------------------------

def _ini(text, path, cased=False, **options) -> configparser.ConfigParser:
    """The INI text parsed (duplicate keys and sections allowed, the last wins); ``cased``
    keeps names as written (LinuxCNC's are case-sensitive, Klipper's are not)."""
    parser = configparser.ConfigParser(strict=False, interpolation=None, **options)
    if cased:
        parser.optionxform = str
    try:
        parser.read_string(text, source=str(path))
    except configparser.MissingSectionHeaderError as exc:
        raise SettingsError(path, exc.lineno, "a setting before any [SECTION]") from None
    except configparser.ParsingError as exc:
        line = exc.errors[0][0] if exc.errors else 1
        raise SettingsError(path, line, "not 'KEY = value' or '[SECTION]'") from None
    except configparser.Error as exc:
        raise SettingsError(path, getattr(exc, "lineno", 1) or 1, str(exc).splitlines()[0]) \
            from None
    return parser


def _line_of(text: str, section: str, key: str | None, fold=False) -> int:
    """The line (1-based) of ``key`` in ``[section]`` (of the section when ``key`` is None);
    1 when not found. ``fold``: names compare case-insensitively (Klipper)."""
    norm = (lambda s: s.strip().lower()) if fold else (lambda s: s.strip())
    inside = False
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("["):
            inside = norm(stripped[1:stripped.find("]")]) == norm(section)
            if inside and key is None:
                return number
        elif inside and key is not None and re.split(r"[=:]", stripped, 1)[0] and \
                norm(re.split(r"[=:]", stripped, 1)[0]) == norm(key):
            return number
    return 1


def read_linuxcnc(text: str, path) -> Imported:
    """A LinuxCNC INI file as an Imported."""
    ini = _ini(text, path, cased=True)
    units_raw = ini.get("TRAJ", "LINEAR_UNITS", fallback=None)
    scale, units_note = _linear_units(units_raw, text, path)

    def number(section, key, default=None, factor=1.0):
        if ini.has_option(section, key):
            line = _line_of(text, section, key)
            raw = ini.get(section, key).split()[0] if ini.get(section, key).split() else ""
            return Value(_float(raw, path, line, key) * factor, f"[{section}] {key} (line {line})")
        if default is None:
            return None
        return Value(default * factor, f"[{section}] {key} not in the file: LinuxCNC's default "
                                       f"{default:g}")

    period = number("EMCMOT", "SERVO_PERIOD", LINUXCNC_DEFAULTS["SERVO_PERIOD"], 1e-9)
    period = Value(period.number, period.source + " ns")
    axes, jerk, notes = {}, {}, []
    for i, axis in enumerate(AXES + OTHER_AXES):
        sections = [s for s in (f"AXIS_{axis.upper()}", f"AXIS_{i}", f"JOINT_{i}")[
            : 1 if axis in OTHER_AXES else 3] if ini.has_section(s)]
        if not sections:
            if axis not in "xy":
                continue
            raise SettingsError(path, 1, f"no [AXIS_{axis.upper()}] (or [AXIS_{i}], [JOINT_{i}]) "
                                         f"section: the {axis.upper()} axis has no limits")
        unit = 1.0 if axis in "abc" else scale       # A B C: degrees (ANGULAR_UNITS)

        def first(key, default=None, factor=unit, sections=sections):
            for s in sections:
                if ini.has_option(s, key):
                    return number(s, key, factor=factor)
            return None if default is None else number(sections[0], key, default, factor)

        entry = {"vmax": first("MAX_VELOCITY", LINUXCNC_DEFAULTS["MAX_VELOCITY"]),
                 "amax": first("MAX_ACCELERATION", LINUXCNC_DEFAULTS["MAX_ACCELERATION"])}
        for key, name in (("MIN_LIMIT", "min"), ("MAX_LIMIT", "max")):
            v = first(key)
            if v is not None and abs(v.number) < 1e30:     # LinuxCNC's "none" is +-1e99
                entry[name] = v
        j = first("MAX_JERK")
        if j is not None:
            jerk[axis] = entry["jmax"] = j
        wrapped = first("WRAPPED_ROTARY") if axis in "abc" else None
        if wrapped is not None and wrapped.number != 0:
            notes += _wrapped_rotary(entry, wrapped, axis)
        axes[axis] = entry
    _positive(axes, path)
    controller = {"max_jerk": jerk} if jerk else {}
    return Imported("linuxcnc", period, axes, controller, [units_note, *notes])


def _wrapped_rotary(entry: dict, wrapped: Value, axis: str) -> list:
    """Mark the axis ``entry`` wrapped (``wrapped = true``, from WRAPPED_ROTARY ``wrapped``),
    dropping its travel limits, which a machine file refuses with it; the notes to write."""
    entry["wrapped"] = wrapped
    dropped = [key for key in ("min", "max") if entry.pop(key, None) is not None]
    if not dropped:
        return []
    return [f"[AXIS_{axis.upper()}] WRAPPED_ROTARY: its travel limits are left out "
            f"({', '.join(dropped)}): a wrapped axis turns without end"]


def _linear_units(raw, text, path):
    """(mm per unit, note) for [TRAJ] LINEAR_UNITS."""
    if raw is None:
        return 1.0, "[TRAJ] LINEAR_UNITS not in the file: mm assumed"
    word = raw.strip().lower()
    line = _line_of(text, "TRAJ", "LINEAR_UNITS")
    if word in ("mm", "metric", "millimeter", "millimetre"):
        return 1.0, f"[TRAJ] LINEAR_UNITS = {raw.strip()} (line {line})"
    if word in ("inch", "in", "imperial"):
        return INCH, (f"[TRAJ] LINEAR_UNITS = {raw.strip()} (line {line}): lengths converted "
                      f"to mm (x 25.4)")
    raise SettingsError(path, line, f"LINEAR_UNITS {raw.strip()!r}: expected mm or inch")


# -- Klipper -----------------------------------------------------------------------------

def read_klipper(text: str, path) -> Imported:
    """A Klipper printer.cfg as an Imported."""
    cfg = _ini(text, path, inline_comment_prefixes=("#", ";"))

    def number(section, key, default=None, required=False):
        if cfg.has_option(section, key):
            line = _line_of(text, section, key, fold=True)
            return Value(_float(cfg.get(section, key), path, line, key),
                         f"[{section}] {key} (line {line})")
        if required:
            line = _line_of(text, section, None, fold=True)
            raise SettingsError(path, line, f"[{section}] has no {key} (Klipper requires it)")
        if default is None:
            return None
        return Value(default.number, f"[{section}] {key} not in the file: {default.source}") \
            if isinstance(default, Value) else \
            Value(default, f"[{section}] {key} not in the file: Klipper's default {default:g}")

    if not cfg.has_section("printer"):
        raise SettingsError(path, 1, "no [printer] section")
    v = number("printer", "max_velocity", required=True)
    a = number("printer", "max_accel", required=True)
    vz = number("printer", "max_z_velocity", Value(v.number, "max_velocity, Klipper's default"))
    az = number("printer", "max_z_accel", Value(a.number, "max_accel, Klipper's default"))
    axes = {}
    for axis in AXES:
        section = f"stepper_{axis}"
        if not cfg.has_section(section):
            if axis == "z":
                continue
            raise SettingsError(path, 1, f"no [{section}] section")
        lo = number(section, "position_min", 0.0)
        hi = number(section, "position_max", required=True)
        axes[axis] = {"vmax": vz if axis == "z" else v, "amax": az if axis == "z" else a,
                      "min": lo, "max": hi}
    _positive(axes, path)
    controller = {"max_velocity": v, "max_accel": a, "max_z_velocity": vz, "max_z_accel": az}
    for key, default in KLIPPER_DEFAULTS.items():
        controller[key] = number("printer", key, default)
    if cfg.has_section("gcode_arcs"):
        controller["arc_resolution"] = number("gcode_arcs", "resolution", 1.0)
    notes = ["Klipper limits the toolhead's speed and acceleration along the path; cncinterp "
             "limits each axis, so on a diagonal it may go up to sqrt(2) faster"]
    return Imported("klipper", Value(STEPPER_PERIOD, "Klipper steps without a servo period: "
                                                     "1 ms"), axes, controller, notes)


# -- common ------------------------------------------------------------------------------

def _float(raw: str, path, line: int, what: str) -> float:
    try:
        value = float(raw)
    except ValueError:
        raise SettingsError(path, line, f"{what}: expected a number, got {raw!r}") from None
    if not math.isfinite(value):
        raise SettingsError(path, line, f"{what}: expected a finite number, got {raw!r}")
    return value


def _positive(axes: dict, path):
    """Refuse a speed or acceleration <= 0 (with the line it came from) and min >= max."""
    for axis, entry in axes.items():
        for key in ("vmax", "amax"):
            if entry[key].number <= 0:
                raise SettingsError(path, _source_line(entry[key]), f"{axis} {key} from "
                                    f"{entry[key].source.split(' (')[0]} must be > 0, got "
                                    f"{entry[key].number:g}")
        if "min" in entry and "max" in entry and entry["min"].number >= entry["max"].number:
            raise SettingsError(path, _source_line(entry["max"]), f"{axis} travel: min "
                                f"{entry['min'].number:g} is not below max "
                                f"{entry['max'].number:g}")


def _source_line(value: Value) -> int:
    m = re.search(r"\(line (\d+)\)", value.source)
    return int(m.group(1)) if m else 1


READERS = {"grbl": read_grbl, "linuxcnc": read_linuxcnc, "klipper": read_klipper}


def read_settings(path, fmt: str) -> Imported:
    """Read the settings file ``path`` of format ``fmt`` (one of FORMATS)."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise SettingsError(path, None, exc.strerror or str(exc)) from None
    return READERS[fmt](text, path)


def _toml_number(x: float) -> str:
    """``x`` to 12 significant digits (101.6, not 101.60000000000001), as TOML reads it."""
    return repr(float(f"{float(x):.12g}"))


def to_toml(imp: Imported, source) -> str:
    """The machine file's text (config.load_machine reads it), each value commented."""
    rows = [f"# Machine file imported from {source} ({imp.fmt}) by cncinterp machine import.",
            "# Units: mm, s, mm/s, mm/s^2, mm/s^3. Each value names the setting it came from.",
            *(f"# Note: {n}" for n in imp.notes),
            f"servo_period = {_toml_number(imp.servo_period.number)}  "
            f"# {imp.servo_period.source}"]
    for axis, entry in imp.axes.items():
        rows += ["", f"[axes.{axis}]" + ("  # rotary: deg, deg/s, deg/s^2" if axis in "abc"
                                         else "")]
        for key in ("vmax", "amax", "jmax", "min", "max"):
            if key in entry:
                rows.append(f"{key} = {_toml_number(entry[key].number)}  # {entry[key].source}")
        if "wrapped" in entry:
            rows.append(f"wrapped = true  # {entry['wrapped'].source}")
    tables = {k: v for k, v in imp.controller.items() if isinstance(v, dict)}
    scalars = {k: v for k, v in imp.controller.items() if not isinstance(v, dict)}
    if scalars:
        rows += ["", f"[controller.{imp.fmt}]"]
        rows += [f"{key} = {_toml_number(value.number)}  # {value.source}"
                 for key, value in scalars.items()]
    if tables:
        for key, table in tables.items():
            rows += ["", f"[controller.{imp.fmt}.{key}]  # for estimate --like {imp.fmt}"]
            rows += [f"{a} = {_toml_number(v.number)}  # {v.source}" for a, v in table.items()]
    return "\n".join(rows) + "\n"


def import_machine(path, fmt: str) -> str:
    """The machine file (TOML text) for the settings file ``path`` of format ``fmt``."""
    return to_toml(read_settings(path, fmt), Path(path).name)
