"""The trajectory CSV writer.

    writer = TrajectoryWriter(stream, machine)
    written = writer.write(pos_mm, line)   # chunks of consecutive servo ticks, (m, n) mm
    summary = writer.summary()             # dict of figures (see ``TrajectoryWriter.summary``)
    # TrajectoryWriter(stream, machine, threaded=True): the text by a thread; writer.close()

Positions are rounded to a fixed resolution (``10**-decimals`` mm, fine enough that rounding
moves a servo-rate acceleration by at most 1e-4 of the smallest amax) and the increments are
the differences of the rounded positions, so summing the written increments gives the written
positions exactly, over any length of program.

The second line records what the file was planned for, as ``# key=value`` pairs:
``# servo_period=4e-05 axes=x,y vmax=200.0,200.0 amax=5000.0,5000.0 resolution=1e-10`` (s,
axis names, mm/s, mm/s^2 per axis, mm), and ``jmax=...`` (mm/s^3 per axis, inf for none) on
a machine with jerk limits; readers that skip ``#`` comments read the rows as
before. Columns, in mm and s: t, x, y[, z], dx, dy[, dz], vx, vy[, vz] (mm/s), ax, ay[, az]
(mm/s^2), line; with more axes each declared axis has its four columns, in the order x y z a
b c u v w, the rotary a b c in deg, deg/s, deg/s^2, and the ``#`` line then ends with
``units=mm,mm,mm,deg`` (one per axis; the resolution is the same number in mm and deg).
v_i = dx_i / T and a_i = (dx_i - dx_{i-1}) / T^2 are backward differences of the written
positions (T the servo period), with the machine at rest before the first row.
"""

from __future__ import annotations


import numpy as np

from ..machine.config import axis_unit, linear_columns
from ..jit import kernel
from .rows import RowStream, time_decimals, write_rows

VEL_DECIMALS = 6
ACC_DECIMALS = 3


def position_decimals(machine) -> int:
    """Decimals of the position resolution: 2 q / T^2 <= 1e-4 * min(amax)."""
    q = 0.5e-4 * float(np.min(machine.amax)) * (machine.servo_period * machine.servo_period)
    return next((d for d in range(6, 12) if 1.0 / 10**d <= q), 12)


def metadata_line(machine, resolution) -> str:
    """The ``# key=value`` line of a trajectory CSV planned for ``machine`` at the position
    ``resolution`` (mm)."""
    def floats(values):
        return ",".join(repr(float(v)) for v in values)
    units = [axis_unit(a) for a in machine.axes]
    named = f" units={','.join(units)}" if "deg" in units else ""    # only with A B C
    return (f"# servo_period={float(machine.servo_period)!r} axes={','.join(machine.axes)} "
            f"vmax={floats(machine.vmax)} amax={floats(machine.amax)} "
            f"resolution={float(resolution)!r}{named}"
            + (f" jmax={floats(machine.jmax)}" if machine.jerk_limited else "") + "\n")


class TrajectoryWriter:
    """Streams servo-rate positions as CSV rows to the binary ``stream`` (None: no CSV, only
    the figures; an ``output.parquet.ParquetSink``: Parquet row groups) and keeps the figures
    of the summary. ``threaded``: the CSV text is formatted and written by a thread
    (``rows.RowStream``), and ``close()`` must follow the last ``write``."""

    def __init__(self, stream, machine, write_header=True, threaded=False):
        self.stream = stream
        self.machine = machine
        self.period = machine.servo_period
        self.pdec = position_decimals(machine)
        self.q = 1.0 / 10**self.pdec
        self.tdec = time_decimals(self.period)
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
        self.padding = 0               # rest ticks before the first and after the last tick
        self.padded = 0                # those written (not in the cycle time)
        self.last = None               # last position counts
        self.last_dx = np.zeros(self.n, np.int64)
        self.max_v = np.zeros(self.n)
        self.max_a = np.zeros(self.n)
        self.max_j = np.zeros(self.n) if machine.jerk_limited else None
        self.tail = None               # the last three position counts, for the jerk
        self.max_speed = 0.0
        self.length = 0.0
        #: With a rotary axis, the columns of the linear axes: the path length and speed
        #: (mm, mm/s) are theirs (None: every axis, the kernel's own figures).
        self.linear = linear_columns(names)
        self.start = None
        self.end = None
        self.sink = hasattr(stream, "write_rows")     # an output.parquet.ParquetSink
        if self.sink:
            stream.start(self.columns, metadata_line(machine, self.q))
        elif stream is not None and write_header:
            stream.write((",".join(self.columns) + "\n" + metadata_line(machine, self.q))
                         .encode())
        self._rows = RowStream(stream, self.decimals) if threaded and stream is not None \
            and not self.sink else None

    def write(self, pos, line):
        """Write positions (m, n_axes) mm for ``line`` (m,); returns them as written (rounded
        to the resolution, the same doubles the CSV's text parses to)."""
        m = len(pos)
        if m == 0:
            return np.asarray(pos, float)
        pos = np.asarray(pos, float)
        if self.last is None:
            self.last = np.rint(pos[0] / self.q).astype(np.int64)
            self.start = self.last * self.q
        rows = self.stream is not None
        vals = np.empty((m if rows else 0, len(self.columns)), np.int64)
        counts, dx, step, written = _rows(
            pos, self.q, self.last, self.last_dx, self.q / self.period, self.q / (self.period * self.period),
            self.max_v, self.max_a, vals, self.j, self.t_unit, self.period,
            float(10**self.tdec), self.exact_t, np.asarray(line, np.int64),
            float(10**VEL_DECIMALS), float(10**ACC_DECIMALS), float(10**self.pdec))
        if self.linear is not None:      # the path of the linear axes: no degrees in it
            dx_linear = dx[:, self.linear].astype(float)
            step = np.sqrt(np.sum(dx_linear * dx_linear, axis=1)) * self.q
        self.length += float(step.sum())
        self.max_speed = max(self.max_speed, float(step.max()) / self.period)
        if self.max_j is not None:
            self._jerk(counts)
        if self.sink:
            self.stream.write_rows(vals, self.decimals)
        elif self._rows is not None:
            self._rows.write(vals)
        elif rows:
            write_rows(self.stream, vals, self.decimals)
        self.j += m
        self.last = counts[-1].copy()
        self.last_dx = dx[-1].copy()
        self.end = counts[-1] * self.q
        return written

    def _jerk(self, counts):
        """Raise ``max_j`` (mm/s^3) by the third differences of the written counts, the
        machine at rest before the first row."""
        before = np.repeat(counts[:1], 3, axis=0) if self.tail is None else self.tail
        both = np.concatenate([before, counts])
        if len(both) > 3:
            third = np.abs(np.diff(both, 3, axis=0)).max(axis=0)
            np.maximum(self.max_j, third * (self.q / (self.period * self.period * self.period)), out=self.max_j)
        self.tail = both[-3:]

    def close(self, abandon=False):
        """Wait until every row is in the stream (``threaded``); ``abandon``, on an error:
        drop what is not written yet. Raises an error of the stream's writes."""
        if self._rows is not None:
            self._rows.close(abandon)

    def summary(self, **extra) -> dict:
        """Cycle time (s), path length (mm), samples, per-axis peak |v| and |a| as fractions
        of the limits, start and end positions (mm), and anything in ``extra``."""
        names = self.machine.axes
        out = {
            "cycle_time_s": (self.j - 1 - self.padded) * self.period if self.j else 0.0,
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
        if self.max_j is not None:
            limits = self.machine.jmax
            out["max_jerk_mm_s3"] = dict(zip(names, self.max_j.tolist(), strict=False))
            out["jerk_fraction_of_limit"] = {
                a: (float(j / lim) if np.isfinite(lim) else None)
                for a, j, lim in zip(names, self.max_j, limits, strict=False)}
            out["jmax_mm_s3"] = {a: (float(lim) if np.isfinite(lim) else None)
                                 for a, lim in zip(names, limits, strict=False)}
            # what rounding the positions to q allows a third difference beyond jmax
            out["jerk_rounding_mm_s3"] = 4.0 * self.q / (self.period * self.period * self.period)
        out.update(extra)
        return out


def _rows_numpy(pos, q, last, last_dx, v_scale, a_scale, max_v, max_a, vals, j0, t_unit,
                period, t_scale, exact_t, line, v_dec, a_dec, p_scale):
    """``_rows`` in numpy (the same numbers) for the kernels' Python phase (jit.py)."""
    n = pos.shape[1]
    counts = np.rint(pos / q).astype(np.int64)
    dx = np.diff(counts, axis=0, prepend=last[None, :])
    v = dx * v_scale
    a = np.diff(dx, axis=0, prepend=last_dx[None, :]) * a_scale
    np.maximum(max_v, np.abs(v).max(axis=0), out=max_v)
    np.maximum(max_a, np.abs(a).max(axis=0), out=max_a)
    if len(vals):
        j = np.arange(j0, j0 + len(pos))
        vals[:, 0] = j * t_unit if exact_t else np.rint(j * period * t_scale)
        vals[:, 1:1 + n], vals[:, 1 + n:1 + 2 * n] = counts, dx
        vals[:, 1 + 2 * n:1 + 3 * n] = np.rint(v * v_dec)
        vals[:, 1 + 3 * n:1 + 4 * n] = np.rint(a * a_dec)
        vals[:, 1 + 4 * n] = line
    x = dx * q
    sq = x[:, 0] * x[:, 0]
    for k in range(1, n):                  # the kernel's order of summation
        sq = sq + x[:, k] * x[:, k]
    return counts, dx, np.sqrt(sq), counts / p_scale


@kernel(python=_rows_numpy)
def _rows(pos, q, last, last_dx, v_scale, a_scale, max_v, max_a, vals, j0, t_unit, period,
          t_scale, exact_t, line, v_dec, a_dec, p_scale):
    """Position counts (m, n) of ``pos`` (mm) at the resolution ``q`` (mm) and their
    differences dx, after the counts ``last`` and the difference ``last_dx`` before them;
    the length (m,) mm of each step (portable_math.row_norms' value) and the positions
    as written (counts / ``p_scale``, mm); the peak |v| and |a| (mm/s, mm/s^2: dx times
    ``v_scale``, its difference times ``a_scale``) raised in ``max_v`` and ``max_a``; the
    integer rows of the CSV in ``vals`` unless it has no rows (t from tick ``j0``: j
    ``t_unit``, or rint(j ``period`` ``t_scale``) where the period has no exact decimal; v, a
    scaled by ``v_dec``, ``a_dec``)."""
    m, n = pos.shape
    counts = np.empty((m, n), np.int64)
    dx = np.empty((m, n), np.int64)
    step = np.empty(m)
    written = np.empty((m, n))
    for i in range(m):
        sq = 0.0
        for k in range(n):
            c = np.int64(np.rint(pos[i, k] / q))
            d = c - (last[k] if i == 0 else counts[i - 1, k])
            dd = d - (last_dx[k] if i == 0 else dx[i - 1, k])
            counts[i, k] = c
            dx[i, k] = d
            written[i, k] = c / p_scale
            x = d * q
            sq = x * x if k == 0 else sq + x * x
            v = d * v_scale
            a = dd * a_scale
            max_v[k] = max(max_v[k], abs(v))
            max_a[k] = max(max_a[k], abs(a))
            if len(vals):
                vals[i, 1 + k] = c
                vals[i, 1 + n + k] = d
                vals[i, 1 + 2 * n + k] = np.int64(np.rint(v * v_dec))
                vals[i, 1 + 3 * n + k] = np.int64(np.rint(a * a_dec))
        if len(vals):
            j = j0 + i
            vals[i, 0] = j * t_unit if exact_t else np.int64(np.rint(j * period * t_scale))
            vals[i, 1 + 4 * n] = line[i]
        step[i] = np.sqrt(sq)
    return counts, dx, step, written
