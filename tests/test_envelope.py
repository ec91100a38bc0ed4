"""The travel envelope checked on the planned trajectory (envelope.py, issue 24 §4)."""

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.pipeline.envelope import Envelope
from cncinterp.pipeline.planner import plan_program
from cncinterp.stream.errors import GCodeError

from .conftest import lines_of, run_plan

# G42 with a 10 mm tool along y = 2: the compensated path runs at y = -3 from line 5 on
COMPENSATED = ("G21 G90 G17\nT1 M6\nG0 X10 Y20\nG42 D1 G1 X20 Y2 F600\nG1 X80 Y2\n"
               "G40 G1 X90 Y20\nM2\n")


def machine(y_min=0.0):
    box = {"vmax": 100.0, "amax": 1000.0, "min": 0.0, "max": 100.0}
    return machine_from_dict({"servo_period": 1e-3, "axes": {"x": box, "y": {**box,
                                                                             "min": y_min}},
                              "tools": {"1": {"diameter": 10.0}}})


@pytest.mark.parametrize("time_only", [False, True])
def test_a_compensated_path_leaving_the_travel_is_refused_on_its_line(time_only):
    with pytest.raises(GCodeError) as info:
        plan_program(lines_of(COMPENSATED), machine(-2.999), None, time_only=time_only)
    assert info.value.line == 5
    assert info.value.message == ("axis Y would move to -3.000000 mm on the planned path, "
                                  "outside its travel [-2.999, 100] mm")
    with pytest.raises(GCodeError) as info:            # the lead-in move already leaves
        plan_program(lines_of(COMPENSATED), machine(0.0), None, time_only=time_only)
    assert info.value.line == 4 and info.value.message.startswith("axis Y would move to -")


def test_a_path_inside_by_1_um_passes():
    _, cols = run_plan(COMPENSATED, machine(-3.001))
    assert cols["y"].min() == pytest.approx(-3.0, abs=1e-6)
    plan_program(lines_of(COMPENSATED), machine(-3.001), None, time_only=True)


def test_rounded_corners_on_the_boundary_stay_inside():
    text = "G21 G90\nG64 P0.1\nG1 X100 F6000\nY100\nX0\nY0\nM2\n"
    s, cols = run_plan(text, machine())
    assert s["corners_rounded"] == 3
    assert cols["x"].max() <= 100.0 and cols["y"].max() <= 100.0


def test_an_arc_leaving_the_travel_is_refused_by_its_extremes():
    with pytest.raises(GCodeError, match="axis Y would move to -20 mm, outside its travel"):
        plan_program(lines_of("G21 G90\nG0 X50 Y0\nG2 X50 Y0 I0 J-10 F600\nM2\n"),
                     machine(-5.0), None)


def test_envelope_without_limits_and_first_point_out():
    unbounded = machine_from_dict({"servo_period": 1e-3, "axes": {
        "x": {"vmax": 1.0, "amax": 1.0}, "y": {"vmax": 1.0, "amax": 1.0}}})
    assert Envelope.of(unbounded) is None
    env = Envelope.of(machine())
    env.check(np.array([[0.0, 0.0], [100.0, 100.0]]), np.array([1, 2]))
    with pytest.raises(GCodeError) as info:
        env.check(np.array([[50.0, 50.0], [100.5, 50.0], [101.0, 50.0], [99.0, 50.0]]),
                  np.array([3, 7, 7, 8]))
    assert info.value.line == 7 and "axis X would move to 101.000000 mm" in info.value.message
