"""Issue 21's rest-to-rest references with jerk limits, from Ruckig, and cncinterp against them.

    pip install -e '.[bench]'                      # ruckig
    python benchmarks/jerk_references.py           # Ruckig's table, then cncinterp's plans
    python benchmarks/jerk_references.py --only ruckig

Each reference is a sum of rest-to-rest straight moves, each Ruckig's time-optimal profile:
2.5 mm along X and at 45 degrees (Table 5.1: 120 mm/s, 5000 mm/s^2 per axis, jmax 1e5 / 1e6 /
1e7 mm/s^3), a 100 mm square with exact stops (G61.1) and 10 mm on the router (100 mm/s,
1000 mm/s^2). A straight move must stay on its line, so the reference is the 1-D profile along
the path with the path's limits (each axis's limit over its direction cosine, and the feed);
Ruckig's phase-synchronised multi-axis profile (``Synchronization.Phase``), which keeps the
axes' profiles proportional, gives the same time, and is printed beside it with its largest
distance from the line.

cncinterp plans each move as a tiny G-code program (F7200 on the line, F10182 on the diagonal,
F6000 on the router) on a machine TOML with the limits and ``jmax`` under each [axes.NAME]
(``cncinterp.plan``), and once more without ``jmax``. A plan passes within 0.5 % plus one
servo period per move of the reference. A plan well below the reference breaks the jerk limit:
the last column gives the summary's peak jerk against jmax, or its keys that contain "jerk",
or "jerk not applied by this build" where it has none. Times in ms.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: Rigs: servo period (s) and, per axis, vmax (mm/s) and amax (mm/s^2).
THESIS = dict(servo=4.0e-5, vmax=120.0, amax=5000.0)
ROUTER = dict(servo=1.0e-3, vmax=100.0, amax=1000.0)
REL = 5e-3                  # the issue's relative allowance, beside one servo period per move
NO_JERK = "jerk not applied by this build"


@dataclass(frozen=True)
class Move:
    """A program of rest-to-rest straight moves: ``legs`` displacements (mm, X and Y) from
    the origin on, at ``feed`` mm/min, on ``rig`` with ``jmax`` (mm/s^3) on both axes."""

    name: str
    legs: tuple
    rig: dict
    feed: float
    jmax: float
    issue_ms: float

    def program(self) -> str:
        """The G-code: G61.1 (exact stops) when it has several legs."""
        pos, lines = np.zeros(2), []
        for k, leg in enumerate(self.legs):
            pos = pos + leg
            lines.append(f"X{pos[0]:.9f} Y{pos[1]:.9f}" + (f" F{self.feed:g}" if k == 0 else ""))
        mode = "G61.1 " if len(self.legs) > 1 else ""
        return "\n".join([f"G21 G90 {mode}G1 {lines[0]}", *lines[1:], "M2"]) + "\n"


def moves() -> list:
    """Issue 21's table of rest-to-rest moves, with its Ruckig figures (ms)."""
    d = 2.5 / math.sqrt(2.0)
    out = [Move("2.5 mm along X", ((2.5, 0.0),), THESIS, 7200, j, ms)
           for j, ms in ((1e5, 92.83), (1e6, 50.00), (1e7, 45.22))]
    out += [Move("2.5 mm at 45 deg", ((d, d),), THESIS, 10182, j, ms)
            for j, ms in ((1e5, 82.70), (1e6, 42.94), (1e7, 38.11))]
    square = ((100.0, 0.0), (0.0, 100.0), (-100.0, 0.0), (0.0, -100.0))
    out += [Move("100 mm square, G61.1", square, ROUTER, 6000, j, ms)
            for j, ms in ((1e4, 4800.0), (1e5, 4440.0), (1e6, 4404.0))]
    out += [Move("10 mm, router", ((10.0, 0.0),), ROUTER, 6000, 5e4, 221.0)]
    return out


def _ruckig(n, target, vmax, amax, jmax, phase):
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory
    inp = InputParameter(n)
    inp.current_position, inp.target_position = [0.0] * n, list(target)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
    if phase:
        inp.synchronization = Synchronization.Phase
    traj = Trajectory(n)
    if Ruckig(n).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise RuntimeError(f"Ruckig failed on {target}")
    return traj


def path_limits(leg, rig, jmax, feed_mm_s):
    """The straight move's limits along its path: (length mm, v mm/s, a mm/s^2, j mm/s^3),
    each axis's limit (``rig``'s vmax, amax and ``jmax``, a number or one per axis) over its
    direction cosine, the speed also within the feed."""
    leg = np.asarray(leg, float)
    length, moving = float(np.linalg.norm(leg)), np.abs(leg) > 1e-12
    u = np.abs(leg[moving]) / length

    def along(limit):                       # one limit for every axis, or one per axis
        return float(np.min(np.broadcast_to(np.asarray(limit, float), leg.shape)[moving] / u))

    return length, min(along(rig["vmax"]), feed_mm_s), along(rig["amax"]), along(jmax)


def straight_time(leg, rig, jmax, feed_mm_s) -> float:
    """Ruckig's least time (s) of a rest-to-rest straight move ``leg`` (mm) along its path."""
    length, v, a, j = path_limits(leg, rig, jmax, feed_mm_s)
    return _ruckig(1, [length], [v], [a], [j], phase=False).duration


def phase_synchronised(leg, rig, jmax, samples=2001):
    """Ruckig's per-axis profile, phase-synchronised: (duration s, largest distance mm of
    the motion from the line through ``leg``) over ``samples`` instants."""
    leg = np.asarray(leg, float)
    traj = _ruckig(leg.size, leg, [rig["vmax"]] * leg.size, [rig["amax"]] * leg.size,
                   [jmax] * leg.size, phase=True)
    t = np.linspace(0.0, traj.duration, samples)
    p = np.array([traj.at_time(x)[0] for x in t])
    unit = leg / np.linalg.norm(leg)
    off = p - np.outer(p @ unit, unit)
    return traj.duration, float(np.max(np.linalg.norm(off, axis=1)))


def reference_s(move: Move) -> float:
    """The move's reference (s): the sum of its legs' straight rest-to-rest times."""
    return sum(straight_time(leg, move.rig, move.jmax, move.feed / 60.0) for leg in move.legs)


def machine_toml(rig, jmax=None) -> str:
    """A machine file with X and Y at ``rig``'s limits, and ``jmax`` (mm/s^3) on each."""
    out = [f"servo_period = {rig['servo']!r}"]
    for axis in ("x", "y"):
        out += [f"[axes.{axis}]", f"vmax = {rig['vmax']!r}", f"amax = {rig['amax']!r}"]
        if jmax is not None:
            out.append(f"jmax = {float(jmax)!r}")
    return "\n".join(out) + "\n"


def jerk_keys(summary, prefix="") -> list:
    """The summary's keys (dotted, nested ones too) whose names contain "jerk"."""
    out = []
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if "jerk" in str(key).lower():
            out.append(name)
        if isinstance(value, dict):
            out += jerk_keys(value, name + ".")
    return out


def jerk_note(summary) -> str:
    """What the plan's summary says of jerk: its peak against jmax where it gives
    ``jerk_fraction_of_limit`` (per axis), else its jerk keys, else ``NO_JERK``."""
    keys = jerk_keys(summary)
    if not keys:
        return NO_JERK
    frac = summary.get("jerk_fraction_of_limit")
    if isinstance(frac, dict) and frac:
        worst = max(v for v in frac.values() if v is not None)
        limits = [v for v in summary.get("jmax_mm_s3", {}).values() if v]
        room = summary.get("jerk_rounding_mm_s3", 0.0) / min(limits) if limits else 0.0
        return f"peak jerk {worst:.6f} of jmax" + (
            f" OVER THE LIMIT (+ {room:.4f} for the CSV's rounding)" if worst > 1 + room + 1e-9
            else (f" (within the CSV's rounding, {room:.4f})" if worst > 1 else ""))
    return "summary reports " + ", ".join(keys)


def plan_summary(program, rig, jmax, tolerance=0.0) -> dict:
    """The summary (``cncinterp plan --summary``'s dict) of cncinterp's plan of the G-code
    ``program`` on ``rig`` with ``jmax`` (mm/s^3, None: none) and ``tolerance`` (mm), both
    written to files and planned as ``cncinterp plan prog.nc --machine m.toml`` plans them
    (``cncinterp.plan``)."""
    import cncinterp
    with tempfile.TemporaryDirectory() as tmp:
        prog, machine = Path(tmp, "prog.nc"), Path(tmp, "m.toml")
        prog.write_text(program)
        machine.write_text(machine_toml(rig, jmax))
        return cncinterp.plan(str(prog), str(machine), tolerance=tolerance).summary


def plan_time(program, rig, jmax, tolerance=0.0):
    """``plan_summary``'s cycle time (s) and its ``jerk_note``."""
    summary = plan_summary(program, rig, jmax, tolerance)
    return summary["cycle_time_s"], jerk_note(summary)


def verdict(ours, ref, allowed):
    """PASS within ``allowed`` (s) of ``ref``; below it, the jerk limit cannot have held."""
    if abs(ours - ref) <= allowed:
        return "PASS"
    return "FAIL (below the jerk-limited optimum)" if ours < ref else "FAIL"


def print_references(items):
    print("Ruckig's rest-to-rest references (issue 21), ms: along the path (1-D, the path's "
          "limits and the feed) and per axis, phase-synchronised")
    print(f"{'move':24s} {'jmax':>6s} {'path':>10s} {'phase sync':>10s} {'off line mm':>11s} "
          f"{'issue':>8s}  within 0.5 %")
    for move in items:
        path = 1e3 * reference_s(move)
        syn = [phase_synchronised(leg, move.rig, move.jmax) for leg in move.legs]
        phase, off = 1e3 * sum(s[0] for s in syn), max(s[1] for s in syn)
        ok = abs(path - move.issue_ms) <= REL * move.issue_ms
        print(f"{move.name:24s} {move.jmax:6.0e} {path:10.4f} {phase:10.4f} {off:11.1e} "
              f"{move.issue_ms:8.2f}  {'PASS' if ok else 'FAIL'} "
              f"({100 * (path / move.issue_ms - 1):+.3f} %)")


def print_plans(items):
    print("\ncncinterp against the references (cncinterp.plan on a machine TOML with jmax), ms; "
          "allowed: 0.5 % + one servo period per move")
    print(f"{'move':24s} {'jmax':>6s} {'cncinterp':>10s} {'reference':>10s} {'ratio':>7s} "
          f"{'allowed':>8s} {'no jmax':>10s}  verdict; jerk")
    for move in items:
        ref = reference_s(move)
        ours, jerk = plan_time(move.program(), move.rig, move.jmax)
        free, _ = plan_time(move.program(), move.rig, None)
        allowed = REL * ref + len(move.legs) * move.rig["servo"]
        print(f"{move.name:24s} {move.jmax:6.0e} {1e3 * ours:10.3f} {1e3 * ref:10.3f} "
              f"{ours / ref:7.4f} {1e3 * allowed:8.3f} {1e3 * free:10.3f}  "
              f"{verdict(ours, ref, allowed)}; {jerk}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("ruckig", "cncinterp"), help="run one part only")
    args = ap.parse_args(argv)
    items = moves()
    if args.only != "cncinterp":
        print_references(items)
    if args.only != "ruckig":
        print_plans(items)


if __name__ == "__main__":
    main()
