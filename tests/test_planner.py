"""Regression tests of the planner on real-machine settings (issue 8): near-stops between arcs
at coarse servo periods, samples on the curve on a fast machine, the feed at crawl speeds."""

import numpy as np
import pytest

from cncinterp.config import machine_from_dict
from cncinterp.geometry import Segment

from .conftest import run_plan, segments
from .guarantees import check_trajectory


def router(period=0.001):
    """The 1 kHz router of the issues (x/y 100 mm/s, 1000 mm/s^2), at ``period`` s."""
    return machine_from_dict({"servo_period": period, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0}}})


def fast(period=0.001):
    """A fast machine: every axis 3000 mm/s, 30000 mm/s^2."""
    axis = {"vmax": 3000.0, "amax": 30000.0}
    return machine_from_dict({"servo_period": period,
                              "axes": {"x": dict(axis), "y": dict(axis), "z": dict(axis)}})


NEAR_STOP_ARCS = """G21 G90 G17
G0 X-72.588 Y-13.262
G1 F351 X-72.588 Y-13.262
G2 X-65.559 Y-4.411 R9.087
G3 X-65.408 Y-4.18 R0.2
G1 X-65.667 Y-2.778
G3 X-65.908 Y-2.619 R0.2
M30"""

FULL_CIRCLES = """G21 G90 G17
G0 X12.525 Y35
G1 F1000
G3 X13.544 Y33.597 I1.475 J0
X14.456 Y36.403 I0.456 J1.403
X13.544 Y33.597 I-0.456 J-1.403
X13.878 Y33.767 I0.082 J0.252
G1 X13.919 Y33.893
M2"""


def planned(text, machine):
    segs = [s for s in segments(text, machine) if isinstance(s, Segment)]
    summary, cols = run_plan(text, machine)
    return segs, summary, cols


@pytest.mark.parametrize("period", [0.0005, 0.001, 0.002])
@pytest.mark.parametrize("text", [NEAR_STOP_ARCS, FULL_CIRCLES], ids=["near-stop", "circles"])
def test_near_stops_between_arcs_keep_the_acceleration_limit(text, period):
    machine = router(period)
    segs, summary, cols = planned(text, machine)
    feeds = {s.line: (np.inf if s.rapid else s.feed) for s in segs}
    check_trajectory(cols, machine, segs, feeds)
    assert max(summary["acceleration_fraction_of_limit"].values()) <= 1.0


def test_samples_lie_on_the_arc_on_a_fast_machine():
    machine = fast()
    text = "G1 X10 F60000\nG3 X10 Y0 I-10 J0\nM2"
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    on_arc = cols["line"] == 2
    radius = np.hypot(cols["x"][on_arc], cols["y"][on_arc])
    assert np.max(np.abs(radius - 10.0)) <= 1e-3


def test_short_spline_on_a_fast_machine_stays_on_the_curve():
    machine = fast()
    text = "G1 X1 F1493\nG5 X2 Y0.3 I0.05 J0.4 P-0.6 Q0.05\nM2"
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})


def test_feed_holds_at_crawl_speed():
    machine = fast()
    text = "G1 X0.05 F2.5\nM2"
    segs, _, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    pos = np.stack([cols[a] for a in machine.axes], axis=1)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / machine.servo_period
    assert speed.max() <= 2.5 / 60.0 * (1 + 1e-6)


NEAR_TANGENT = {
    # CAM rounds a fillet's centre: the joins turn by a few milliradians
    "line-arc-line": "G1 X5 F800\nG3 X10 Y5 I0 J5.004\nG1 Y10\nM2",
    "arc-arc": "G1 X5 F800\nG3 X10 Y5 I0 J5.003\nG2 X15 Y10 I5.002 J0\nM2",
    "line-spline": "G1 X5 F800\nG5 X10 Y3 I2 J0.004 P-2 Q0\nG1 X15 Y3.004\nM2",
    "helix-line": "G1 X5 Z-0.637 F800\nG3 X10 Y5 Z-1.637 I0 J5.004\nG1 Y10 Z-2.274\nM2",
    "G18 line-arc": "G18 G1 X5 F800\nG2 X10 Z5 I0 K5.004\nG1 Z10\nM2",
}


@pytest.mark.parametrize("name", list(NEAR_TANGENT))
def test_near_tangent_joins_pass_at_the_feed(name):
    """Issue 10.1: a join a few milliradians off tangent (exact mode, 1 kHz router) keeps the
    programmed feed, as an exactly tangent one does."""
    machine = machine_from_dict({"servo_period": 0.001, "axes": {
        "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0},
        "z": {"vmax": 50.0, "amax": 500.0}}})
    text = "G21 G90\nG0 X0 Y0 Z0\n" + NEAR_TANGENT[name]
    segs, summary, cols = planned(text, machine)
    check_trajectory(cols, machine, segs, {s.line: s.feed for s in segs})
    pos = np.stack([cols[a] for a in machine.axes], axis=1)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / machine.servo_period
    line = cols["line"][1:]
    feed = 800.0 / 60.0
    # from the first tick at the feed to the last: no dip at any join
    at_feed = np.flatnonzero(speed >= 0.999 * feed)
    middle = speed[at_feed[0]:at_feed[-1] + 1]
    assert len(set(line[at_feed[0]:at_feed[-1] + 1])) >= 2
    assert middle.min() >= 0.99 * feed, middle.min()
