"""Cycle time of `cncinterp plan` against the time optimum computed independently by TOPP-RA.

    pip install -e '.[bench]'        # toppra
    python benchmarks/optimality.py

Paths (all from the origin, at rest at both ends): the thesis's corner (2.5 mm legs, 120 mm/s,
Table 5.1 limits), the same corner turned by 45 degrees so that both axes move on both legs,
a teardrop of two G5 splines (Table 4.1 limits), a circle of radius 2 mm
and a five-pointed star (Table 5.1). TOPP-RA gets the exact programmed geometry, split at the
sharp corners into rest-to-rest pieces (following a corner exactly needs a stop there), with
the axis velocity and acceleration limits and the feed (a velocity limit on a third path
coordinate equal to arc length). cncinterp blends each corner within 0.5 um instead of
stopping, so a ratio slightly below 1 is possible at corners.
"""

from __future__ import annotations

import io
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cncinterp.machine.config import preset  # noqa: E402
from cncinterp.stream.segments import Segment, turn_angle  # noqa: E402
from cncinterp.program.interpreter import Interpreter  # noqa: E402
from cncinterp.pipeline.planner import plan_program  # noqa: E402


def star_program():
    pts = [(10 * math.cos(math.pi / 2 + k * 4 * math.pi / 5),
            10 * math.sin(math.pi / 2 + k * 4 * math.pi / 5)) for k in range(6)]
    x0, y0 = pts[0]
    lines = ["G21 G90 G17 G1 F7200"] + [f"X{x - x0:.6f} Y{y - y0:.6f}" for x, y in pts[1:]]
    return "\n".join(lines + ["M2"])


def rotated_corner_program(leg=2.5):
    """The thesis's 90-degree corner turned by 45 degrees: legs along (1, 1) and (-1, 1)."""
    h = leg / math.sqrt(2.0)
    return f"G21 G90 G1 X{h:.6f} Y{h:.6f} F7200\nX0 Y{2 * h:.6f}\nM2"


CASES = [
    ("corner 2.5 mm", "table5.1", "G21 G90 G1 X2.5 F7200\nY2.5\nM2"),
    ("corner at 45 deg", "table5.1", rotated_corner_program()),
    ("teardrop G5", "table4.1",
     "G21 G90 G17\nG5 X-20 Y0 I-10 J8 P0 Q8 F7200\nG5 X0 Y0 P-10 Q-8\nM2"),
    ("circle r=2", "table5.1", "G21 G90 G17\nG3 X0 Y0 I2 J0 F7200\nM2"),
    ("star {5/2}", "table5.1", star_program()),
]


def pieces(segments, sharp=1e-3):
    """Split the segment list at tangent discontinuities (exact following stops there)."""
    out, cur = [], []
    for seg in segments:
        if cur and turn_angle(cur[-1].tangent(cur[-1].length), seg.tangent(0.0)) > sharp:
            out.append(cur)
            cur = []
        cur.append(seg)
    if cur:
        out.append(cur)
    return out


def toppra_time(segs, machine, per_mm=50):
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    s_parts, p_parts, s0 = [], [], 0.0
    for seg in segs:
        n = max(20, int(seg.length * per_mm))
        s = np.linspace(0.0, seg.length, n)
        if p_parts:
            s = s[1:]
        s_parts.append(s0 + s)
        p_parts.append(seg.points(s))
        s0 += seg.length
    s = np.concatenate(s_parts)
    xy = np.vstack(p_parts)
    way = np.column_stack([xy, s])                   # third coordinate: arc length (feed)
    path = ta.SplineInterpolator(s, way)
    feed = min(seg.feed for seg in segs)
    vlim = np.column_stack([-np.append(machine.vmax, feed), np.append(machine.vmax, feed)])
    alim = np.column_stack([-np.append(machine.amax, 1e6), np.append(machine.amax, 1e6)])
    cons = [constraint.JointVelocityConstraint(vlim),
            constraint.JointAccelerationConstraint(alim)]
    grid = np.linspace(0, s[-1], max(200, int(s[-1] * 200)) + 1)
    inst = algo.TOPPRA(cons, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    traj = inst.compute_trajectory(0, 0)
    return float(traj.duration)


def main():
    try:
        import toppra  # noqa: F401
    except ImportError:
        sys.exit("toppra is not installed: pip install -e '.[bench]'")
    print(f"{'path':16s} {'limits':9s} {'cncinterp s':>12s} {'TOPP-RA s':>11s} {'ratio':>8s}")
    for name, limits, text in CASES:
        machine = preset(limits)
        lines = list(enumerate(text.splitlines(), start=1))
        summary = plan_program(lines, machine, io.BytesIO())
        ours = summary["cycle_time_s"]
        segs = [s for s in Interpreter(machine).run(lines) if isinstance(s, Segment)]
        ref = sum(toppra_time(p, machine) for p in pieces(segs))
        print(f"{name:16s} {limits:9s} {ours:12.5f} {ref:11.5f} {ours / ref:8.4f}")


if __name__ == "__main__":
    main()
