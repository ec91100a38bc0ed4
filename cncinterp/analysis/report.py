"""A report per program: where its cycle time goes, on one page.

    data = collect(lines, machine, options, tolerance=0.02, controller=None)
    write_html(data, stream)     # one self-contained page, images embedded as base64 PNG
    write_png(data, stream)      # the same content as one figure

The page shows the cycle time and its split (timeloss.py), the path in XY (and XZ, YZ when Z
moves) coloured by the achieved speed over the programmed feed, the ten lines that lose the
most time with their text, with a controller the contour error along the path and its
histogram, and the machine and options used. Units: mm, s; contour errors in um.

Memory stays flat: the servo ticks stream through the planner into a ``Decimator``, which keeps
at most 2 * ``POINTS`` samples (each the first position of a block of ticks and the mean
speed / feed, or the largest contour error, over the block; blocks double in length when it is
full), and the contour errors go into a ``Histogram`` whose range doubles when needed.
"""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass

import numpy as np

from ..machine.config import axis_unit
from ..timing.timeloss import LABELS, PARTS, TimeLoss

#: Samples a decimated curve keeps at least (and at most twice as many).
POINTS = 20000
#: Bins of the contour-error histogram (a multiple of 4, so that doubling its range merges
#: pairs of bins exactly).
BINS = 400
#: Z travel (mm) above which the XZ and YZ views are drawn.
Z_MOVES = 1e-6


class Decimator:
    """Keeps every k-th position of a stream with a value reduced over each block of k
    (``mode`` "mean", or "absmax": the value of largest magnitude, with its sign)."""

    def __init__(self, mode: str = "mean", points: int | None = None):
        self.mode, self.k = mode, 1
        self.points = POINTS if points is None else points
        self.pos: list = []
        self.val: list = []
        self.n = 0
        self.open = None            # (position, value, ticks) of the block being filled

    def _reduce(self, v):
        """Reduce the rows of v (nb, k) to (nb,)."""
        if self.mode == "mean":
            return v.mean(axis=1)
        return np.take_along_axis(v, np.abs(v).argmax(axis=1)[:, None], axis=1)[:, 0]

    def _combine(self, v1, w1, v2, w2):
        """The value of two adjacent blocks of w1 and w2 ticks."""
        if self.mode == "mean":
            return (v1 * w1 + v2 * w2) / (w1 + w2)
        return v1 if abs(v1) >= abs(v2) else v2

    def push(self, pos, val):
        """Add positions (m, d) mm and their values (m,)."""
        pos, val = np.asarray(pos, float), np.asarray(val, float)
        i = 0
        if self.open is not None and len(val):
            p, v, fill = self.open
            take = min(self.k - fill, len(val))
            v = self._combine(v, fill, self._reduce(val[None, :take])[0], take)
            self.open, i = (p, v, fill + take), take
            if fill + take == self.k:
                self._emit(p[None, :], np.array([v]))
                self.open = None
        nb = (len(val) - i) // self.k
        if nb:
            j = i + nb * self.k
            # copies: a view would keep the whole chunk alive
            self._emit(pos[i:j:self.k].copy(), self._reduce(val[i:j].reshape(nb, self.k)))
            i = j
        if i < len(val):
            self.open = (pos[i].copy(), self._reduce(val[None, i:])[0], len(val) - i)
        while self.n > 2 * self.points:
            self._halve()

    def _emit(self, pos, val):
        self.pos.append(pos)
        self.val.append(val)
        self.n += len(val)

    def _halve(self):
        """Merge pairs of kept blocks: blocks twice as long. An odd last block joins the
        block being filled, so that every block starts at a multiple of the new length."""
        p, v = np.vstack(self.pos), np.concatenate(self.val)
        if len(v) % 2:
            last = (p[-1].copy(), float(v[-1]), self.k)
            p, v = p[:-1], v[:-1]
            if self.open is not None:
                last = (last[0], self._combine(last[1], self.k, self.open[1], self.open[2]),
                        self.k + self.open[2])
            self.open = last
        self.pos = [p[::2].copy()]
        self.val = [self._reduce(v.reshape(-1, 2))] if len(v) else []
        self.n, self.k = len(v) // 2, 2 * self.k

    def arrays(self):
        """(positions (n, d) mm, values (n,)), the block being filled included."""
        pos, val = list(self.pos), list(self.val)
        if self.open is not None:
            pos.append(self.open[0][None, :])
            val.append(np.array([self.open[1]]))
        if not val:
            return np.zeros((0, 2)), np.zeros(0)
        return np.vstack(pos), np.concatenate(val)


class Histogram:
    """Counts of a stream of values in ``BINS`` equal bins over [-r, r]; r doubles (merging
    pairs of bins) whenever a value falls outside."""

    def __init__(self):
        self.r = None
        self.counts = np.zeros(BINS, np.int64)

    def add(self, x):
        x = np.asarray(x, float)
        x = x[np.isfinite(x)]
        if not len(x):
            return
        top = float(np.max(np.abs(x)))
        if self.r is None:
            self.r = top * (1 + 1e-9) if top > 0 else 1e-9
        while top >= self.r:
            pairs = self.counts.reshape(-1, 2).sum(axis=1)
            self.counts = np.zeros(BINS, np.int64)
            self.counts[BINS // 4:3 * BINS // 4] = pairs
            self.r *= 2.0
        idx = np.clip(((x + self.r) / (2 * self.r) * BINS).astype(np.int64), 0, BINS - 1)
        self.counts += np.bincount(idx, minlength=BINS)

    def edges(self):
        r = self.r if self.r is not None else 1e-9
        return np.linspace(-r, r, BINS + 1)


class _PathRecorder(TimeLoss):
    """TimeLoss that also keeps the decimated path with speed / feed."""

    def __init__(self, machine):
        super().__init__(machine)
        self.path = Decimator("mean")

    def add(self, pos, line):
        ratio = super().add(pos, line)
        self.path.push(pos, ratio)
        return ratio


class _ErrorRecorder:
    """Stands in for the simulator's errors writer: the contour error (um) along the
    reference path (mm), decimated, and its histogram."""

    def __init__(self):
        self.along = Decimator("absmax")
        self.hist = Histogram()

    def write(self, cols):
        e_um = np.asarray(cols["e_contour"]) * 1e6
        self.along.push(np.asarray(cols["ref"]) * 1e3, e_um)
        self.hist.add(e_um)


@dataclass
class ReportData:
    """What a report shows: the plan summary, the decimated path, the machine, the options
    and, with a controller, the simulation's summary and errors."""

    summary: dict
    path: Decimator
    machine: object
    options: dict
    simulation: dict | None = None
    errors: _ErrorRecorder | None = None
    estimate: dict | None = None       # peers.estimate.compare: another controller's time


def collect(lines, machine, options: dict, tolerance: float = 0.0, smoother: str = "adaptive",
            controller=None, plant=None, like=None, **plan_options) -> ReportData:
    """Plan ``lines`` ((number, text) pairs) on ``machine`` without writing samples and, with
    a ``controller`` (simulate.Controller) and ``plant``, simulate it; with ``like`` (a name
    of peers.estimate.CONTROLLERS) also estimate that controller's time. ``plan_options`` go
    to planner.plan_program (the macro layer's program_dir, subroutine_path). Raises
    errors.GCodeError (and peers.blocks.Unsupported)."""
    from ..pipeline.planner import plan_program

    if like is not None:
        lines = list(lines)

    rec = _PathRecorder(machine)
    sim = errors = None
    if controller is not None:
        from ..servo import Simulator
        errors = _ErrorRecorder()
        sim = Simulator(plant, controller, errors)
    summary = plan_program(lines, machine, None, tolerance=tolerance, smoother=smoother,
                           sink=None if sim is None else sim.push, timeloss=rec,
                           **plan_options)
    simulation = sim.finish() if sim is not None else None
    estimate = None
    if like is not None:
        from .peers.estimate import compare
        estimate = compare(summary, like, lines, machine, tolerance)
        del estimate["plan"]
    return ReportData(summary, rec.path, machine, options, simulation, errors, estimate)


# -- drawing (matplotlib, imported lazily) ---------------------------------------------------

def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _coloured_path(ax, pts, values, cmap, norm):
    """Draw the polyline ``pts`` (n, 2) with each piece coloured by the value at its end."""
    from matplotlib.collections import LineCollection

    if len(pts) < 2:
        ax.plot(pts[:, 0], pts[:, 1], "o", color="grey")
        return None
    lc = LineCollection(np.stack([pts[:-1], pts[1:]], axis=1), cmap=cmap, norm=norm,
                        linewidths=1.0)
    lc.set_array(values[1:])
    ax.add_collection(lc)
    ax.autoscale()
    ax.set_aspect("equal", adjustable="datalim")
    return lc


def _views(data):
    """The planes drawn: XY, and XZ, YZ when Z moves; as (i, j, label) axis pairs."""
    pos, _ = data.path.arrays()
    views = [(0, 1, "XY")]
    if pos.shape[1] > 2 and np.ptp(pos[:, 2]) > Z_MOVES:
        views += [(0, 2, "XZ"), (1, 2, "YZ")]
    return views


def draw_path(fig, axes, data):
    """The path in each plane of ``_views`` on ``axes``, coloured by speed / feed."""
    from matplotlib.colors import Normalize

    pos, ratio = data.path.arrays()
    norm = Normalize(0.0, 1.0)
    lc = None
    for ax, (i, j, label) in zip(axes, _views(data), strict=True):
        lc = _coloured_path(ax, pos[:, [i, j]], np.clip(ratio, 0.0, 1.0), "RdYlGn", norm) \
            or lc
        names = data.machine.axes
        ax.set_xlabel(f"{names[i]} (mm)")
        ax.set_ylabel(f"{names[j]} (mm)")
        ax.set_title(label)
    if lc is not None:
        fig.colorbar(lc, ax=list(axes), label="speed / programmed feed", shrink=0.8)


def draw_split(ax, split):
    """The cycle-time split as one horizontal stacked bar (s)."""
    left = 0.0
    colours = ("#1a9850", "#fdae61", "#d73027", "#4575b4")
    for part, colour in zip(PARTS, colours, strict=True):
        ax.barh(0, split[part], left=left, color=colour,
                label=f"{LABELS[part]} {split[part]:.3f} s")
        left += split[part]
    ax.set_yticks([])
    ax.set_xlabel("time (s)")
    ax.set_xlim(0, max(left, 1e-9))
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False,
              fontsize="small")


def draw_errors(fig, ax_path, ax_hist, data):
    """Contour error (um) along the reference path, and its histogram."""
    from matplotlib.colors import Normalize

    ref, e_um = data.errors.along.arrays()
    top = max(float(np.max(np.abs(e_um))) if len(e_um) else 0.0, 1e-9)
    lc = _coloured_path(ax_path, ref[:, :2], np.abs(e_um), "viridis", Normalize(0.0, top))
    if lc is not None:
        fig.colorbar(lc, ax=ax_path, label="|contour error| (um)", shrink=0.8)
    ax_path.set_title(f"contour error along the path ({data.simulation['controller']})")
    ax_path.set_xlabel("x (mm)")
    ax_path.set_ylabel("y (mm)")
    edges, counts = data.errors.hist.edges(), data.errors.hist.counts
    used = np.flatnonzero(counts)
    lo, hi = (used[0], used[-1] + 1) if len(used) else (0, BINS)
    ax_hist.stairs(counts[lo:hi], edges[lo:hi + 1], fill=True, color="#4575b4")
    ax_hist.set_xlabel("contour error (um)")
    ax_hist.set_ylabel("servo ticks")
    ax_hist.set_title("histogram")


def _png(fig, dpi=100) -> tuple[bytes, int, int]:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    width, height = (int(round(v)) for v in fig.get_size_inches() * dpi)
    _pyplot().close(fig)
    return buf.getvalue(), width, height


def png_size(png: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def _figures(data):
    """(title, PNG bytes) of each image of the page."""
    plt = _pyplot()
    views = _views(data)
    fig, axes = plt.subplots(1, len(views), figsize=(5.0 * len(views) + 1.5, 5.0),
                             squeeze=False, layout="constrained")
    draw_path(fig, axes[0], data)
    out = [("Path, coloured by the achieved speed over the programmed feed", _png(fig))]
    fig, ax = plt.subplots(figsize=(9.0, 1.6), layout="constrained")
    draw_split(ax, data.summary["time_lost"])
    out.insert(0, ("Cycle time split", _png(fig)))
    if data.errors is not None:
        fig, (a, b) = plt.subplots(1, 2, figsize=(11.0, 4.5), layout="constrained")
        draw_errors(fig, a, b, data)
        out.append(("Contour error", _png(fig)))
    return out


_STYLE = ("body{font-family:sans-serif;max-width:1200px;margin:1em auto;color:#222}"
          "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;"
          "padding:.2em .6em;text-align:right}td.text{text-align:left;font-family:monospace}"
          "img{max-width:100%;height:auto;display:block;margin:.5em 0}")


def _table(header, rows, text_col=None):
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(
        f'<td{" class=text" if i == text_col else ""}>{html.escape(str(c))}</td>'
        for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _split_rows(split):
    cycle = max(split["cycle_time_s"], 1e-300)
    return [[LABELS[p], f"{split[p]:.4f}", f"{100 * split[p] / cycle:.1f}",
             f"{split['lost_s'][p]:.4f}"] for p in PARTS]


def _line_rows(split):
    return [[w["line"], w["text"] or "", f"{w['time_s']:.4f}", f"{w['reference_time_s']:.4f}",
             f"{w['lost_s']:.4f}", f"{w['length_mm']:.4f}", f"{w['feed_mm_s']:.3f}"]
            for w in split["worst_lines"]]


def _outside_rows(summary):
    """The ``[times]`` rows: kind, count, seconds each ("not timed" without one), in all."""
    from ..machine.times import NAMES

    kinds = summary["outside_motion"]["kinds"]
    return [[NAMES[k][1], v["count"], "not timed" if v["each_s"] is None else f"{v['each_s']:g}",
             f"{v['time_s']:.3f}"] for k, v in kinds.items()]


def _estimate_html(e) -> list:
    """The section comparing cncinterp's time with another controller's (peers.estimate)."""
    from .peers.estimate import describe

    name = html.escape(e["controller_name"])
    split = e["split_s"]
    rows = [[LABELS[p], f"{split['cncinterp'][p]:.4f}", f"{split['controller'][p]:.4f}",
             f"{split['difference'][p]:+.4f}"] for p in PARTS]
    rows.append(["cycle time", f"{e['cncinterp_cycle_time_s']:.4f}",
                 f"{e['controller_cycle_time_s']:.4f}", f"{e['difference_s']:+.4f}"])
    return [f"<h2>Beside {name}</h2>",
            _table(["part", "cncinterp (s)", f"{e['controller_name']} (s)", "difference (s)"],
                   rows),
            f"<p>{html.escape(describe(e)[-1].split(None, 1)[1])}</p>"]


def _machine_rows(data):
    m = data.machine
    rows = [["servo period", f"{m.servo_period:g} s ({1 / m.servo_period:g} Hz)"]]
    peak = data.summary.get("max_jerk_mm_s3", {})
    for i, a in enumerate(m.axes):
        u = axis_unit(a)
        jerk = "" if not np.isfinite(m.jmax[i]) else f", jmax {m.jmax[i]:g} {u}/s^3"
        if a in peak:
            jerk += f" (peak jerk {peak[a]:.4g} {u}/s^3)"
        rows.append([f"axis {a}", f"vmax {m.vmax[i]:g} {u}/s, amax {m.amax[i]:g} {u}/s^2, "
                                  f"rapid {m.rapid[i]:g} {u}/s{jerk}"])
    rows += [[k, v] for k, v in data.options.items()]
    return rows


def write_html(data: ReportData, stream):
    """Write the report as one self-contained HTML page to the binary ``stream``."""
    s, split = data.summary, data.summary["time_lost"]
    name = html.escape(str(data.options.get("program", "program")))
    parts = [f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
             f"<title>cncinterp report: {name}</title><style>{_STYLE}</style></head><body>",
             f"<h1>{name}</h1>",
             f"<p>Cycle time <b>{s['cycle_time_s']:.4f} s</b> over {s['path_length_mm']:.3f} mm"
             f" of path ({s['samples']} servo ticks); at the programmed feed everywhere it "
             f"would take {split['reference_time_s']:.4f} s.</p>",
             "<h2>Where the time goes</h2>",
             _table(["part", "time (s)", "% of cycle", "lost against feed (s)"],
                    _split_rows(split))]
    for title, (png, width, height) in _figures(data):
        if title == "Contour error":
            sim = data.simulation
            parts.append(f"<h2>Contour error</h2><p>{html.escape(sim['controller'])}: max "
                         f"{1000 * sim['max_contour_error_mm']:.3f} um, rms "
                         f"{1000 * sim['rms_contour_error_mm']:.3f} um</p>")
        else:
            parts.append(f"<h2>{html.escape(title)}</h2>")
        parts.append(f'<img alt="{html.escape(title)}" width={width} height={height} '
                     f'src="data:image/png;base64,{base64.b64encode(png).decode()}">')
        if title.startswith("Cycle"):
            parts += ["<h2>Lines that lose the most time</h2>",
                      _table(["line", "text", "time (s)", "at feed (s)", "lost (s)",
                              "length (mm)", "feed (mm/s)"], _line_rows(split), text_col=1)]
    if "outside_motion" in s:
        parts += ["<h2>Time outside motion</h2>",
                  _table(["kind", "count", "each (s)", "time (s)"], _outside_rows(s))]
    if data.estimate is not None:
        parts += _estimate_html(data.estimate)
    parts += ["<h2>Machine and options</h2>",
              _table(["", ""], _machine_rows(data), text_col=1), "</body></html>\n"]
    stream.write("\n".join(parts).encode())


def write_png(data: ReportData, stream, dpi: int = 100):
    """Write the report as one PNG figure to the binary ``stream``."""
    plt = _pyplot()
    views = _views(data)
    n = len(views)
    mosaic = [[f"v{i}" for i in range(n)], ["split"] * n, ["lines"] * n]
    heights = [5.0, 1.2, 2.3]
    if data.errors is not None:
        mosaic.append(["err"] * (n - 1 or 1) + ["hist"] if n > 1 else ["err"])
        heights.append(4.5)
        if n == 1:
            mosaic = [r * 2 for r in mosaic[:-1]] + [["err", "hist"]]
    fig, ax = plt.subplot_mosaic(mosaic, figsize=(6.0 * max(n, 2), sum(heights) + 1.0),
                                 height_ratios=heights, layout="constrained")
    s, split = data.summary, data.summary["time_lost"]
    draw_path(fig, [ax[f"v{i}"] for i in range(n)], data)
    draw_split(ax["split"], split)
    ax["split"].set_title(f"{data.options.get('program', '')}: cycle time "
                          f"{s['cycle_time_s']:.4f} s, {split['total_lost_s']:.4f} s lost "
                          f"against length / feed")
    rows = [f"{'line':>6}  {'lost (s)':>9}  text"] + [
        f"{w['line']:>6}  {w['lost_s']:9.4f}  {(w['text'] or '')[:70]}"
        for w in split["worst_lines"]]
    if "outside_motion" in s:
        from ..machine.times import describe
        rows += [""] + describe(s["outside_motion"])
    if data.estimate is not None:
        from .peers.estimate import describe as describe_estimate
        rows += [""] + [r[:110] for r in describe_estimate(data.estimate)]
    ax["lines"].axis("off")
    ax["lines"].text(0.0, 1.0, "Lines that lose the most time\n" + "\n".join(rows),
                     va="top", family="monospace", fontsize="small",
                     transform=ax["lines"].transAxes)
    if data.errors is not None:
        draw_errors(fig, ax["err"], ax["hist"], data)
    fig.savefig(stream, format="png", dpi=dpi)
    plt.close(fig)
