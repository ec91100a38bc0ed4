"""Time outside motion: the machine file's ``[times]`` as rests in the planned trajectory.

    timer = OutsideMotion(machine.times)          # {"tool_change": 8.0, ...} seconds
    items = timer.wrap(interp.run(lines), interp)  # segments and Stops, with the rests
    timer.summary()                                # counts and seconds by kind

Each M6 (``tool_change``), M3/M4 from a stopped spindle (``spindle_start``), M5 of a turning
spindle (``spindle_stop``) and M0/M1 (``pause``) makes the machine come to rest where the
program is and wait that many seconds (a ``Stop`` with a hold, as a G4 dwell: the time split
counts it under stops/dwells). A kind whose time is 0 or not given adds no rest; its
occurrences are still counted, and a program's pauses without a ``pause`` time are reported
as not timed. An event's rest comes before the next motion the interpreter yields (with
cutter compensation on, whose look-ahead holds one move back, one move earlier). Units: s.
"""

from __future__ import annotations

from .config import TIME_KINDS
from ..stream.items import Stop

#: Kind -> what a person calls one occurrence (singular, plural).
NAMES = {"tool_change": ("tool change", "tool changes"),
         "spindle_start": ("spindle start", "spindle starts"),
         "spindle_stop": ("spindle stop", "spindle stops"),
         "pause": ("pause", "pauses")}
PAUSE_REASONS = ("M0", "M1")


class OutsideMotion:
    """Counts the events of each kind and turns them into rests (see the module docstring);
    ``times`` maps a kind of config.TIME_KINDS to seconds."""

    def __init__(self, times: dict):
        self.times = dict(times)
        self.counts = dict.fromkeys(TIME_KINDS, 0)
        self.spindle_on = False
        self._seen = 0

    def kinds_of(self, word: str) -> list:
        """The kinds an interpreter event word (``M6``, ``M3``...) is, updating the spindle."""
        kinds = []
        if word == "M6":
            kinds.append("tool_change")
        elif word in ("M3", "M4"):
            if not self.spindle_on:
                kinds.append("spindle_start")
            self.spindle_on = True
        elif word == "M5":
            if self.spindle_on:
                kinds.append("spindle_stop")
            self.spindle_on = False
        return kinds

    def rests(self, events) -> list:
        """Stops for the new interpreter ``events`` (items.Event)."""
        out = []
        for event in events:
            for kind in self.kinds_of(event.word):
                self.counts[kind] += 1
                if self.times.get(kind, 0.0) > 0.0:
                    out.append(Stop(event.line, hold=self.times[kind], reason=kind))
        return out

    def pause(self, stop: Stop) -> Stop:
        """An M0/M1 Stop, counted and lengthened by the pause time."""
        self.counts["pause"] += 1
        extra = self.times.get("pause", 0.0)
        return Stop(stop.line, stop.hold + extra, stop.reason) if extra > 0.0 else stop

    def wrap(self, items, interp):
        """``items`` (the interpreter's output) with a rest Stop before each item for the
        events ``interp`` recorded since the one before, and M0/M1 Stops lengthened."""
        for item in items:
            events = interp.events
            if len(events) > self._seen:
                yield from self.rests(events[self._seen:])
                self._seen = len(events)
            if isinstance(item, Stop) and item.reason in PAUSE_REASONS:
                item = self.pause(item)
            yield item

    def summary(self) -> dict:
        """Per kind: count, seconds each (None when the machine file gives none) and seconds
        in all; ``time_s`` the total, ``untimed`` the kinds that occur without a time."""
        kinds = {}
        for kind in TIME_KINDS:
            each = self.times.get(kind)
            kinds[kind] = {"count": self.counts[kind], "each_s": each,
                           "time_s": self.counts[kind] * (each or 0.0)}
        return {"kinds": kinds, "time_s": sum(k["time_s"] for k in kinds.values()),
                "untimed": [k for k in TIME_KINDS if self.counts[k] and k not in self.times]}


def describe(s: dict) -> list[str]:
    """The summary's rows for an ``OutsideMotion.summary`` dict."""
    parts = []
    for kind, k in s["kinds"].items():
        if not k["count"]:
            continue
        name = NAMES[kind][k["count"] != 1]
        if k["each_s"] is None:
            parts.append(f"{k['count']} {name} (not timed: no times.{kind})")
        else:
            parts.append(f"{k['count']} {name} {k['time_s']:.3f} s")
    if not parts:
        return ["outside motion none of M6, M3/M4, M5, M0/M1"]
    return [f"outside motion {s['time_s']:.3f} s: " + ", ".join(parts)]
