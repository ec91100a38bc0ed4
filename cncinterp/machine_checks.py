"""The machine file's value checks, shared by ``config`` (axes, offsets, tools) and
``plant_table`` (the ``[plant]`` table): one error type that names the key, one number check,
one unknown-key check.

    number(data["servo_period"], "mill.toml: servo_period")      # float, else MachineError
    check_keys(table, {"vmax", "amax"}, "mill.toml: axes.x.")
"""

from __future__ import annotations

import math


class MachineError(ValueError):
    """A machine file that cannot be used; the message names the key."""


def number(value, where: str, lower: str | None = "positive") -> float:
    """``value`` as a finite float, else a MachineError naming ``where``; ``lower`` is
    "positive" (> 0), "non-negative" (>= 0) or None (any finite number). The one number check
    of the machine file, the plant's table included."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise MachineError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if (lower == "positive" and value <= 0.0) or (lower == "non-negative" and value < 0.0):
        raise MachineError(f"{where}: expected a {lower} number, got {value!r}")
    return value


def check_keys(table: dict, allowed, where: str):
    """A MachineError naming the first key of ``table`` not in ``allowed``; ``where`` is the
    source and the dotted prefix, e.g. "mill.toml: plant.x."."""
    unknown = set(table) - set(allowed)
    if unknown:
        source, _, prefix = where.rpartition(": ")
        raise MachineError(f"{source}: unknown key '{prefix}{sorted(unknown)[0]}'")
