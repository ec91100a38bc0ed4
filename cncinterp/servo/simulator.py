"""The servo simulation: a reference trajectory through a controller and the table.

    sim = Simulator(plant, controller, writer)
    for pos_mm in chunks:              # reference XY positions (m, 2) at the servo period, mm
        sim.push(pos_mm)
    summary = sim.finish()

Per servo tick the compiled loop (loop.py) reads the encoders, forms the errors in the
controller's frame (frames.py), runs the regulators, adds the feedforward, turns the table
accelerations into currents, applies the amplifier's current and voltage limits and advances
each axis exactly over the period (plant.py). Everything linear in the reference alone (the
ZPETC prefilter, the torque feedforward, the tangent and curvature the frames use) is computed
beforehand, vectorised, per block. The reference is buffered only as far as the look-ahead
needs (the ZPETC preview, and the contour-error search of ``CONTOUR_HORIZON`` s either side),
so memory does not grow with the program. After the reference ends the loop runs on for
``settle`` s with the reference held at its end, so the errors CSV shows the table coming to
rest. The tangential error is t.E: the axis error E = reference - actual along the unit
tangent t of the reference at that tick (NOTES.md), + when the table lags; the contour error is
the signed shortest distance to the reference path (contour.py). On a flexible axis (the
two-mass model, plant.py) the actual position is the load side's, the tool's, so every error
is measured at the tool while the controller reads the motor's encoder.

Units: mm, s and A in what is read and written; SI (m, rad) inside.
"""

from __future__ import annotations

import math

import numpy as np

from ..output import position_resolution
from .contour import contour_errors
from .frames import path_frame
from .loop import SATURATED_X, SATURATED_Y, Loop

#: The nearest point of the reference path is searched within this time (s) of the path
#: either side of each tick: far more than any servo lag (2 / bandwidth), so that a table
#: overshooting the end of a closed contour is measured against the contour's start, yet
#: bounded, so that memory does not grow with the program and a pass of a pocket minutes
#: away is not taken for the path being cut.
CONTOUR_HORIZON = 0.5
#: Ticks simulated per block (the unit of vectorised work).
BLOCK = 32768
class Simulator:
    """Streams reference chunks (mm) through ``controller`` on ``plant`` and hands the error
    rows to ``writer`` (``ErrorsWriter``, or anything with ``write(columns dict)``)."""

    def __init__(self, plant, controller, writer, settle: float | None = None):
        self.plant = plant
        self.controller = controller
        self.writer = writer
        self.T = plant.period
        self.settle = 10.0 / plant.bandwidth if settle is None else settle
        regs = controller.build(plant)
        self.servo = Loop(plant, regs, controller.frame)
        self.feedforward = controller.build_feedforward(plant, regs)
        preview = max(2, self.feedforward.preview)     # 2: the frame's central differences
        self.horizon = int(math.ceil(CONTOUR_HORIZON / self.T))
        self.preview = preview
        self.ahead = max(preview, self.horizon)
        self.history = max(1, self.horizon)
        self.buf = None           # reference (m) from tick base - history on
        self.base = 0             # global tick of buf[history]
        self.n_ref = 0            # reference ticks received
        self.done = 0             # ticks simulated
        self.tangent = np.array([1.0, 0.0])
        self.curvature = 0.0
        self.resolution = None    # of the reference positions (mm), once they move
        self.head = np.empty((0, 2))  # the first horizon + 1 reference ticks (m)
        self.stats = _Stats()

    # -- streaming --------------------------------------------------------------------------

    def push(self, pos_mm):
        """Add reference positions (m, 2+) in mm; the XY columns are used."""
        pos = np.asarray(pos_mm, float)[:, :2] * 1e-3
        if len(pos) == 0:
            return
        if self.buf is None:
            self.start(pos[0])
        self.buf = np.concatenate([self.buf, pos])
        if len(self.head) <= self.horizon:
            self.head = np.concatenate([self.head, pos[:self.horizon + 1 - len(self.head)]])
        self.n_ref += len(pos)
        while self.n_ref - self.ahead - self.done >= BLOCK:
            self._run(self.done + BLOCK)

    def finish(self) -> dict:
        """Run the rest, the settling time included, and return the summary."""
        if self.buf is None:
            raise ValueError("no reference samples")
        end = self.n_ref + int(round(self.settle / self.T))
        pad = end + self.ahead - (self.base - self.history + len(self.buf))
        self.buf = np.concatenate([self.buf, np.repeat(self.buf[-1:], pad, axis=0)])
        while self.done < end:
            self._run(min(end, self.done + BLOCK))
        return self.summary()

    def start(self, p0):
        """Put the table at rest at ``p0`` (m) with the regulators at rest (done by the first
        ``push``)."""
        self.p0 = np.asarray(p0, float).copy()
        h = self.history
        self.buf = np.repeat(self.p0[None, :], h, axis=0)
        self.base = 0
        self.servo.start(self.p0)
        self.feedforward.start(self.p0)

    def _window(self, k0, k1):
        """Reference (m) for global ticks k0 .. k1 - 1 (padded past the end by finish)."""
        return self.buf[k0 - self.base + self.history:k1 - self.base + self.history]

    def _run(self, k1):
        """Simulate the ticks from ``done`` to k1 - 1 and write their rows."""
        k0 = self.done
        m = k1 - k0
        T = self.T
        ref_ext = self._window(k0 - 1, k1 + self.preview)
        ref = ref_ext[1:m + 1]
        cmd, ff = self.feedforward.apply(ref_ext, m)   # linear in the reference alone
        if self.resolution is None:
            self.resolution = position_resolution(1e3 * ref_ext)
        tangent, curvature = path_frame(ref_ext[:m + 2], T, self.tangent, self.curvature,
                                        1e-3 * (self.resolution or 0.0))
        self.tangent, self.curvature = tangent[-1].copy(), float(curvature[-1])
        pos, current, voltage, sat = self.loop(cmd, ff, tangent, curvature, ref)
        # contour error against the reference path around these ticks
        ticks = np.arange(k0, k1)
        lo = max(0, k0 - self.horizon)
        hi = min(self.n_ref, k1 + self.horizon)
        e = ref - pos
        cols = {"t": ticks * T, "ref": ref, "pos": pos, "e": e,
                "e_contour": self._contour(pos, ticks, lo, hi),
                "e_tangential": np.einsum("kd,kd->k", tangent, e),
                "current": current, "voltage": voltage, "sat": sat}
        self.stats.add(cols)
        self.writer.write(cols)
        self.done = k1
        # forget what no later block needs
        drop = self.done - self.base        # buf[0] becomes tick done - history
        if drop > BLOCK:
            self.buf = self.buf[drop:]
            self.base += drop

    def _contour(self, pos, ticks, lo, hi):
        """Contour errors (m) of the actual positions ``pos`` at ``ticks`` against the
        reference path from tick lo to hi - 1. Where a tick's horizon reaches past the
        reference's end, the path's start (its first ``horizon`` ticks) is searched too: a
        closed contour goes on there, and the table settling at its end point may be nearer
        to its first segment than to its last."""
        out = contour_errors(pos, self._window(lo, hi), ticks - lo, self.horizon)
        near_end = ticks + self.horizon >= self.n_ref
        if near_end.any() and len(self.head) > 1:
            start = contour_errors(pos[near_end], self.head)
            out[near_end] = np.where(np.abs(start) < np.abs(out[near_end]), start,
                                     out[near_end])
        return out

    def loop(self, cmd, ff, tangent, curvature, ref):
        """The closed loop over m ticks from the current state (see ``loop.Loop.run``)."""
        return self.servo.run(cmd, ff, tangent, curvature, ref)

    def summary(self) -> dict:
        """Figures of the run (see ``_Stats.summary``) with the controller and plant."""
        out = self.stats.summary(self.plant)
        out.update(controller=self.controller.name,
                   controller_description=self.controller.description,
                   reference_samples=self.n_ref, settle_s=self.settle,
                   bandwidth_rad_s=self.plant.bandwidth,
                   derivative_filter_rad_s=self.plant.derivative_filter,
                   servo_period_s=self.T)
        flexible = {n: {"resonance_hz": a.resonance_hz, "damping": a.damping,
                        "load_share": a.load_share}
                    for n, a in zip(("x", "y"), self.plant.axes, strict=True) if a.flexible}
        if flexible:                     # errors at the tool, the encoder on the motor
            out["flexible_axes"] = flexible
        return out


class _Stats:
    """Running maxima and sums over the simulated ticks."""

    def __init__(self):
        self.n = 0
        self.sum_c2 = 0.0
        self.max_c = 0.0
        self.max_e = np.zeros(2)
        self.max_t = 0.0
        self.max_i = np.zeros(2)
        self.max_u = np.zeros(2)
        self.sat = 0
        self.sat_axis = np.zeros(2, np.int64)

    def add(self, cols):
        self.n += len(cols["t"])
        c = cols["e_contour"]
        self.sum_c2 += float(np.sum(c * c))
        self.max_c = max(self.max_c, float(np.max(np.abs(c))))
        self.max_t = max(self.max_t, float(np.max(np.abs(cols["e_tangential"]))))
        np.maximum(self.max_e, np.max(np.abs(cols["e"]), axis=0), out=self.max_e)
        np.maximum(self.max_i, np.max(np.abs(cols["current"]), axis=0), out=self.max_i)
        np.maximum(self.max_u, np.max(np.abs(cols["voltage"]), axis=0), out=self.max_u)
        self.sat += int(np.count_nonzero(cols["sat"]))
        self.sat_axis += [int(np.count_nonzero(cols["sat"] & SATURATED_X)),
                          int(np.count_nonzero(cols["sat"] & SATURATED_Y))]

    def summary(self, plant) -> dict:
        """Contour and axial errors (mm), currents (A) and voltages (V) against the limits."""
        names = ("x", "y")
        return {
            "samples": self.n,
            "duration_s": self.n * plant.period,
            "max_contour_error_mm": 1e3 * self.max_c,
            "rms_contour_error_mm": 1e3 * math.sqrt(self.sum_c2 / max(self.n, 1)),
            "max_tangential_error_mm": 1e3 * self.max_t,
            "max_axis_error_mm": {n: 1e3 * float(v) for n, v in zip(names, self.max_e,
                                                                    strict=True)},
            "peak_current_a": {n: float(v) for n, v in zip(names, self.max_i, strict=True)},
            "current_limit_a": {n: a.i_max for n, a in zip(names, plant.axes, strict=True)},
            "peak_voltage_v": {n: float(v) for n, v in zip(names, self.max_u, strict=True)},
            "voltage_limit_v": {n: a.u_max for n, a in zip(names, plant.axes, strict=True)},
            "saturated_samples": self.sat,
            "saturated_samples_per_axis": {n: int(v) for n, v in zip(names, self.sat_axis,
                                                                     strict=True)},
        }
