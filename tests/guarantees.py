"""Checks of the hard guarantees on a written trajectory, shared by the tests."""

import numpy as np
from scipy.spatial import cKDTree

from cncinterp.stream.segments import Segment
from cncinterp.output import position_decimals


def dense_path(segs, spacing=2e-4):
    """Points along the programmed path, at most ``spacing`` (mm) apart."""
    pts = []
    for seg in segs:
        n = max(8, int(np.ceil(seg.length / spacing)) + 1)
        pts.append(seg.points(np.linspace(0.0, seg.length, n)))
    return np.vstack(pts)


def distance_to_path(samples, path):
    """Distance (mm) of each sample to the polyline through ``path`` (exact for the polyline:
    nearest vertex, then its two adjacent edges)."""
    tree = cKDTree(path)
    # the nearest edge need not touch the nearest vertex where the path comes back on itself
    # or its vertices are uneven: the edges of the 8 nearest vertices are tried
    _, near = tree.query(samples, k=min(8, len(path)))
    near = np.atleast_2d(near.T).T if near.ndim == 1 else near
    best = np.full(len(samples), np.inf)
    for k in near.T:
        best = np.minimum(best, np.linalg.norm(samples - path[k], axis=1))
        for lo in (k - 1, k):
            lo = np.clip(lo, 0, len(path) - 2)
            a, b = path[lo], path[lo + 1]
            ab = b - a
            den = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
            t = np.clip(np.sum((samples - a) * ab, axis=1) / den, 0.0, 1.0)
            d = np.linalg.norm(samples - (a + t[:, None] * ab), axis=1)
            best = np.minimum(best, d)
    return best


def exact_distance_to_path(points, path):
    """Distance (mm) of each of a few ``points`` to the polyline ``path``, every edge tried."""
    a, ab = path[:-1], np.diff(path, axis=0)
    den = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    out = []
    for p in points:
        t = np.clip(np.sum((p - a) * ab, axis=1) / den, 0.0, 1.0)
        out.append(np.min(np.linalg.norm(p - (a + t[:, None] * ab), axis=1)))
    return np.array(out)


def feed_ratios(steps, lines, feed_by_line, machine):
    """Speed over allowed speed (m,) of the servo steps ``steps`` (m, d) mm, each on the
    source line in ``lines`` (m,): the chord over the servo period against the feed of its
    line (mm/s, from ``feed_by_line``; a line not in it is not bounded) plus what rounding
    the written positions to their resolution q allows, 2 q / T."""
    T = machine.servo_period
    slack = 2.0 * 10.0 ** -position_decimals(machine) / T
    speed = np.sqrt(np.sum(np.asarray(steps, float) ** 2, axis=1)) / T
    feed = np.array([feed_by_line.get(int(n), np.inf) for n in lines], float)
    return speed / (feed + slack)


def check_feed(cols, machine, feed_by_line):
    """Assert the feed rule on CSV columns ``cols``: every servo step (row j: from the
    position of row j - 1 to that of row j) moves at most at the feed of its row's line
    (``feed_by_line``: mm/s by line number), to the rounding of the positions
    (``feed_ratios``). A blend between lines of different feeds takes the lower one, so
    the rule holds on the line it carries as well."""
    pos = np.stack([cols[a] for a in machine.axes], axis=1)
    ratio = feed_ratios(np.diff(pos, axis=0), cols["line"][1:], feed_by_line, machine)
    if len(ratio) and ratio.max() > 1.0:
        j = int(np.argmax(ratio)) + 1
        raise AssertionError(f"row {j} (line {int(cols['line'][j])}, t = "
                             f"{j * machine.servo_period:.6f} s) moves at {ratio[j - 1]:.6f} "
                             f"times its feed")


def jerk_allowance(machine):
    """What the CSV's rounding to resolution q allows a third difference (mm/s^3): 4 q / T^3."""
    return 4.0 * 10.0 ** -position_decimals(machine) / machine.servo_period ** 3


def check_jerk(pos, machine, allowance=None):
    """Assert the jerk guarantee on positions ``pos`` (m, d) mm of a machine with jmax: three
    rest ticks at each end, and |x[k+3] - 3 x[k+2] + 3 x[k+1] - x[k]| / T^3 <= jmax on every
    axis with one, plus ``allowance`` (mm/s^3; default the CSV's rounding, jerk_allowance)."""
    pos = np.asarray(pos, float)
    if np.all(pos == pos[0]):
        return np.zeros(pos.shape[1])          # no motion: one row at the start
    assert np.all(pos[:4] == pos[0]) and np.all(pos[-4:] == pos[-1]), "no rest at the ends"
    extra = jerk_allowance(machine) if allowance is None else allowance
    jerk = np.abs(np.diff(pos, 3, axis=0)).max(axis=0) / machine.servo_period ** 3
    over = jerk - (machine.jmax + extra)
    assert np.all(over <= 0.0), f"jerk {jerk} over jmax {machine.jmax} + {extra}"
    return jerk


def check_trajectory(cols, machine, segs, feed_by_line=None, path_tol=1e-3, corner_tol=1e-3,
                     jerk=True):
    """Assert the guarantees of ``cncinterp plan`` on CSV columns ``cols`` (with the jerk
    limit where the machine has one, unless ``jerk`` is False: a --no-jerk plan)."""
    axes = machine.axes
    T = machine.servo_period
    pos = np.stack([cols[a] for a in axes], axis=1)
    if jerk and machine.jerk_limited:
        check_jerk(pos, machine)
    inc = np.stack([cols["d" + a] for a in axes], axis=1)
    # increments add up to the positions (to the printed resolution)
    assert np.allclose(np.cumsum(inc, axis=0) + pos[0], pos, atol=1e-9, rtol=0)
    v = np.diff(pos, axis=0) / T
    a = np.diff(pos, 2, axis=0) / T**2
    assert np.all(np.abs(v) <= machine.vmax * (1 + 1e-6)), np.abs(v).max(axis=0)
    assert np.all(np.abs(a) <= machine.amax * (1 + 1e-3)), np.abs(a).max(axis=0)
    motion = [s for s in segs if isinstance(s, Segment)]
    if not motion:
        return
    assert np.array_equal(pos[0], motion[0].start) or np.allclose(pos[0], motion[0].start,
                                                                  atol=1e-9)
    assert np.allclose(pos[-1], motion[-1].end, atol=1e-9)
    # starts and ends at rest: the first and last steps are reached from rest within amax
    rest_step = machine.amax * T**2 * (1 + 1e-3)
    assert np.all(np.abs(pos[1] - pos[0]) <= rest_step)
    assert np.all(np.abs(pos[-1] - pos[-2]) <= rest_step)
    if feed_by_line is not None:
        rapid = {s.line for s in motion if s.rapid} - {s.line for s in motion if not s.rapid}
        check_feed(cols, machine, {n: np.inf if n in rapid else f
                                   for n, f in feed_by_line.items()})
    path = dense_path(motion)
    d = distance_to_path(pos, path)
    assert d.max() <= path_tol, d.max()
    corners = np.array([s.end for s in motion])
    dc = cKDTree(pos).query(corners)[0]
    # the distance to the sampled points overstates the distance to the trajectory by at most
    # half a sample step; the trajectory is straight between samples at that scale.
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    dc_true = exact_distance_to_path(corners, pos)
    assert dc_true.max() <= corner_tol, (dc_true.max(), dc.max(), step.max())
