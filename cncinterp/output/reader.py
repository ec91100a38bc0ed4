"""The trajectory CSV reader: what the file was planned for, then blocks of (t, xy), with the
file's line on every error.

    if is_trajectory_header(first_line):
        info, rows = read_metadata(lines)        # info None for a file without the # line
        for t_s, xy_mm in read_trajectory(rows, first_line, period, coarsest):
            ...
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain

import numpy as np

from .trajectory import position_decimals


class TrajectoryFormatError(ValueError):
    """A trajectory CSV that cannot be read; ``line`` is its 1-based line number."""

    def __init__(self, line: int, message: str):
        super().__init__(f"{line}: {message}")
        self.line = line
        self.message = message

    def __reduce__(self):
        return type(self), (self.line, self.message), self.__dict__


#: Rows parsed per block when reading a trajectory CSV.
READ_BLOCK = 65536


def is_trajectory_header(first_line: bytes) -> bool:
    """Whether ``first_line`` is the header row ``plan`` writes (t, x, y, ...)."""
    names = first_line.decode("ascii", "replace").strip().split(",")
    return len(names) >= 3 and names[:3] == ["t", "x", "y"]


@dataclass(frozen=True)
class TrajectoryInfo:
    """What a trajectory CSV's ``#`` line says it was planned for: servo period (s), axis
    names, per-axis vmax (mm/s) and amax (mm/s^2), position resolution (mm)."""

    servo_period: float
    axes: tuple
    vmax: np.ndarray
    amax: np.ndarray
    resolution: float
    jmax: np.ndarray = None          # mm/s^3 per axis (inf: none), from ``jmax=`` if given

    @property
    def jerk_limited(self) -> bool:
        return self.jmax is not None and bool(np.any(np.isfinite(self.jmax)))

    def disagreements(self, machine) -> list:
        """What ``machine`` says otherwise, as phrases ("servo period 4e-05 s, not 0.001 s")."""
        out = []
        if not np.isclose(machine.servo_period, self.servo_period, rtol=1e-9, atol=0.0):
            out.append(f"servo period {self.servo_period:g} s, not {machine.servo_period:g} s")
        for i, a in enumerate(self.axes):
            if a not in machine.axes:
                out.append(f"axis {a}, which the machine does not have")
                continue
            j = machine.axes.index(a)
            for key, unit in (("vmax", "mm/s"), ("amax", "mm/s^2")):
                mine, theirs = getattr(self, key)[i], getattr(machine, key)[j]
                if not np.isclose(mine, theirs, rtol=1e-9, atol=0.0):
                    out.append(f"{a} {key} {mine:g} {unit}, not {theirs:g}")
        return out


def read_metadata(lines):
    """The ``TrajectoryInfo`` of the line after the header when it is a ``#`` line (None
    otherwise), and the rows (an iterator of the remaining lines, that line included when it
    is a row). Raises TrajectoryFormatError on line 2 when a key is missing or malformed."""
    lines = iter(lines)
    second = next(lines, None)
    if second is None:
        return None, iter(())
    if not second.startswith(b"#"):
        return None, chain([second], lines)
    return parse_metadata(second), chain([second], lines)


def parse_metadata(line: bytes) -> TrajectoryInfo:
    """The ``TrajectoryInfo`` of a ``# key=value ...`` line (keys beyond the five and
    ``jmax`` ignored)."""
    pairs = dict(p.split("=", 1) for p in line.decode("ascii", "replace").lstrip("#").split()
                 if "=" in p)
    try:
        axes = tuple(pairs["axes"].split(","))
        vmax, amax = (np.array([float(v) for v in pairs[k].split(",")]) for k in ("vmax", "amax"))
        jmax = np.array([float(v) for v in pairs["jmax"].split(",")]) if "jmax" in pairs \
            else None
        info = TrajectoryInfo(float(pairs["servo_period"]), axes, vmax, amax,
                              float(pairs["resolution"]), jmax)
    except (KeyError, ValueError) as exc:
        raise TrajectoryFormatError(2, f"the # line needs servo_period, axes, vmax, amax and "
                                       f"resolution as key=value ({exc})") from None
    if len(vmax) != len(axes) or len(amax) != len(axes) or not info.servo_period > 0 or \
            (jmax is not None and len(jmax) != len(axes)):
        raise TrajectoryFormatError(2, "the # line's vmax and amax need one value per axis, "
                                       "and its servo period must be positive")
    return info


def coarsest_resolution(machine) -> float:
    """The coarsest position resolution (mm) ``simulate`` accepts in a trajectory CSV for
    ``machine``: 100 times what ``plan`` writes, so that the rounding moves the reference's
    servo-rate acceleration by at most 1 % of the smallest amax (every controller but SF
    differentiates the reference)."""
    return 100.0 * 10.0 ** -position_decimals(machine)


def read_trajectory(lines, header: bytes, period: float | None = None,
                    coarsest: float | None = None):
    """Yield (t s (m,), xy mm (m, 2)) blocks from the rows of a trajectory CSV (``lines``
    iterates its lines as bytes after the ``header`` row; a ``#`` line first is skipped).
    Raises TrajectoryFormatError naming the line of a row that is not numbers or has the wrong
    number of fields, of a time step other than ``period`` (s; when given), of the first move
    when the positions are rounded coarser than ``coarsest`` (mm; when given; see
    ``position_resolution``), or the header's line when no row follows."""
    names = header.decode("ascii", "replace").strip().split(",")
    cols = (names.index("t"), names.index("x"), names.index("y"))
    block, first, last_t = [], 2, None
    resolution = _ResolutionCheck(coarsest, period)
    lines, first = _after_metadata(lines)

    def parsed():
        data = _parse_block(block, first, len(names), cols)
        t, xy = data[:, 0], data[:, 1:3]
        if period is not None:
            _check_steps(t if last_t is None else np.r_[last_t, t], period,
                         first if last_t is None else first - 1)
        resolution.check(xy, first)
        return t, xy

    for raw in lines:
        block.append(raw)
        if len(block) == READ_BLOCK:
            t, xy = parsed()
            yield t, xy
            first, last_t, block = first + len(block), t[-1], []
    if block:
        yield parsed()
    elif last_t is None:
        raise TrajectoryFormatError(first, "no rows after the header")


def _after_metadata(lines):
    """The rows of ``lines`` (after the header) without a leading ``#`` line, and the line
    number of the first row."""
    lines = iter(lines)
    second = next(lines, None)
    if second is not None and second.startswith(b"#"):
        return lines, 3                 # the metadata line (see ``read_metadata``)
    return (iter(()) if second is None else chain([second], lines)), 2


def read_rows(lines, header: bytes):
    """Yield every column of a CSV's rows as float blocks (m, n) (``lines`` iterates its lines
    as bytes after the ``header`` row; a ``#`` line first is skipped), for the plots of both
    kinds of CSV. Raises TrajectoryFormatError as ``read_trajectory`` does."""
    n = len(header.decode("ascii", "replace").strip().split(","))
    lines, first = _after_metadata(lines)
    block, any_rows = [], False
    for raw in lines:
        block.append(raw)
        if len(block) == READ_BLOCK:
            yield _parse_block(block, first, n, tuple(range(n)))
            first, block, any_rows = first + len(block), [], True
    if block:
        yield _parse_block(block, first, n, tuple(range(n)))
    elif not any_rows:
        raise TrajectoryFormatError(first, "no rows after the header")


def position_resolution(pos, max_decimals=15):
    """The step (mm) that positions ``pos`` (m, n) mm are rounded to: the greatest common
    divisor of their steps at the fewest decimals that represent them, or None while they do
    not move."""
    pos = np.asarray(pos, float)
    for d in range(max_decimals + 1):
        scaled = pos * 10.0**d
        if len(pos) and np.max(np.abs(scaled)) > 2.0**52:
            return None                # no finer step is representable
        counts = np.rint(scaled)
        if np.all(np.abs(scaled - counts) <= 16 * np.finfo(float).eps *
                  np.maximum(np.abs(scaled), 1.0)):        # text's rounding, not the data's
            steps = np.abs(np.diff(counts.astype(np.int64), axis=0)).ravel()
            steps = steps[steps > 0]
            return float(np.gcd.reduce(steps)) * 10.0**-d if len(steps) else None
    return None


class _ResolutionCheck:
    """Refuses positions rounded coarser than ``coarsest`` mm (None: any), judged once, on
    the first rows that move (the rest of a file is written at the same resolution)."""

    def __init__(self, coarsest, period):
        self.coarsest = coarsest
        self.period = period
        self.last = None               # the last row of a block that did not move

    def check(self, xy, first_row):
        """Check the block ``xy`` (m, 2) mm whose first row is at line ``first_row``."""
        if self.coarsest is None:
            return
        pos = xy if self.last is None else np.vstack([self.last, xy])
        q = position_resolution(pos)
        if q is None:
            self.last = xy[-1:]
            return
        limit, self.coarsest = self.coarsest, None
        if q > limit * (1 + 1e-9):
            moved = int(np.nonzero(np.any(np.diff(pos, axis=0) != 0.0, axis=1))[0][0])
            row = first_row + moved + (1 if self.last is None else 0)
            noise = "" if not self.period else \
                f" ({2.0 * q / self.period**2:.3g} mm/s^2 of acceleration noise)"
            raise TrajectoryFormatError(
                row, f"positions are rounded to {q:.3g} mm{noise}, too coarse for the "
                     f"controllers, which differentiate the reference: {limit:.3g} mm or "
                     f"finer is needed (plan the program for this machine, or simulate the "
                     f"G-code itself)")


def _check_steps(t, period, first_row):
    """Raise on the first row of ``t`` (the first at line ``first_row``) that does not follow
    its predecessor by one servo ``period``."""
    bad = np.nonzero(np.abs(np.diff(t) - period) > 1e-6 * period + 1e-12)[0]
    if len(bad):
        i = int(bad[0])
        raise TrajectoryFormatError(
            first_row + i + 1, f"t steps by {t[i + 1] - t[i]:.9g} s but the machine's servo "
                               f"period is {period:.9g} s (give the machine it was planned for)")


def _parse_block(block, first, n_fields, cols):
    try:
        # every row has n_fields fields (counted at C speed), then only t, x, y are parsed
        if b"".join(block).count(b",") != len(block) * (n_fields - 1):
            raise ValueError
        data = np.loadtxt(block, delimiter=",", ndmin=2, usecols=cols)
        if not np.all(np.isfinite(data)):
            raise ValueError
    except ValueError:
        for i, raw in enumerate(block):
            fields = raw.decode("ascii", "replace").strip().split(",")
            try:
                values = [float(f) for f in fields]
            except ValueError:
                raise TrajectoryFormatError(first + i, "expected numbers separated by commas")\
                    from None
            if len(values) != n_fields:
                raise TrajectoryFormatError(first + i, f"expected {n_fields} fields, got "
                                                       f"{len(values)}")
            if not all(np.isfinite(values[c]) for c in cols):
                raise TrajectoryFormatError(first + i, "non-finite number")
        raise
    return data
