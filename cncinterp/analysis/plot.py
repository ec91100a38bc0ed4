"""Figures of trajectory and errors CSVs (matplotlib, no display needed).

    plot_files(["traj.csv"], "traj.png", limits)                  # path, v and a per axis
    plot_files(["sf.csv", "pid.csv"], "cmp.png", limits, labels)  # errors, overlaid

A trajectory CSV (from ``plan``) gives the path (XY, and Z against time when the file has Z)
and each axis's velocity and acceleration against time with the limits drawn: the file's own
(its ``#`` line) or, for an older file, those of ``limits`` (a machine; ``limits_source`` says
which, and the titles repeat it). Errors CSVs (from ``simulate``) give the reference path with
each controller's path drawn at the reference plus its contour error, magnified by a stated
factor, along the path normal, and the contour error against time; several files are overlaid
and labelled, as the thesis's figures 3.14, 3.15 and 3.18 compare controllers.

Files are read in blocks and reduced as they stream, so memory stays flat for any length of
program: every curve against time is drawn as the minimum-maximum envelope of at most
``MAX_BINS`` equal runs of ticks (each run a power of two of them, so the envelope does not
depend on the blocks), and paths from at most ``MAX_POINTS`` points, every k-th tick.
"""

from __future__ import annotations

import math
from contextlib import closing
from pathlib import Path

import numpy as np

from ..output import ERROR_COLUMNS, is_trajectory_header, read_metadata, read_rows
from ..output.parquet import is_parquet_name
from ..output.reader import TrajectoryFormatError

#: Bins of the min-max envelope of a curve against time.
MAX_BINS = 2000
#: Points of a decimated path.
MAX_POINTS = 20000


class PlotError(ValueError):
    """Files that cannot be plotted together."""


class Envelope:
    """Running minimum and maximum of columns over runs of ``width`` consecutive rows; the
    width doubles (neighbouring runs merge) whenever there would be more than ``max_bins``."""

    def __init__(self, max_bins=MAX_BINS):
        self.max_bins = max_bins
        self.width = 1
        self.n = 0
        self.t, self.lo, self.hi = [], [], []

    def add(self, t, values):
        """Rows ``values`` (m, k) at times ``t`` (m,), in order."""
        while True:
            fill = min((-self.n) % self.width, len(t))   # rows that close the open run
            new = -(-(len(t) - fill) // self.width)
            if len(self.t) + new <= self.max_bins:
                break
            self._merge()
        if fill:
            self.lo[-1] = np.minimum(self.lo[-1], values[:fill].min(axis=0))
            self.hi[-1] = np.maximum(self.hi[-1], values[:fill].max(axis=0))
        if new:
            rest = values[fill:]
            edges = np.arange(0, len(rest), self.width)
            self.t.extend(t[fill:][edges])
            self.lo.extend(np.minimum.reduceat(rest, edges, axis=0))
            self.hi.extend(np.maximum.reduceat(rest, edges, axis=0))
        self.n += len(t)

    def _merge(self):
        """Double the run width: merge runs pairwise (an odd last one stays open)."""
        self.t = self.t[::2]
        lo, hi = self.lo, self.hi
        self.lo = [np.minimum(lo[i], lo[i + 1]) if i + 1 < len(lo) else lo[i]
                   for i in range(0, len(lo), 2)]
        self.hi = [np.maximum(hi[i], hi[i + 1]) if i + 1 < len(hi) else hi[i]
                   for i in range(0, len(hi), 2)]
        self.width *= 2

    def arrays(self):
        """Bin start times (b,), minima (b, k), maxima (b, k)."""
        return np.array(self.t), np.array(self.lo), np.array(self.hi)


class Stride:
    """Every ``step``-th row of a stream (row 0, step, 2 step, ...); the step doubles whenever
    more than ``max_points`` rows would be kept."""

    def __init__(self, max_points=MAX_POINTS):
        self.max_points = max_points
        self.step = 1
        self.n = 0
        self.rows = []

    def add(self, values):
        """Rows ``values`` (m, k), in order."""
        while True:
            first = (-self.n) % self.step
            kept = values[first::self.step].copy()      # not a view of the block
            if sum(len(r) for r in self.rows) + len(kept) <= self.max_points:
                break
            whole = np.concatenate(self.rows) if self.rows else values[:0]
            self.rows = [whole[::2]]
            self.step *= 2
        self.rows.append(kept)
        self.n += len(values)

    def array(self):
        """The kept rows (p, k)."""
        return np.concatenate(self.rows)


def _scan(path):
    """Read ``path`` in blocks: its kind, column names, TrajectoryInfo (None if the file does
    not say) and the reduced data (see ``_Reduced``)."""
    if is_parquet_name(path):
        from ..output.parquet import ParquetLines, ParquetMissing
        try:
            f = ParquetLines(path)
        except (ParquetMissing, TrajectoryFormatError) as exc:
            raise PlotError(f"{path}: {exc}") from None
    else:
        f = open(path, "rb")
    with closing(f):
        header = f.readline()
        names = header.decode("ascii", "replace").strip().split(",")
        info, rows = None, f
        if is_trajectory_header(header):
            kind = "trajectory"
            info, rows = read_metadata(f)
        elif tuple(names) == ERROR_COLUMNS:
            kind = "errors"
        else:
            raise PlotError(f"{path}:1: neither a trajectory CSV (plan) nor an errors CSV "
                            f"(simulate)")
        reduced = _Reduced(kind, names)
        try:
            for block in read_rows(rows, header):
                reduced.add(block)
        except TrajectoryFormatError as exc:
            raise PlotError(f"{path}:{exc.line}: {exc.message}") from None
    return kind, info, reduced


class _Reduced:
    """What the figures draw of one file: the decimated path, envelopes against time, and
    the exact largest |contour error| (errors CSVs)."""

    def __init__(self, kind, names):
        self.names = names
        if kind == "trajectory":
            self.path_cols = [names.index(a) for a in ("t", "x", "y", "z") if a in names]
            self.curves = [c for c in names if len(c) == 2 and c[0] in "va" and c[1] in names]
        else:
            self.path_cols = [names.index(c) for c in ("t", "x_ref", "y_ref", "e_contour")]
            self.curves = ["e_contour"]
        self.curve_cols = [names.index(c) for c in self.curves]
        self.path = Stride()
        self.envelope = Envelope()
        self.worst = 0.0

    def add(self, block):
        self.path.add(block[:, self.path_cols])
        self.envelope.add(block[:, 0], block[:, self.curve_cols])
        if "e_contour" in self.curves:
            self.worst = max(self.worst, float(np.max(np.abs(block[:, self.names.index(
                "e_contour")]))))

    def curve(self, name):
        """(t, min, max) of the curve ``name`` against time."""
        t, lo, hi = self.envelope.arrays()
        i = self.curves.index(name)
        return t, lo[:, i], hi[:, i]


def magnification(max_error, extent):
    """A round factor (1, 2 or 5 x 10^k) that draws ``max_error`` at about 10 % of
    ``extent``."""
    if max_error <= 0.0 or extent <= 0.0:
        return 1.0
    raw = 0.1 * extent / max_error
    k = math.floor(math.log10(raw))
    for step in (5.0, 2.0, 1.0):
        if step * 10.0**k <= raw:
            return step * 10.0**k
    return 10.0**k


def plot_files(paths, output, limits, labels=None, image_format=None, limits_source=None):
    """Draw ``paths`` (all trajectory CSVs or all errors CSVs) into ``output`` (a file name or
    a binary stream; ``image_format`` "png", "svg", "pdf" for a stream). ``limits`` (a
    machine) gives the limits drawn for a trajectory CSV without a ``#`` line;
    ``limits_source`` names it in the titles. Returns warning lines: a file whose ``#`` line
    disagrees with ``limits`` when ``limits_source`` says they were given."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loaded = [_scan(p) for p in paths]
    kinds = {k for k, _, _ in loaded}
    if len(kinds) > 1:
        raise PlotError("cannot overlay trajectory CSVs and errors CSVs in one figure")
    labels = list(labels or []) + [Path(p).stem for p in paths[len(labels or []):]]
    warnings = []
    if kinds == {"trajectory"}:
        info = next((i for _, i, _ in loaded if i is not None), None)
        for p, (_, i, _) in zip(paths, loaded, strict=True):
            differs = [] if i is None else i.disagreements(limits)
            if differs and limits_source and limits_source.startswith("--machine"):
                warnings.append(f"{p}: warning: the file was planned for {', '.join(differs)} "
                                f"({limits_source}); drawing the file's limits")
        source = "from the file" if info is not None else limits_source or "given"
        fig = _trajectory_figure(plt, [r for _, _, r in loaded], labels, info or limits,
                                 source)
    else:
        fig = _errors_figure(plt, [r for _, _, r in loaded], labels)
    fig.savefig(output, dpi=110, format=image_format)
    plt.close(fig)
    return warnings


def _draw_curve(ax, t, lo, hi, label):
    """A curve against time: a line while each bin is one tick, else its min-max band."""
    if np.array_equal(lo, hi):
        return ax.plot(t, lo, lw=0.8, label=label)
    lines = ax.plot(t, hi, lw=0.5, label=label)
    ax.fill_between(t, lo, hi, step="post", lw=0, alpha=0.5, color=lines[0].get_color())
    ax.plot(t, lo, lw=0.5, color=lines[0].get_color())
    return lines


def _trajectory_figure(plt, data, labels, limits, source):
    axes = [a for a in ("x", "y", "z") if f"v{a}" in data[0].curves]
    has_z = "z" in axes
    fig = plt.figure(figsize=(12, 3.2 * len(axes)), layout="constrained")
    grid = fig.add_gridspec(len(axes), 3)
    path_ax = fig.add_subplot(grid[:2, 0] if has_z else grid[:, 0])
    z_ax = fig.add_subplot(grid[2:, 0]) if has_z else None
    for d, label in zip(data, labels, strict=True):
        p = d.path.array()
        path_ax.plot(p[:, 1], p[:, 2], lw=1, label=label)
        if z_ax is not None:
            z_ax.plot(p[:, 0], p[:, 3], lw=1, label=label)
    path_ax.set(xlabel="x (mm)", ylabel="y (mm)", title="path", aspect="equal")
    if z_ax is not None:
        z_ax.set(xlabel="t (s)", ylabel="z (mm)", title="z")
    for row, a in enumerate(axes):
        i = limits.axes.index(a) if a in limits.axes else None
        for col, (key, unit, lim) in enumerate(((f"v{a}", "mm/s", limits.vmax),
                                                (f"a{a}", "mm/s²", limits.amax))):
            ax = fig.add_subplot(grid[row, 1 + col])
            for d, label in zip(data, labels, strict=True):
                _draw_curve(ax, *d.curve(key), label)
            title = f"{key}, no limit ({source} has no {a})"
            if i is not None:
                for sign in (1, -1):
                    ax.axhline(sign * lim[i], color="k", ls="--", lw=0.8)
                title = f"{key}, limit ±{lim[i]:g} {unit} ({source})"
            ax.set(xlabel="t (s)", ylabel=f"{key} ({unit})", title=title)
    if len(data) > 1:
        path_ax.legend()
    return fig


def _errors_figure(plt, data, labels):
    from ..servo.frames import path_frame

    fig, (path_ax, err_ax) = plt.subplots(1, 2, figsize=(13, 5.5), layout="constrained")
    ref = data[0].path.array()
    extent = max(np.ptp(ref[:, 1]), np.ptp(ref[:, 2]))
    scale = magnification(max(d.worst for d in data), extent)
    path_ax.plot(ref[:, 1], ref[:, 2], color="k", lw=1, label="reference")
    for d, label in zip(data, labels, strict=True):
        p = d.path.array()
        xy = p[:, 1:3]
        dt = float(p[1, 0] - p[0, 0]) if len(xy) > 1 else 1.0
        tangent, _ = path_frame(np.vstack([xy[:1], xy, xy[-1:]]), dt, np.array([1.0, 0.0]))
        shown = xy + scale * p[:, 3:4] * np.column_stack([-tangent[:, 1], tangent[:, 0]])
        path_ax.plot(shown[:, 0], shown[:, 1], lw=0.9, label=label)
        t, lo, hi = d.curve("e_contour")
        _draw_curve(err_ax, t, 1000.0 * lo, 1000.0 * hi,
                    f"{label} (max {1000 * d.worst:.1f} µm)")
    path_ax.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
                title=f"path with the contour error magnified ×{scale:g}")
    err_ax.set(xlabel="t (s)", ylabel="contour error (µm)",
               title="contour error (+ left of travel)")
    path_ax.legend(fontsize="small")
    err_ax.legend(fontsize="small")
    return fig
