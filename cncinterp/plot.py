"""Figures of trajectory and errors CSVs (matplotlib, no display needed).

    plot_files(["traj.csv"], "traj.png", machine)                  # path, v and a per axis
    plot_files(["sf.csv", "pid.csv"], "cmp.png", machine, labels)  # errors, overlaid

A trajectory CSV (from ``plan``) gives the path and each axis's velocity and acceleration
against time, with the machine's limits drawn. Errors CSVs (from ``simulate``) give the
reference path with each controller's path drawn at the reference plus its contour error,
magnified by a stated factor, along the path normal, and the contour error against time; several files are overlaid and labelled,
as the thesis's figures 3.14, 3.15 and 3.18 compare controllers. Files are read whole (a plot
is not streamed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .output import ERROR_COLUMNS, is_trajectory_header
from .simulate.frames import path_frame


class PlotError(ValueError):
    """Files that cannot be plotted together."""


def _read(path):
    with open(path, "rb") as f:
        header = f.readline()
        names = header.decode("ascii", "replace").strip().split(",")
        if is_trajectory_header(header):
            kind = "trajectory"
        elif tuple(names) == ERROR_COLUMNS:
            kind = "errors"
        else:
            raise PlotError(f"{path}:1: neither a trajectory CSV (plan) nor an errors CSV "
                            f"(simulate)")
        try:
            data = np.loadtxt(f, delimiter=",", ndmin=2)
        except ValueError as exc:
            raise PlotError(f"{path}: {exc}") from None
    if data.shape[0] == 0:
        raise PlotError(f"{path}: no rows")
    return kind, {n: data[:, i] for i, n in enumerate(names)}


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


def plot_files(paths, output, machine, labels=None, image_format=None):
    """Draw ``paths`` (all trajectory CSVs or all errors CSVs) into ``output`` (a file name or
    a binary stream; ``image_format`` "png", "svg", "pdf" for a stream)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loaded = [_read(p) for p in paths]
    kinds = {k for k, _ in loaded}
    if len(kinds) > 1:
        raise PlotError("cannot overlay trajectory CSVs and errors CSVs in one figure")
    labels = list(labels or []) + [Path(p).stem for p in paths[len(labels or []):]]
    data = [d for _, d in loaded]
    if kinds == {"trajectory"}:
        fig = _trajectory_figure(plt, data, labels, machine)
    else:
        fig = _errors_figure(plt, data, labels)
    fig.savefig(output, dpi=110, format=image_format)
    plt.close(fig)


def _trajectory_figure(plt, data, labels, machine):
    axes = [a for a in machine.axes if f"v{a}" in data[0]]
    fig = plt.figure(figsize=(12, 3.2 * len(axes)), layout="constrained")
    grid = fig.add_gridspec(len(axes), 3)
    path_ax = fig.add_subplot(grid[:, 0])
    for d, label in zip(data, labels, strict=True):
        path_ax.plot(d["x"], d["y"], lw=1, label=label)
    path_ax.set(xlabel="x (mm)", ylabel="y (mm)", title="path", aspect="equal")
    for row, a in enumerate(axes):
        i = machine.axes.index(a)
        for col, (key, unit, limit) in enumerate(((f"v{a}", "mm/s", machine.vmax[i]),
                                                  (f"a{a}", "mm/s²", machine.amax[i]))):
            ax = fig.add_subplot(grid[row, 1 + col])
            for d, label in zip(data, labels, strict=True):
                ax.plot(d["t"], d[key], lw=0.8, label=label)
            for sign in (1, -1):
                ax.axhline(sign * limit, color="k", ls="--", lw=0.8)
            ax.set(xlabel="t (s)", ylabel=f"{key} ({unit})",
                   title=f"{key}, limit ±{limit:g} {unit}")
    if len(data) > 1:
        path_ax.legend()
    return fig


def _errors_figure(plt, data, labels):
    fig, (path_ax, err_ax) = plt.subplots(1, 2, figsize=(13, 5.5), layout="constrained")
    ref = data[0]
    extent = max(np.ptp(ref["x_ref"]), np.ptp(ref["y_ref"]))
    worst = max(float(np.max(np.abs(d["e_contour"]))) for d in data)
    scale = magnification(worst, extent)
    path_ax.plot(ref["x_ref"], ref["y_ref"], color="k", lw=1, label="reference")
    for d, label in zip(data, labels, strict=True):
        xy = np.column_stack([d["x_ref"], d["y_ref"]])
        dt = float(d["t"][1] - d["t"][0]) if len(xy) > 1 else 1.0
        tangent, _ = path_frame(np.vstack([xy[:1], xy, xy[-1:]]), dt, np.array([1.0, 0.0]))
        shown = xy + scale * d["e_contour"][:, None] * np.column_stack([-tangent[:, 1],
                                                                        tangent[:, 0]])
        path_ax.plot(shown[:, 0], shown[:, 1], lw=0.9, label=label)
        err_ax.plot(d["t"], 1000.0 * d["e_contour"], lw=0.8,
                    label=f"{label} (max {1000 * np.max(np.abs(d['e_contour'])):.1f} µm)")
    path_ax.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
                title=f"path with the contour error magnified ×{scale:g}")
    err_ax.set(xlabel="t (s)", ylabel="contour error (µm)",
               title="contour error (+ left of travel)")
    path_ax.legend(fontsize="small")
    err_ax.legend(fontsize="small")
    return fig
