"""The closed loop, compiled: per servo tick read the encoders, form the errors in the
controller's frame (frames.py), run the regulators, add the feedforward acceleration, turn
the table acceleration into current, apply the amplifier's current and voltage limits and
advance each axis exactly over the period (plant.py).

    loop = Loop(plant, regulators, frame)
    loop.start(p0)                                   # table and regulators at rest at p0 (m)
    pos, current, voltage, sat = loop.run(cmd, ff, tangent, curvature, ref)

The kernel takes its arguments packed: the per-block inputs, the regulators' matrices, the
state it updates in place, the per-axis parameters (one row per ``AXIS_ROWS`` name), the
flexible axes' step matrices and the outputs it fills. A rigid axis (chapter 3) takes
``step_axis``; a flexible one (``load_share`` > 0) ``step_flexible``, and its position is
the load side's, while the encoder stays on the motor.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel
from .frames import act, measure
from .plant import encoder_angle, flexible_model, step_axis, step_flexible

#: Rows of the per-axis parameter table (2 columns: X, Y), SI units.
AXIS_ROWS = ("inertia", "viscous", "coulomb", "kt", "back_emf", "resistance", "i_max",
             "u_max", "pitch", "encoder_step", "current_per_acceleration", "load_share")
#: Saturation flag bits of the errors CSV (bit a for axis a).
SATURATED_X, SATURATED_Y = 1, 2
(INERTIA, VISCOUS, COULOMB, KT, BACK_EMF, RESISTANCE, I_MAX, U_MAX, PITCH, ENCODER_STEP,
 AMPS_PER_ACC, LOAD_SHARE) = range(len(AXIS_ROWS))


@kernel
def run_loop(frame, inputs, regs, state, axis, flex, period, outputs):
    """Run the closed loop over the ticks of the block. ``inputs`` = (cmd (m, 2) m,
    feedforward acceleration (m, 2) m/s^2, unit tangent (m, 2), curvature (m,) 1/m, reference
    (m, 2) m); ``regs`` = the regulators' (A, B, C, D) stacked per channel; ``state`` =
    (regulator states, motor angles rad, motor speeds rad/s, twist and its rate (2, 2) rad,
    rad/s), updated in place; ``flex`` = the flexible axes' (Phi (2, 4, 4), Gamma (2, 4));
    ``outputs`` = (actual position (m, 2) m: the load side's on a flexible axis, current held
    over the tick (m, 2) A, amplifier voltage (m, 2) V, saturation bits (m,)), filled."""
    cmd, ff, tangent, curvature, ref = inputs
    reg_a, reg_b, reg_c, reg_d = regs
    x_reg, theta, omega, twist = state
    out_pos, out_current, out_voltage, out_sat = outputs
    n_ch = reg_a.shape[0]
    e = np.zeros(n_ch)
    y = np.zeros(n_ch)
    u_ch = np.zeros(n_ch)
    new = np.zeros(reg_a.shape[1])      # the next regulator state, scratch
    meas = np.zeros(2)
    err = np.zeros(2)
    for k in range(cmd.shape[0]):
        for a in range(2):
            meas[a] = encoder_angle(theta[a], axis[ENCODER_STEP, a]) * axis[PITCH, a]
            if axis[LOAD_SHARE, a] > 0.0:
                out_pos[k, a] = (theta[a] + twist[a, 0]) * axis[PITCH, a]
            else:
                out_pos[k, a] = theta[a] * axis[PITCH, a]
            err[a] = cmd[k, a] - meas[a]
        tx = tangent[k, 0]
        ty = tangent[k, 1]
        gx, gy = measure(frame, err, meas, tx, ty, curvature[k], ref[k, 0], ref[k, 1], e, y)
        _regulate(reg_a, reg_b, reg_c, reg_d, x_reg, e, y, u_ch, new)
        acc_x, acc_y = act(frame, u_ch, tx, ty, gx, gy)
        out_sat[k] = _drive(acc_x + ff[k, 0], acc_y + ff[k, 1], axis, (theta, omega, twist),
                            flex, period, out_current[k], out_voltage[k])


@kernel
def _regulate(reg_a, reg_b, reg_c, reg_d, x_reg, e, y, u_ch, new):
    """One tick of every channel's regulator: outputs into ``u_ch``, states advanced."""
    n_s = reg_a.shape[1]
    for c in range(reg_a.shape[0]):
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


@kernel
def _drive(acc_x, acc_y, axis, motion, flex, period, current, voltage):
    """Amplifiers and motors over one tick: the commanded accelerations (m/s^2) as current,
    clipped to the current limit and to what the supply allows against the back-EMF (of the
    motor's speed), then each axis advanced exactly (``motion`` = (theta, omega, twist), as
    ``run_loop``'s state). Fills ``current`` (A) and ``voltage`` (V); returns the saturation
    bits."""
    theta, omega, twist = motion
    phi, gamma = flex
    sat = 0
    for a in range(2):
        acc = acc_x if a == 0 else acc_y
        i_cmd = acc * axis[AMPS_PER_ACC, a]
        emf = axis[BACK_EMF, a] * omega[a]
        r = axis[RESISTANCE, a]
        hi = min(axis[I_MAX, a], (axis[U_MAX, a] - emf) / r)
        lo = max(-axis[I_MAX, a], (-axis[U_MAX, a] - emf) / r)
        cur = i_cmd
        if cur > hi:
            cur = hi
            sat |= 1 << a
        elif cur < lo:
            cur = lo
            sat |= 1 << a
        current[a] = cur
        voltage[a] = r * cur + emf
        if axis[LOAD_SHARE, a] > 0.0:
            theta[a], omega[a], twist[a, 0], twist[a, 1] = step_flexible(
                theta[a], omega[a], twist[a, 0], twist[a, 1], axis[KT, a] * cur, phi[a],
                gamma[a])
        else:
            theta[a], omega[a] = step_axis(theta[a], omega[a], axis[KT, a] * cur,
                                           axis[INERTIA, a], axis[VISCOUS, a],
                                           axis[COULOMB, a], period)
    return sat


def stack_regulators(regulators):
    """The regulators' (A, B, C, D) zero-padded to the largest state and stacked per channel:
    (n_ch, n_s, n_s), (n_ch, n_s, 2), (n_ch, n_s), (n_ch, 2)."""
    n_s = max(len(r.A) for r in regulators)
    n_ch = len(regulators)
    reg_a, reg_b = np.zeros((n_ch, n_s, n_s)), np.zeros((n_ch, n_s, 2))
    reg_c, reg_d = np.zeros((n_ch, n_s)), np.zeros((n_ch, 2))
    for c, r in enumerate(regulators):
        s = len(r.A)
        reg_a[c, :s, :s], reg_b[c, :s], reg_c[c, :s] = r.A, r.B, r.C
        reg_d[c] = r.D
    return reg_a, reg_b, reg_c, reg_d


class Loop:
    """The closed loop's state between blocks: regulator states, motor angles and speeds."""

    def __init__(self, plant, regulators, frame):
        self.frame = frame
        self.period = plant.period
        self.regulators = regulators
        self.regs = stack_regulators(regulators)
        arrays = plant.arrays()
        self.axis = np.array([arrays[name] for name in AXIS_ROWS])
        self.flex = flexible_steps(plant)

    def start(self, p0):
        """The table at rest at ``p0`` (2,) m, each regulator at rest on its encoder reading
        (integrators empty)."""
        self.theta = np.asarray(p0, float) / self.axis[PITCH]
        self.omega = np.zeros(2)
        self.twist = np.zeros((2, 2))
        self.x_reg = np.zeros(self.regs[2].shape)
        y0 = [encoder_angle(th, step) * p for th, step, p in
              zip(self.theta, self.axis[ENCODER_STEP], self.axis[PITCH], strict=True)] + [0.0]
        for c, r in enumerate(self.regulators):
            self.x_reg[c, :len(r.A)] = r.initial_state([0.0, y0[c]])

    def run(self, cmd, ff, tangent, curvature, ref):
        """Run m ticks from the current state with the position command ``cmd`` (m, 2) m,
        feedforward acceleration ``ff`` (m, 2) m/s^2, the reference's unit tangent (m, 2),
        curvature (m,) 1/m and position ``ref`` (m, 2) m. Returns the actual positions (m),
        currents (A), voltages (V) and saturation bits of the m ticks."""
        m = len(cmd)
        outputs = (np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2)), np.empty(m, np.int64))
        c = np.ascontiguousarray
        inputs = (c(cmd, float), c(ff, float), c(tangent, float), c(curvature, float),
                  c(ref, float))
        run_loop(self.frame, inputs, self.regs, (self.x_reg, self.theta, self.omega, self.twist),
                 self.axis, self.flex, self.period, outputs)
        return outputs


def flexible_steps(plant):
    """The step matrices (Phi (2, 4, 4), Gamma (2, 4)) of ``plant``'s axes over its period,
    from ``flexible_model`` for a flexible axis, zeros (unused) for a rigid one."""
    phi, gamma = np.zeros((2, 4, 4)), np.zeros((2, 4))
    for a, axis in enumerate(plant.axes):
        if axis.flexible:
            phi[a], gamma[a] = flexible_model(axis, plant.period)
    return phi, gamma
