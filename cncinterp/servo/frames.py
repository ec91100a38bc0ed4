"""Frames: where a controller measures its errors and where its regulators act (thesis 3.3,
3.4), and the reference's path frame (unit tangent, curvature) that they use.

    tangent, curvature = path_frame(ref_ext, period, last_tangent, last_curvature, q)
    gx, gy = measure(frame, err, meas, tx, ty, kappa, rx, ry, e, y)    # compiled, per tick
    acc_x, acc_y = act(frame, u, tx, ty, gx, gy)

``AXES`` (CSC): one regulator per axis on the axis error E = r - x. ``TANGENT_NORMAL`` (TC):
one regulator on the tangential error t.E and one on the contour error n.E, t the unit
tangent of the reference and n = t turned +90 deg; their outputs are turned back to the axes.
``CROSS_COUPLED`` (CCC, Koren 1980, (3.7)-(3.9)): the axis regulators plus a contour
regulator on n.E, its output added along n. ``CROSS_COUPLED_CIRCLE`` (LCCC): as CCC, with the
contour error measured to the osculating circle of the reference and the correction along
that circle's radius through the actual point. The codes are read here only: a new frame is
one code and a branch in ``measure`` and ``act``.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel

AXES = 0
TANGENT_NORMAL = 1
CROSS_COUPLED = 2
CROSS_COUPLED_CIRCLE = 3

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


@kernel
def measure(frame, err, meas, tx, ty, kap, rx, ry, e, y):
    """Fill the regulators' inputs e (errors, m) and y (measured positions, m) from the axis
    errors ``err`` and encoder positions ``meas`` (2,) m, with the reference's unit tangent
    (tx, ty), curvature ``kap`` (1/m) and position (rx, ry) m; returns the contour channel's
    direction (gx, gy) (unused by frames without one)."""
    nx = -ty
    ny = tx
    gx = 0.0
    gy = 0.0
    if frame == TANGENT_NORMAL:
        e[0] = tx * err[0] + ty * err[1]
        y[0] = tx * meas[0] + ty * meas[1]
        e[1] = nx * err[0] + ny * err[1]
        y[1] = nx * meas[0] + ny * meas[1]
        return gx, gy
    e[0] = err[0]
    e[1] = err[1]
    y[0] = meas[0]
    y[1] = meas[1]
    if frame == CROSS_COUPLED or frame == CROSS_COUPLED_CIRCLE:
        gx = nx
        gy = ny
        eps = nx * err[0] + ny * err[1]
        if frame == CROSS_COUPLED_CIRCLE and abs(kap) > FLAT_CURVATURE:
            sgn = 1.0 if kap > 0.0 else -1.0
            cx = rx + nx / kap
            cy = ry + ny / kap
            dx = meas[0] - cx
            dy = meas[1] - cy
            rho = math.sqrt(dx * dx + dy * dy)
            if rho > 0.0:
                eps = sgn * (rho - 1.0 / abs(kap))
                gx = -sgn * dx / rho
                gy = -sgn * dy / rho
        e[2] = eps
        y[2] = gx * meas[0] + gy * meas[1]
    return gx, gy


@kernel
def act(frame, u, tx, ty, gx, gy):
    """The table acceleration (acc_x, acc_y) m/s^2 from the regulators' outputs ``u``."""
    if frame == TANGENT_NORMAL:
        return u[0] * tx + u[1] * -ty, u[0] * ty + u[1] * tx
    acc_x = u[0]
    acc_y = u[1]
    if frame == CROSS_COUPLED or frame == CROSS_COUPLED_CIRCLE:
        acc_x += u[2] * gx
        acc_y += u[2] * gy
    return acc_x, acc_y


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
    _hold(tangent, moving, last_tangent)
    slowest = max(REST_SPEED, math.sqrt(2.0 * resolution / (period**2 * CURVATURE_NOISE)))
    known = speed > slowest
    curvature = np.empty(len(v))
    cross = v[:, 0] * acc[:, 1] - v[:, 1] * acc[:, 0]
    curvature[known] = cross[known] / speed[known] ** 3
    _hold(curvature, known, last_curvature)
    return tangent, curvature


def _hold(values, known, before):
    """Give each row of ``values`` that is not ``known`` the last known row's value (``before``
    ahead of the first), in place."""
    idx = np.where(known, np.arange(len(values)), -1)
    np.maximum.accumulate(idx, out=idx)
    values[idx >= 0] = values[idx[idx >= 0]]
    values[idx < 0] = before
