"""Trajectory CSV and summary writers.

    writer = TrajectoryWriter(stream, machine)
    writer.write(pos_mm, line)        # chunks of consecutive servo ticks
    summary = writer.close()          # dict of figures (see ``TrajectoryWriter.summary``)

Positions are rounded to a fixed resolution (``10**-decimals`` mm, fine enough that rounding
moves a servo-rate acceleration by at most 1e-4 of the smallest amax) and the increments are
the differences of the rounded positions, so summing the written increments gives the written
positions exactly, over any length of program. Numbers are formatted by a compiled kernel:
formatting text is the costliest part of writing the CSV (benchmarks/plan_speed.py).

Columns, in mm and s: t, x, y[, z], dx, dy[, dz], vx, vy[, vz] (mm/s), ax, ay[, az]
(mm/s^2), line. v_i = dx_i / T and a_i = (dx_i - dx_{i-1}) / T^2 are backward differences of
the written positions (T the servo period), with the machine at rest before the first row.
"""

from __future__ import annotations

import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from numba import njit

VEL_DECIMALS = 6
ACC_DECIMALS = 3


_PAIRS = np.array([ord(c) for i in range(100) for c in f"{i:02d}"], np.uint8)


@njit(cache=True)
def format_rows(vals, decimals, out, pairs):
    """Write the int64 matrix ``vals`` (m, c) as CSV rows into the uint8 buffer ``out``; the
    value v in column j stands for v * 10**-decimals[j]. Trailing fraction zeros are dropped.
    Returns the number of bytes written. Digits come two at a time from ``pairs`` (the
    200-byte table ``_PAIRS``: "00" to "99")."""
    m, c = vals.shape
    digits = np.empty(24, np.uint8)
    p = 0
    for i in range(m):
        for j in range(c):
            v = vals[i, j]
            sep = 44 if j < c - 1 else 10
            if v == 0:
                out[p] = 48
                out[p + 1] = sep
                p += 2
                continue
            d = decimals[j]
            if v < 0:
                out[p] = 45            # '-'
                p += 1
                v = -v
            k = 0                      # digits[0] is the least significant
            while v >= 100:
                r = (v % 100) * 2
                v //= 100
                digits[k] = pairs[r + 1]
                digits[k + 1] = pairs[r]
                k += 2
            if v >= 10:
                digits[k] = pairs[2 * v + 1]
                digits[k + 1] = pairs[2 * v]
                k += 2
            else:
                digits[k] = 48 + v
                k += 1
            while k <= d:              # at least one digit before the point
                digits[k] = 48
                k += 1
            z = 0                      # trailing zeros of the fraction
            while z < d and digits[z] == 48:
                z += 1
            for q in range(k - 1, d - 1, -1):
                out[p] = digits[q]
                p += 1
            if z < d:
                out[p] = 46            # '.'
                p += 1
                for q in range(d - 1, z - 1, -1):
                    out[p] = digits[q]
                    p += 1
            out[p] = sep
            p += 1
    return p


def write_rows(stream, vals, decimals):
    """Format the int64 matrix ``vals`` with ``format_rows`` and write it to ``stream``."""
    buf = np.empty(vals.size * 24, np.uint8)      # 24 bytes hold any int64 and its separator
    nbytes = format_rows(vals, decimals, buf, _PAIRS)
    stream.write(buf[:nbytes].tobytes())


def position_decimals(machine) -> int:
    """Decimals of the position resolution: 2 q / T^2 <= 1e-4 * min(amax)."""
    q = 0.5e-4 * float(np.min(machine.amax)) * machine.servo_period**2
    return int(min(12, max(6, math.ceil(-math.log10(q)))))


def _time_decimals(period: float) -> int:
    for d in range(1, 13):
        if abs(period * 10**d - round(period * 10**d)) < 1e-9 * period * 10**d:
            return d
    return 12


class TrajectoryWriter:
    """Streams servo-rate positions as CSV rows to the binary ``stream`` (None: no CSV, only
    the figures) and keeps the figures of the summary."""

    def __init__(self, stream, machine, write_header=True):
        self.stream = stream
        self.machine = machine
        self.period = machine.servo_period
        self.pdec = position_decimals(machine)
        self.q = 10.0 ** -self.pdec
        self.tdec = _time_decimals(self.period)
        self.t_unit = round(self.period * 10**self.tdec)
        self.exact_t = abs(self.t_unit - self.period * 10**self.tdec) < 1e-6
        self.n = machine.n_axes
        names = machine.axes
        self.columns = (["t"] + list(names) + [f"d{a}" for a in names] +
                        [f"v{a}" for a in names] + [f"a{a}" for a in names] + ["line"])
        self.decimals = np.array([self.tdec] + [self.pdec] * (2 * self.n) +
                                 [VEL_DECIMALS] * self.n + [ACC_DECIMALS] * self.n + [0],
                                 np.int64)
        self.j = 0
        self.last = None               # last position counts
        self.last_dx = np.zeros(self.n, np.int64)
        self.max_v = np.zeros(self.n)
        self.max_a = np.zeros(self.n)
        self.max_speed = 0.0
        self.length = 0.0
        self.start = None
        self.end = None
        if stream is not None and write_header:
            stream.write((",".join(self.columns) + "\n").encode())

    def write(self, pos, line):
        """Write positions (m, n_axes) mm for ``line`` (m,); returns them as written (rounded
        to the resolution, the same doubles the CSV's text parses to)."""
        m = len(pos)
        if m == 0:
            return np.asarray(pos, float)
        counts = np.rint(np.asarray(pos) / self.q).astype(np.int64)
        if self.last is None:
            self.last = counts[0].copy()
            self.start = counts[0] * self.q
        prev = np.vstack([self.last[None, :], counts[:-1]])
        dx = counts - prev
        prev_dx = np.vstack([self.last_dx[None, :], dx[:-1]])
        ddx = dx - prev_dx
        v = dx * (self.q / self.period)
        a = ddx * (self.q / self.period**2)
        np.maximum(self.max_v, np.max(np.abs(v), axis=0), out=self.max_v)
        np.maximum(self.max_a, np.max(np.abs(a), axis=0), out=self.max_a)
        step = np.sqrt(np.sum((dx * self.q) ** 2, axis=1))
        self.length += float(step.sum())
        self.max_speed = max(self.max_speed, float(step.max()) / self.period)
        if self.stream is not None:
            j = np.arange(self.j, self.j + m, dtype=np.int64)
            t = j * self.t_unit if self.exact_t else \
                np.rint(j * self.period * 10**self.tdec).astype(np.int64)
            vals = np.empty((m, len(self.columns)), np.int64)
            vals[:, 0] = t
            n = self.n
            vals[:, 1:1 + n] = counts
            vals[:, 1 + n:1 + 2 * n] = dx
            vals[:, 1 + 2 * n:1 + 3 * n] = np.rint(v * 10**VEL_DECIMALS)
            vals[:, 1 + 3 * n:1 + 4 * n] = np.rint(a * 10**ACC_DECIMALS)
            vals[:, -1] = line
            write_rows(self.stream, vals, self.decimals)
        self.j += m
        self.last = counts[-1].copy()
        self.last_dx = dx[-1].copy()
        self.end = counts[-1] * self.q
        return counts / 10.0**self.pdec

    def summary(self, **extra) -> dict:
        """Cycle time (s), path length (mm), samples, per-axis peak |v| and |a| as fractions
        of the limits, start and end positions (mm), and anything in ``extra``."""
        names = self.machine.axes
        out = {
            "cycle_time_s": (self.j - 1) * self.period if self.j else 0.0,
            "samples": self.j,
            "servo_period_s": self.period,
            "path_length_mm": self.length,
            "max_path_speed_mm_s": self.max_speed,
            "max_velocity_mm_s": dict(zip(names, self.max_v.tolist(), strict=False)),
            "max_acceleration_mm_s2": dict(zip(names, self.max_a.tolist(), strict=False)),
            "velocity_fraction_of_limit": dict(zip(names, (self.max_v / self.machine.vmax)
                                                   .tolist(), strict=False)),
            "acceleration_fraction_of_limit": dict(zip(names, (self.max_a / self.machine.amax)
                                                       .tolist(), strict=False)),
            "position_resolution_mm": self.q,
            "start_mm": None if self.start is None else self.start.tolist(),
            "end_mm": None if self.end is None else self.end.tolist(),
        }
        out.update(extra)
        return out


@contextmanager
def atomic_output(path: str | Path):
    """Binary file handle that replaces ``path`` only when the block succeeds; on an error the
    temporary file is removed and nothing is left behind. A symbolic link is followed (its
    target is replaced); a path that is not a regular file (/dev/null, a FIFO) is written to
    directly, as there is nothing there to leave half-written."""
    if os.path.exists(path) and not os.path.isfile(path):
        # /dev/stdout into a pipe resolves to a name that is not in the file system: open
        # the path as given
        with open(path, "wb") as f:
            yield f
        return
    path = Path(os.path.realpath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)      # the mode an ordinary new file gets, not mkstemp's 0600
    try:
        with os.fdopen(fd, "wb", buffering=1 << 20) as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


#: Columns of the errors CSV written by ``cncinterp simulate``.
ERROR_COLUMNS = ("t", "x_ref", "y_ref", "x", "y", "e_x", "e_y", "e_contour", "e_tangential",
                 "i_x", "i_y", "saturation")
#: Decimals of lengths (mm) and currents (A) in the errors CSV: 0.1 nm and 1 uA.
ERROR_MM_DECIMALS = 7
CURRENT_DECIMALS = 6


class ErrorsWriter:
    """Streams the simulation's rows as CSV to the binary ``stream`` (None: nothing written).
    Input columns are SI (m, A) as ``simulate.Simulator`` produces them; rows are mm, s, A."""

    def __init__(self, stream, period):
        self.stream = stream
        self.tdec = _time_decimals(period)
        self.period = period
        d = [self.tdec] + [ERROR_MM_DECIMALS] * 8 + [CURRENT_DECIMALS] * 2 + [0]
        self.decimals = np.array(d, np.int64)
        self.rows = 0
        if stream is not None:
            stream.write((",".join(ERROR_COLUMNS) + "\n").encode())

    def write(self, cols):
        m = len(cols["t"])
        self.rows += m
        if self.stream is None or m == 0:
            return
        mm = 1e3 * 10.0**ERROR_MM_DECIMALS
        vals = np.empty((m, len(ERROR_COLUMNS)), np.int64)
        vals[:, 0] = np.rint(cols["t"] * 10.0**self.tdec)
        vals[:, 1:3] = np.rint(cols["ref"] * mm)
        vals[:, 3:5] = np.rint(cols["pos"] * mm)
        vals[:, 5:7] = np.rint(cols["e"] * mm)
        vals[:, 7] = np.rint(cols["e_contour"] * mm)
        vals[:, 8] = np.rint(cols["e_tangential"] * mm)
        vals[:, 9:11] = np.rint(cols["current"] * 10.0**CURRENT_DECIMALS)
        vals[:, 11] = cols["sat"]
        write_rows(self.stream, vals, self.decimals)


class TrajectoryFormatError(ValueError):
    """A trajectory CSV that cannot be read; ``line`` is its 1-based line number."""

    def __init__(self, line: int, message: str):
        super().__init__(f"{line}: {message}")
        self.line = line
        self.message = message


#: Rows parsed per block when reading a trajectory CSV.
READ_BLOCK = 65536


def is_trajectory_header(first_line: bytes) -> bool:
    """Whether ``first_line`` is the header row ``plan`` writes (t, x, y, ...)."""
    names = first_line.decode("ascii", "replace").strip().split(",")
    return len(names) >= 3 and names[:3] == ["t", "x", "y"]


def coarsest_resolution(machine) -> float:
    """The coarsest position resolution (mm) ``simulate`` accepts in a trajectory CSV for
    ``machine``: 100 times what ``plan`` writes, so that the rounding moves the reference's
    servo-rate acceleration by at most 1 % of the smallest amax (every controller but SF
    differentiates the reference)."""
    return 100.0 * 10.0 ** -position_decimals(machine)


def read_trajectory(lines, header: bytes, period: float | None = None,
                    coarsest: float | None = None):
    """Yield (t s (m,), xy mm (m, 2)) blocks from the rows of a trajectory CSV (``lines``
    iterates its rows as bytes after the ``header`` row). Raises TrajectoryFormatError naming
    the line of a row that is not numbers or has the wrong number of fields, of a time step
    other than ``period`` (s; when given), of the first move when the positions are rounded
    coarser than ``coarsest`` (mm; when given; see ``position_resolution``), or the header's
    line when no row follows."""
    names = header.decode("ascii", "replace").strip().split(",")
    cols = (names.index("t"), names.index("x"), names.index("y"))
    block, first, last_t = [], 2, None
    resolution = _ResolutionCheck(coarsest, period)

    def parsed():
        t, xy = _parse_block(block, first, len(names), cols)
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
        raise TrajectoryFormatError(2, "no rows after the header")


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
    return data[:, 0], data[:, 1:3]
