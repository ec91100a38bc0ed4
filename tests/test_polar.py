"""Polar coordinates (@ radius, ^ angle) as LinuxCNC's find_ends reads them: the examples of
LinuxCNC's G-code overview ("Polar Coordinates") and every refusal's line."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter
from cncinterp.program.oword import expand
from cncinterp.program.parameters import Parameters
from cncinterp.program.polar import polar_words

from .conftest import lines_of, segments
from .interpreting import refusal_table


def ends(text, machine):
    return [s.end.tolist() for s in segments(text, machine) if not isinstance(s, Stop)]


def test_g91_angle_steps_make_the_square_of_linuxcncs_docs(xy):
    got = ends("F100 G1 @.5 ^90\nG91 ^90\n^90\n^90\n^90\nG90 G0 X0 Y0 M2", xy)
    want = [[0, 0.5], [-0.5, 0], [0, -0.5], [0.5, 0], [0, 0.5], [0, 0]]
    assert np.allclose(got, want, atol=1e-12)


def test_g91_radius_and_angle_steps_make_the_spiral_of_linuxcncs_docs(xy):
    got = ends("F100 G1 @.5 ^90\nG91 @.5 ^90\n@.5 ^90\n@.5 ^90", xy)
    assert np.allclose(got, [[0, 0.5], [-1, 0], [0, -1.5], [2, 0]], atol=1e-12)


def test_g90_word_left_out_keeps_the_current_radius_or_angle(xy):
    got = ends("G0 X3 Y4\nG1 F100 ^0\nG1 @10\nG1 ^90", xy)
    assert np.allclose(got, [[3, 4], [5, 0], [10, 0], [0, 10]], atol=1e-12)


def test_polar_is_about_the_work_origin_in_program_units(xy):
    """G55's origin at (10, 0): @2 ^90 is 2 mm above it; in G20 @2 is 2 inches."""
    assert np.allclose(ends("G10 L2 P2 X10\nG55 G1 F10 @2 ^90", xy), [[10, 2]], atol=1e-9)
    assert np.allclose(ends("G20 G1 F10 @2 ^0", xy), [[50.8, 0]], atol=1e-9)


def test_arc_end_point_in_polar(xy):
    segs = [s for s in segments("G0 X5 Y0\nG3 @5 ^90 R5 F100", xy) if not isinstance(s, Stop)]
    assert np.allclose(segs[-1].end, [0, 5], atol=1e-12)
    assert segs[-1].length == pytest.approx(5 * math.pi / 2)


def test_polar_words_through_the_macro_layer(xy):
    params = Parameters()
    text = "#1=2 (radius)\n#<angle>=45\nG1 F100 @[#1*2] ^#<angle>"
    lines = expand(lines_of(text), params)
    segs = [s for s in Interpreter(xy, params).run(lines, expanded=True)
            if not isinstance(s, Stop)]
    assert np.allclose(segs[-1].end, [4 / math.sqrt(2), 4 / math.sqrt(2)], atol=1e-12)


test_refusals_are_one_line = refusal_table("xyz", [
    ("G1 F100 @5", "Must specify angle in polar coordinate if at the origin"),
    ("G1 F100 @5 ^1 X1", "Cannot specify X or Y words with polar coordinate"),
    ("G53 G0 @5 ^1", "Cannot use polar coordinates with G53"),
    ("G91 G1 F100 ^10", "G91 motion with polar coordinates is indeterminate when at the origin"),
    ("G0 X1\nG81 R1 Z-1 @5 ^1", "polar coordinates (@ ^) need G0, G1, G2 or G3"),
    ("G92 X0 @5 ^1", "polar coordinates (@ ^) need G0, G1, G2 or G3"),
    ("G5.2 @1 ^1 F100", "polar coordinates (@ ^) need G0, G1, G2 or G3"),
    ("G80 @1 ^1", "polar coordinates (@ ^) need G0, G1, G2 or G3"),
    ("G1 F100 @ ^1", "word @ has no number"),
    ("G1 F100 @2000000 ^1", "word @2e+06 is beyond the sanity bound of 1e+06 mm"),
], whole=True)


@settings(max_examples=200, deadline=None)
@given(st.floats(-100, 100), st.floats(-100, 100), st.floats(-50, 50), st.floats(-720, 720))
def test_g91_keeps_the_polar_sum_and_g90_gives_the_point(cx, cy, dr, dt):
    """G91: the end's radius is the start's plus @ (a negative radius is the opposite side),
    its angle the start's plus ^; G90 of that radius and angle is the same point."""
    if math.hypot(cx, cy) < 1e-6:
        return
    inc = polar_words(1, "G1", {"@": dr, "^": dt}, (cx, cy), absolute=False)
    end = np.array([cx + inc["X"], cy + inc["Y"]])
    r = math.hypot(cx, cy) + dr
    angle = math.atan2(cy, cx) + math.radians(dt)
    assert np.allclose(end, [r * math.cos(angle), r * math.sin(angle)], atol=1e-9)
    absolute = polar_words(1, "G1", {"@": r, "^": math.degrees(angle)}, (0.0, 1.0), True)
    assert np.allclose([absolute["X"], absolute["Y"]], end, atol=1e-9)
