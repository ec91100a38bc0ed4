"""The machine file's value checks, shared by ``config`` (axes, offsets, tools) and
``plant_table`` (the ``[plant]`` table): one error type that names the key, one number check,
one unknown-key check.

    number(data["servo_period"], "mill.toml: servo_period")      # float, else MachineError
    check_keys(table, {"vmax", "amax"}, "mill.toml: axes.x.")
"""

from __future__ import annotations

import math


class MachineError(ValueError):
    """A machine file (or preset name) that cannot be used. ``message`` names the file and
    the key; ``key`` is the dotted key at fault ("axes.x.vmax", "plant.x.inertia",
    "home[1]"), or None where the fault is the file as a whole (unreadable, not TOML, an
    unknown preset)."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.key = key

    def __reduce__(self):
        return type(self), (self.message, self.key), self.__dict__


def key_of(where: str) -> str:
    """The dotted key of a ``where`` such as "mill.toml: axes.x.vmax" ("axes.x.vmax")."""
    return where.rpartition(": ")[2]


def number(value, where: str, lower: str | None = "positive") -> float:
    """``value`` as a finite float, else a MachineError naming ``where``; ``lower`` is
    "positive" (> 0), "non-negative" (>= 0) or None (any finite number). The one number check
    of the machine file, the plant's table included."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise MachineError(f"{where}: expected a number, got {value!r}", key_of(where))
    value = float(value)
    if (lower == "positive" and value <= 0.0) or (lower == "non-negative" and value < 0.0):
        raise MachineError(f"{where}: expected a {lower} number, got {value!r}", key_of(where))
    return value


def check_keys(table: dict, allowed, where: str):
    """A MachineError naming the first key of ``table`` not in ``allowed``; ``where`` is the
    source and the dotted prefix, e.g. "mill.toml: plant.x."."""
    unknown = set(table) - set(allowed)
    if unknown:
        source, _, prefix = where.rpartition(": ")
        key = f"{prefix}{sorted(unknown)[0]}"
        raise MachineError(f"{source}: unknown key '{key}'", key)
