"""Typed records that the planner stages hand over (docs/pipeline.md): frozen dataclasses of
arrays with one row per increment, sliced and concatenated as a whole.

    rec[i:j]                     the increments i..j-1 (views of the arrays)
    Increments.concat([a, b])    a then b
    len(rec)                     number of increments

Shapes: m increments, d axes. Units: mm, s, mm/s (stream/items.py). The numba kernels take
the flat arrays of a record, never the record.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

class Record:
    """Arrays of equal length m (or records of them), sliced and joined together."""

    @classmethod
    def _names(cls) -> tuple:
        """The field names in order: dataclasses.fields' names, kept on the class (fields()
        costs some microseconds a call)."""
        names = cls.__dict__.get("_field_names")
        if names is None:
            names = tuple(f.name for f in fields(cls))
            cls._field_names = names
        return names

    def __len__(self) -> int:
        return len(getattr(self, self._names()[0]))

    def __getitem__(self, sl: slice):
        return type(self)(*[getattr(self, name)[sl] for name in self._names()])

    @classmethod
    def concat(cls, parts):
        """The records of ``parts`` (None skipped) one after the other, or None if none."""
        parts = [p for p in parts if p is not None]
        if len(parts) <= 1:
            return parts[0] if parts else None
        out = []
        for name in cls._names():
            vals = [getattr(p, name) for p in parts]
            out.append(type(vals[0]).concat(vals) if isinstance(vals[0], Record)
                       else np.concatenate(vals))
        return cls(*out)


@dataclass(frozen=True)
class Increments(Record):
    """Nominal increments (interpolate.py -> feedrate stage 1 -> timelaw.TimeLaw), grouped by
    the stage that reads them."""

    # geometry (all stages)
    dx: np.ndarray          # (m, d) mm: increment vectors, dX_i = pos_i - pos_{i-1}
    pos: np.ndarray         # (m, d) mm: the knot at the end of each increment
    rest_after: np.ndarray  # (m,) bool: the knot at its end is a full stop
    hold: np.ndarray        # (m,) s: dwell at that stop
    line: np.ndarray        # (m,) int64: source line
    # feedrate stage 1
    feed: np.ndarray        # (m,) mm/s: path-speed cap (feed or rapid, sag and corner caps)
    kind: np.ndarray        # (m,) int64: window kind of the knot at its end (motion_types)
    # time law
    s_start: np.ndarray     # (m,) mm: path position of its start, from the program start
    s_end: np.ndarray       # (m,) mm: path position of its end
    exact: np.ndarray       # (m,) bool: a corner flank, kept at constant speed
    fixed: np.ndarray       # (m,) bool: the knot at its end stays a knot (a change of feed)
    seg: np.ndarray         # (m,) int64: ordinal of its segment in the program
    segment: np.ndarray     # (m,) object: its segments.Segment (the time law samples it)
    seg_s0: np.ndarray      # (m,) mm: path position of that segment's start


@dataclass(frozen=True)
class ServoIncrements(Record):
    """Increments of about one servo period (timelaw.TimeLaw -> feedrate stage 2, the
    servo-rate guard -> resample.ServoResampler)."""

    dx: np.ndarray          # (m, d) mm
    pos: np.ndarray         # (m, d) mm: knot at the end
    rest_after: np.ndarray  # (m,) bool
    hold: np.ndarray        # (m,) s
    line: np.ndarray        # (m,) int64
    feed: np.ndarray        # (m,) mm/s: path-speed cap of the nominal increment it lies in
    dt_grid: np.ndarray     # (m,) s: its time on the time law's grid: the servo period, or
    #                         graded so that the samples land on a fixed knot
    kind: np.ndarray        # (m,) int64: window kind of the knot at its end (RAMP, or EDGE
    #                         and WIDE around an exact corner: motion_types)


@dataclass(frozen=True)
class Timed(Record):
    """Increments with their sample times: the output of a feedrate stage."""

    inc: Record             # Increments or ServoIncrements, m rows
    dt: np.ndarray          # (m,) s: sample times after the knot rules (chapter 4)
    dt_min: np.ndarray      # (m,) s: least sample times of the velocity constraints (1xy)


@dataclass(frozen=True)
class Ticks(Record):
    """Servo-rate output: positions at t = j * servo_period for consecutive j."""

    pos: np.ndarray         # (m, d) mm
    line: np.ndarray        # (m,) int64: source line being traversed
