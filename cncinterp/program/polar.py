"""LinuxCNC's polar coordinates: the ``@`` (radius) and ``^`` (angle) words -> X and Y.

    words = polar_words(line, "G1", {"@": 10.0, "^": 30.0}, (0.0, 0.0), absolute=True)
    words                                  # {"X": 8.66..., "Y": 5.0}

As LinuxCNC's find_ends (interp_find.cc) reads them: the polar words give the X and Y of the
end point (whatever the plane), in program coordinates and units, about the origin of the
coordinate system in force; the angle is in degrees, counter-clockwise from +X.

- G90: ``@`` is the radius and ``^`` the angle; a word left out keeps the current point's
  (its radius about the origin, or its angle: ``@`` alone at the origin is an error).
- G91: ``@`` is added to the current point's radius and ``^`` to its angle (both about the
  origin, so ``G91 ^90`` steps a quarter turn round it); neither is defined at the origin.

X or Y beside ``@``/``^``, G53 with them, or a code other than G0-G3 taking them is refused.
"""

from __future__ import annotations

import math

from .. import portable_math as pm
from ..stream.errors import GCodeError

#: The polar words.
POLAR = frozenset("@^")
#: The motion codes that take them (LinuxCNC's convert_straight and convert_arc).
POLAR_CODES = frozenset({"G0", "G1", "G2", "G3"})


def polar_words(line: int, code, words: dict, current, absolute: bool) -> dict:
    """``words`` (program units; ``@`` a length, ``^`` degrees) with ``@``/``^`` turned
    into X and Y: the end point in G90, the increments from ``current`` (the current X Y,
    program coordinates and units) in G91. ``code`` is the motion code that takes them, or
    "G53", or None when another code (G28, G92, ...) took the axis words."""
    if code == "G53":
        raise GCodeError(line, "Cannot use polar coordinates with G53")
    if code not in POLAR_CODES:
        raise GCodeError(line, "polar coordinates (@ ^) need G0, G1, G2 or G3")
    if "X" in words or "Y" in words:
        raise GCodeError(line, "Cannot specify X or Y words with polar coordinate")
    cx, cy = float(current[0]), float(current[1])
    at_origin = cx == 0.0 and cy == 0.0
    radius, angle = pm.hypot(cx, cy), pm.atan2(cy, cx)
    if absolute:
        if "^" not in words and at_origin:
            raise GCodeError(line, "Must specify angle in polar coordinate if at the origin")
        radius = words.get("@", radius)
        angle = math.radians(words["^"]) if "^" in words else angle
    else:
        if at_origin:
            raise GCodeError(line, "G91 motion with polar coordinates is indeterminate when "
                                   "at the origin")
        radius += words.get("@", 0.0)
        angle += math.radians(words.get("^", 0.0))
    sin, cos = pm.sin_cos(angle)
    x, y = radius * cos, radius * sin
    out = {k: v for k, v in words.items() if k not in POLAR}
    out["X"], out["Y"] = (x, y) if absolute else (x - cx, y - cy)
    return out
