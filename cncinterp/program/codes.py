"""The G and M codes the interpreter runs: which it accepts, which it refuses and why, the
words each code takes from its block, and what one block's set of codes does (:class:`Steps`,
worked out once per set of codes and kept)."""

from __future__ import annotations

from ..machine.config import WORK_OFFSET_CODES
from .words import MOTION_CODES

# Codes accepted; everything else with a G or M letter is refused.
_MOTION = {"G0", "G1", "G2", "G3", "G5", "G5.1", "G5.2", "G5.3"}
CYCLES = {"G73", "G81", "G82", "G83", "G85", "G86", "G89"}
_NO_OPS = {"G40", "G41", "G42", "G41.1", "G42.1",
           "G49", "G80", "G93", "G94", "G95", "G98", "G99", "G17", "G18", "G19",
           "G20", "G21", "G90", "G91", "G90.1", "G91.1", "G61", "G61.1", "G64", "G43",
           "G43.1", "G53", "G28", "G30", "G28.1", "G30.1", "G92", "G92.1", "G92.2", "G92.3",
           "G52", "G10", "G4", "G96", "G97"} | set(WORK_OFFSET_CODES)
EVENTS_M = ({"M3", "M4", "M5", "M6", "M7", "M8", "M9", "M48", "M49", "M50", "M51", "M52",
             "M53", "M61", "M62", "M63", "M64", "M65", "M66", "M67", "M68"}
            | {f"M{n}" for n in range(100, 200)})
_STOP_M = {"M0", "M1", "M60"}
END_M = {"M2", "M30"}
_REFUSED_HINT = {
    "G33": "spindle-synchronised motion (G33) needs a spindle encoder: not supported",
    "G33.1": "rigid tapping (G33.1) needs a spindle encoder: not supported",
    "G84": "tapping cycle G84 is spindle-synchronised: not supported",
    "G74": "tapping cycle G74 is spindle-synchronised: not supported",
    "G76": "threading cycle G76 is spindle-synchronised: not supported",
    "G7": "lathe diameter mode (G7) is not supported: this is an XYZ mill planner",
    "M19": "spindle orientation (M19) is not supported",
    **{f"G38.{k}": "probing (G38.x) needs a machine with a probe: not supported"
       for k in (2, 3, 4, 5)},
}
_ACCEPTED = _MOTION | CYCLES | _NO_OPS | EVENTS_M | _STOP_M | END_M
# Modal codes that set one attribute of the interpreter.
_MODAL_SETTINGS = {
    "G17": ("plane", (0, 1, 2)), "G18": ("plane", (2, 0, 1)), "G19": ("plane", (1, 2, 0)),
    "G20": ("units", "inch"), "G21": ("units", "mm"),
    "G61": ("path_mode", "G61"), "G61.1": ("path_mode", "G61.1"), "G64": ("path_mode", "G64"),
    "G90": ("absolute", True), "G91": ("absolute", False),
    "G90.1": ("arc_absolute", True), "G91.1": ("arc_absolute", False),
    "G93": ("feed_mode", "G93"), "G94": ("feed_mode", "G94"), "G95": ("feed_mode", "G95"),
    "G98": ("retract_mode", "G98"), "G99": ("retract_mode", "G99"),
}
# Motion codes that read R (an arc's radius, a cycle's retract level).
R_MOTIONS = {"G2", "G3"} | CYCLES
_CANNED = {"G73", "G76", "G81", "G82", "G83", "G84", "G85", "G86", "G87", "G88", "G89"}
# Words that are lengths or angles (lengths scaled by the units; bounded by COORDINATE_LIMIT).
LENGTH_WORDS = set("XYZIJKR@ABCUVW")
# Words that codes other than motion take from their block (event M codes keep theirs).
_CONSUMES = {"G4": "P", "G41": "D", "G42": "D", "G41.1": "D", "G42.1": "D",
             "G64": "PQR", "G43": "H", "G10": "LPRXYZ", "G96": "D", "M61": "Q",
             "M62": "P", "M63": "P", "M64": "P", "M65": "P", "M66": "PELQ", "M67": "EQ",
             "M68": "EQ", "M50": "P", "M51": "P", "M52": "P", "M53": "P",
             **{f"M{n}": "PQ" for n in range(100, 200)}}
_WORK_OFFSETS = frozenset(WORK_OFFSET_CODES)
# Codes other than motion that use the axis words.
AXIS_USERS = ("G10", "G28", "G30", "G52", "G92", "G43.1")
# The codes of _g92_family (offsets.py).
G92_FAMILY = frozenset({"G92", "G52", "G92.1", "G92.2", "G92.3"})
# The codes _axis_codes acts on besides AXIS_USERS (G28.1 and G30.1: _store_home).
_AXIS_CODES = frozenset(AXIS_USERS) | G92_FAMILY | {"G28.1", "G30.1"}
_TOOL_LENGTH = frozenset({"G43", "G43.1", "G49"})


class Steps:
    """What ``Interpreter._check_words`` and ``_execute`` do for a block's codes ``g`` and
    ``m`` (in order), worked out once per set of codes: the first code refused (or None),
    the units the words are in (G20 "inch", G21 "mm", else None: the modal units), whether
    E may be given (M66-M68); the feed mode set (the last of G93-G95, or None), a dwell,
    the modal settings in order, whether tool length, path control (G64) and the
    axis-word codes have work, the work offset codes, the motion code, G53, the letters
    other codes take, the stop and end codes in order."""

    __slots__ = ("refused", "units", "takes_e", "feed_mode", "dwell", "modal", "tool_length",
                 "work", "path", "axis_codes", "motion", "g53", "taken", "stops")

    def __init__(self, g, m):
        names = [*g, *m]
        self.refused = next((n for n in names if n not in _ACCEPTED), None)
        self.units = "inch" if "G20" in g else "mm" if "G21" in g else None
        self.takes_e = bool({"M66", "M67", "M68"}.intersection(m))
        modes = [n for n in names if n in ("G93", "G94", "G95")]
        self.feed_mode = modes[-1] if modes else None
        self.dwell = "G4" in names
        self.modal = [_MODAL_SETTINGS[n] for n in names if n in _MODAL_SETTINGS]
        self.tool_length = bool(_TOOL_LENGTH.intersection(g))
        self.work = tuple(_WORK_OFFSETS.intersection(names))
        self.path = "G64" in names
        motions = [n for n in g if n in MOTION_CODES and n != "G80"]
        self.axis_codes = bool(_AXIS_CODES.intersection(g)) or len(motions) > 1
        self.motion = next((n for n in g if n in MOTION_CODES), None)
        self.g53 = "G53" in g
        self.taken = set("FSTN").union(*(_CONSUMES.get(n, "") for n in names))
        self.stops = [n for n in names if n in _STOP_M or n in END_M]


_STEPS: dict = {}       # (G codes, M codes) -> Steps


def steps_of(block) -> Steps:
    """The block's Steps, kept in _STEPS (up to 10 000 sets of codes)."""
    key = (tuple(block.g), tuple(block.m))
    steps = _STEPS.get(key)
    if steps is None:
        steps = Steps(block.g, block.m)
        if len(_STEPS) < 10_000:
            _STEPS[key] = steps
    return steps


def event_text(name, words):
    """An event code with the words it owns: ``M62 P1``, ``M66 P0 L3 Q5``, ``G96 D2000``."""
    letters = _CONSUMES.get(name, "")
    if name == "G96":
        letters = "SD"
    own = " ".join(f"{k}{words[k]:g}" for k in sorted(letters) if k in words)
    return f"{name} {own}" if own else name


def unsupported(code: str) -> str:
    """The message refusing ``code`` (a G or M code this interpreter does not run)."""
    if code in _REFUSED_HINT:
        return _REFUSED_HINT[code]
    if code in _CANNED:
        return f"canned cycle {code} is not supported"
    return f"{code} is not supported"

