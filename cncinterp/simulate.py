"""The servo simulation: a reference trajectory through a controller and the table.

    sim = Simulator(plant, controller, writer)
    for pos_mm in chunks:              # reference XY positions (m, 2) at the servo period, mm
        sim.push(pos_mm)
    summary = sim.finish()

Per servo tick the compiled loop (``run_loop``) reads the encoders, forms the errors in the
controller's frame (controllers.py), runs the regulators, adds the feedforward, turns the table
accelerations into currents, applies the amplifier's current and voltage limits and advances
each axis exactly over the period (plant.py). Everything linear in the reference alone (the
ZPETC prefilter, the torque feedforward, the tangent and curvature the frames use) is computed
beforehand, vectorised, per block. The reference is buffered only as far as the look-ahead
needs (the ZPETC preview, and the contour-error search of ``CONTOUR_HORIZON`` s either side),
so memory does not grow with the program. After the reference ends the loop runs on for
``settle`` s with the reference held at its end, so the errors CSV shows the table coming to
rest. The tangential error is t.E: the axis error E = reference - actual along the unit
tangent t of the reference at that tick (NOTES.md), + when the table lags; the contour error is
the signed shortest distance to the reference path (contour.py).

Units: mm, s and A in what is read and written; SI (m, rad) inside.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import signal

from .contour import contour_errors
from .controllers import (CROSS_COUPLED, CROSS_COUPLED_CIRCLE, TANGENT_NORMAL, TFF, ZPETC,
                          zpetc_design)
from .output import position_resolution
from .plant import encoder_angle, step_axis

#: The nearest point of the reference path is searched within this time (s) of the path
#: either side of each tick: far more than any servo lag (2 / bandwidth), so that a table
#: overshooting the end of a closed contour is measured against the contour's start, yet
#: bounded, so that memory does not grow with the program and a pass of a pocket minutes
#: away is not taken for the path being cut.
CONTOUR_HORIZON = 0.5
#: Ticks simulated per block (the unit of vectorised work).
BLOCK = 32768
#: Below this reference speed (m/s) the path direction of the last moving tick is kept.
REST_SPEED = 1e-9
#: Below this curvature (1/m) the osculating circle of LCCC is taken as a straight line.
FLAT_CURVATURE = 1e-3
#: The curvature is taken from the reference only where the rounding of its positions (q)
#: can move it by less than this (1/m): the second difference's rounding error 2 q / T^2 over
#: v^2 (3 % of the 315 1/m of the thesis's 3.175 mm circle). Slower, the last such tick's
#: curvature is kept: as the reference comes to rest on a circle its last ticks move one axis
#: only (the other's step is below q), and their curvature reads 0.
CURVATURE_NOISE = 10.0
#: Saturation flag bits of the errors CSV.
SATURATED_X, SATURATED_Y = 1, 2


@njit(cache=True)
def run_loop(cmd, ff, tangent, curvature, ref, frame, reg_a, reg_b, reg_c, reg_d, x_reg,
             theta, omega, inertia, viscous, coulomb, kt, back_emf, resistance, i_max, u_max,
             pitch, enc_step, amps_per_acc, period, out_pos, out_current, out_voltage, out_sat):
    """Run the closed loop over the ticks of ``cmd`` (m, 2), m; updates ``x_reg``, ``theta``
    and ``omega`` in place and fills the outputs: actual table position at each tick (m),
    current held over the tick (A), amplifier voltage (V), saturation bits."""
    n_ch = reg_a.shape[0]
    n_s = reg_a.shape[1]
    e = np.zeros(n_ch)
    y = np.zeros(n_ch)
    u_ch = np.zeros(n_ch)
    new = np.zeros(n_s)                # the next regulator state, scratch
    meas = np.zeros(2)
    err = np.zeros(2)
    gx = 0.0
    gy = 0.0
    for k in range(cmd.shape[0]):
        for a in range(2):
            meas[a] = encoder_angle(theta[a], enc_step[a]) * pitch[a]
            out_pos[k, a] = theta[a] * pitch[a]
            err[a] = cmd[k, a] - meas[a]
        tx = tangent[k, 0]
        ty = tangent[k, 1]
        nx = -ty
        ny = tx
        if frame == TANGENT_NORMAL:
            e[0] = tx * err[0] + ty * err[1]
            y[0] = tx * meas[0] + ty * meas[1]
            e[1] = nx * err[0] + ny * err[1]
            y[1] = nx * meas[0] + ny * meas[1]
        else:
            e[0] = err[0]
            e[1] = err[1]
            y[0] = meas[0]
            y[1] = meas[1]
            if frame == CROSS_COUPLED or frame == CROSS_COUPLED_CIRCLE:
                gx = nx
                gy = ny
                eps = nx * err[0] + ny * err[1]
                kap = curvature[k]
                if frame == CROSS_COUPLED_CIRCLE and abs(kap) > FLAT_CURVATURE:
                    sgn = 1.0 if kap > 0.0 else -1.0
                    cx = ref[k, 0] + nx / kap
                    cy = ref[k, 1] + ny / kap
                    dx = meas[0] - cx
                    dy = meas[1] - cy
                    rho = math.sqrt(dx * dx + dy * dy)
                    if rho > 0.0:
                        eps = sgn * (rho - 1.0 / abs(kap))
                        gx = -sgn * dx / rho
                        gy = -sgn * dy / rho
                e[2] = eps
                y[2] = gx * meas[0] + gy * meas[1]
        for c in range(n_ch):
            u = reg_d[c, 0] * e[c] + reg_d[c, 1] * y[c]
            for i in range(n_s):
                u += reg_c[c, i] * x_reg[c, i]
            u_ch[c] = u
            for i in range(n_s):
                v = reg_b[c, i, 0] * e[c] + reg_b[c, i, 1] * y[c]
                for j in range(n_s):
                    v += reg_a[c, i, j] * x_reg[c, j]
                new[i] = v
            for i in range(n_s):
                x_reg[c, i] = new[i]
        if frame == TANGENT_NORMAL:
            acc_x = u_ch[0] * tx + u_ch[1] * nx
            acc_y = u_ch[0] * ty + u_ch[1] * ny
        else:
            acc_x = u_ch[0]
            acc_y = u_ch[1]
            if frame == CROSS_COUPLED or frame == CROSS_COUPLED_CIRCLE:
                acc_x += u_ch[2] * gx
                acc_y += u_ch[2] * gy
        sat = 0
        for a in range(2):
            acc = (acc_x if a == 0 else acc_y) + ff[k, a]
            i_cmd = acc * amps_per_acc[a]
            emf = back_emf[a] * omega[a]
            hi = min(i_max[a], (u_max[a] - emf) / resistance[a])
            lo = max(-i_max[a], (-u_max[a] - emf) / resistance[a])
            cur = i_cmd
            if cur > hi:
                cur = hi
                sat |= 1 << a
            elif cur < lo:
                cur = lo
                sat |= 1 << a
            out_current[k, a] = cur
            out_voltage[k, a] = resistance[a] * cur + emf
            theta[a], omega[a] = step_axis(theta[a], omega[a], kt[a] * cur, inertia[a],
                                           viscous[a], coulomb[a], period)
        out_sat[k] = sat


def path_frame(ref, period, last_tangent, last_curvature=0.0, resolution=0.0):
    """Unit tangent (k, 2) and signed curvature (k,) (1/m, + turning left) at the inner ticks
    of ``ref`` (k + 2, 2) m, from central differences. Where the reference is at rest the
    tangent of the last moving tick is kept (``last_tangent`` before the first); where it is
    too slow for its position ``resolution`` (m) to give the curvature (``CURVATURE_NOISE``),
    the curvature of the last tick that gave it (``last_curvature`` before the first), so that
    LCCC keeps measuring to the last osculating circle while the table settles."""
    v = (ref[2:] - ref[:-2]) / (2.0 * period)
    acc = (ref[2:] - 2.0 * ref[1:-1] + ref[:-2]) / period**2
    speed = np.hypot(v[:, 0], v[:, 1])
    moving = speed > REST_SPEED
    tangent = np.empty_like(v)
    tangent[moving] = v[moving] / speed[moving, None]
    idx = np.where(moving, np.arange(len(v)), -1)
    np.maximum.accumulate(idx, out=idx)
    held = idx < 0
    tangent[~moving & ~held] = tangent[idx[~moving & ~held]]
    tangent[held] = last_tangent
    return tangent, _curvature(v, acc, speed, period, last_curvature, resolution)


def _curvature(v, acc, speed, period, last_curvature, resolution):
    """Signed curvature (1/m) from velocity and acceleration, held where ``speed`` (m/s) is
    too low for the position ``resolution`` (m) (see ``path_frame``)."""
    slowest = max(REST_SPEED, math.sqrt(2.0 * resolution / (period**2 * CURVATURE_NOISE)))
    known = speed > slowest
    curvature = np.empty(len(v))
    cross = v[:, 0] * acc[:, 1] - v[:, 1] * acc[:, 0]
    curvature[known] = cross[known] / speed[known] ** 3
    idx = np.where(known, np.arange(len(v)), -1)
    np.maximum.accumulate(idx, out=idx)
    curvature[idx >= 0] = curvature[idx[idx >= 0]]
    curvature[idx < 0] = last_curvature
    return curvature


class Simulator:
    """Streams reference chunks (mm) through ``controller`` on ``plant`` and hands the error
    rows to ``writer`` (``ErrorsWriter``, or anything with ``write(columns dict)``)."""

    def __init__(self, plant, controller, writer, settle: float | None = None):
        self.plant = plant
        self.controller = controller
        self.writer = writer
        self.T = plant.period
        self.settle = 10.0 / plant.bandwidth if settle is None else settle
        self.params = plant.arrays()
        regs = controller.build(plant)
        n_s = max(len(r.A) for r in regs)
        n_ch = len(regs)
        self.reg_a = np.zeros((n_ch, n_s, n_s))
        self.reg_b = np.zeros((n_ch, n_s, 2))
        self.reg_c = np.zeros((n_ch, n_s))
        self.reg_d = np.zeros((n_ch, 2))
        for c, r in enumerate(regs):
            s = len(r.A)
            self.reg_a[c, :s, :s], self.reg_b[c, :s], self.reg_c[c, :s] = r.A, r.B, r.C
            self.reg_d[c] = r.D
        self.regulators = regs
        self.zpetc = None
        preview = 2
        if controller.feedforward == ZPETC:
            self.zpetc = [zpetc_design(a, r, self.T) for a, r in zip(plant.axes, regs[:2],
                                                                       strict=True)]
            preview = max(preview, max(f.preview for f in self.zpetc))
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
        a = self.params
        self.theta = self.p0 / a["pitch"]
        self.omega = np.zeros(2)
        n_ch, n_s = self.reg_c.shape
        self.x_reg = np.zeros((n_ch, n_s))
        y0 = [encoder_angle(th, step) * p for th, step, p in
              zip(self.theta, a["encoder_step"], a["pitch"], strict=True)] + [0.0]
        for c, r in enumerate(self.regulators):
            self.x_reg[c, :len(r.A)] = r.initial_state([0.0, y0[c]])
        if self.zpetc is not None:
            self.zi = [np.zeros(max(len(f.numerator), len(f.denominator)) - 1)
                       for f in self.zpetc]

    def _window(self, k0, k1):
        """Reference (m) for global ticks k0 .. k1 - 1 (padded past the end by finish)."""
        return self.buf[k0 - self.base + self.history:k1 - self.base + self.history]

    def _run(self, k1):
        k0 = self.done
        m = k1 - k0
        T = self.T
        a = self.params
        ref_ext = self._window(k0 - 1, k1 + self.preview)
        ref = ref_ext[1:m + 1]
        # feedforward and prefilter: linear in the reference alone
        ff = np.zeros((m, 2))
        cmd = ref
        if self.controller.feedforward == TFF:
            r = ref_ext
            acc = (r[3:m + 3] - r[2:m + 2] - r[1:m + 1] + r[0:m]) / (2.0 * T * T)
            vel = (r[2:m + 2] - r[1:m + 1]) / T
            ff = acc + (a["viscous"] / a["inertia"]) * vel
        elif self.zpetc is not None:
            cmd = np.empty((m, 2))
            for ax, f in enumerate(self.zpetc):
                lead = ref_ext[1 + f.delay:, ax] - self.p0[ax]
                adv = np.zeros(m)
                for j, w in enumerate(f.advance):
                    adv += w * lead[j:j + m]
                out, self.zi[ax] = signal.lfilter(f.numerator, f.denominator, adv,
                                                  zi=self.zi[ax])
                cmd[:, ax] = out + self.p0[ax]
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
        """Run the closed loop over m ticks from the current state, with the position command
        ``cmd`` (m, 2) m, feedforward acceleration ``ff`` (m, 2) m/s^2, the reference's unit
        tangent (m, 2), curvature (m,) 1/m and position ``ref`` (m, 2) m. Returns the actual
        positions (m), currents (A), voltages (V) and saturation bits of the m ticks."""
        a = self.params
        m = len(cmd)
        pos = np.empty((m, 2))
        current = np.empty((m, 2))
        voltage = np.empty((m, 2))
        sat = np.empty(m, np.int64)
        c = np.ascontiguousarray
        run_loop(c(cmd, float), c(ff, float), c(tangent, float), c(curvature, float),
                 c(ref, float), self.controller.frame, self.reg_a, self.reg_b, self.reg_c,
                 self.reg_d, self.x_reg, self.theta, self.omega, a["inertia"], a["viscous"],
                 a["coulomb"], a["kt"], a["back_emf"], a["resistance"], a["i_max"],
                 a["u_max"], a["pitch"], a["encoder_step"], a["current_per_acceleration"],
                 self.T, pos, current, voltage, sat)
        return pos, current, voltage, sat

    def summary(self) -> dict:
        """Figures of the run (see ``_Stats.summary``) with the controller and plant."""
        out = self.stats.summary(self.plant)
        out.update(controller=self.controller.name,
                   controller_description=self.controller.description,
                   reference_samples=self.n_ref, settle_s=self.settle,
                   bandwidth_rad_s=self.plant.bandwidth,
                   derivative_filter_rad_s=self.plant.derivative_filter,
                   servo_period_s=self.T)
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
