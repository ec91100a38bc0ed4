"""Helpers for the simulator tests: a linear table and runs that keep every column."""

import numpy as np
from scipy import signal

from cncinterp.servo.controllers import get_controller
from cncinterp.servo.plant import plant_from_dict
from cncinterp.servo import Simulator

T = 4e-5
WC = 126.0
JX = 4.4205e-4
KT = 0.463


def linear_plant(derivative_filter=0.0, **axis):
    """Table 3.2 with an ideal encoder and limits too high to reach: a linear loop."""
    table = {"encoder_counts": 0, "i_max": 1e6, "u_max": 1e9}
    table.update(axis)
    return plant_from_dict({"derivative_filter": derivative_filter, "x": dict(table),
                            "y": dict(table)}, T)


class Rows:
    """Writer stand-in that keeps the columns (SI) of every block."""

    def __init__(self):
        self.blocks = []

    def write(self, cols):
        self.blocks.append(cols)

    def __getitem__(self, key):
        return np.concatenate([b[key] for b in self.blocks])


def simulate(plant, name, ref_mm, settle=0.0):
    """Run the reference (m, 2) mm through the controller; returns (rows, summary)."""
    rows = Rows()
    sim = Simulator(plant, get_controller(name), rows, settle=settle)
    for i in range(0, len(ref_mm), 7000):
        sim.push(ref_mm[i:i + 7000])
    return rows, sim.finish()


def run_frame(plant, name, cmd, tangent, curvature=None):
    """The closed loop with a given frame: cmd (m, 2) m and a fixed unit ``tangent``."""
    sim = Simulator(plant, get_controller(name), Rows())
    sim.start(cmd[0])
    m = len(cmd)
    tan = np.tile(np.asarray(tangent, float), (m, 1))
    kappa = np.zeros(m) if curvature is None else curvature
    pos, *_ = sim.loop(cmd, np.zeros((m, 2)), tan, kappa, cmd)
    return pos


def table_3_1(kind, wc=WC, J=JX, kt=KT):
    """Continuous T(s) of Table 3.1 (num, den) from its gain formulas (NOTES.md's PID fix)."""
    if kind in ("sf", "pd"):
        kp, kd = wc**2 * J / kt, 2 * wc * J / kt
        num = [kp * kt] if kind == "sf" else [kd * kt, kp * kt]
        return num, [J, kd * kt, kp * kt]
    kp, kd, ki = 3 * wc**2 * J / kt, 3 * wc * J / kt, wc**3 * J / kt
    return [kd * kt, kp * kt, ki * kt], [J, kd * kt, kp * kt, ki * kt]


def continuous_response(tf, t, u):
    """Response of the continuous ``tf`` to u(t) from rest."""
    _, y, _ = signal.lsim(tf, u, t)
    return y
