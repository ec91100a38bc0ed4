"""The simulator against physics: circles (Table 3.1's magnitude), group delay, friction,
saturation, and streaming."""

import io
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from cncinterp.machine.config import preset
from cncinterp.servo.contour import contour_errors
from cncinterp.servo.controllers import CONTROLLERS, get_controller
from cncinterp.output import ErrorsWriter
from cncinterp.servo.plant import plant_from_dict
from cncinterp.pipeline.planner import plan_program
from cncinterp.servo import Simulator, path_frame

from .conftest import SAMPLES, lines_of
from .servo import JX, KT, T, WC, linear_plant, simulate, table_3_1

R_MM = 3.175                    # samples/thesis_circle.nc: 100 mm/s, omega = wc / 4
OMEGA = 100.0 / R_MM


def _planned(text, name="table3.2"):
    chunks = []
    plan_program(lines_of(text), preset(name), None, sink=chunks.append)
    return np.concatenate(chunks)[:, :2]


@pytest.fixture(scope="module")
def circle():
    return _planned((SAMPLES / "thesis_circle.nc").read_text())


def _steady(rows, t0=0.15, t1=0.35):
    t = rows["t"]
    return rows["e_contour"][(t > t0) & (t < t1)]


@pytest.mark.parametrize("name, kind", [("csc-sf", "sf"), ("csc-pd", "pd"),
                                        ("csc-pid", "pid")])
def test_circle_radius_error_is_r_times_magnitude_minus_one(circle, name, kind):
    rows, _ = simulate(linear_plant(), name, circle)
    num, den = table_3_1(kind)
    _, h = signal.freqs(num, den, worN=[OMEGA])
    want = -R_MM * 1e-3 * (abs(h[0]) - 1.0)    # + left of travel = inside this CCW circle
    steady = _steady(rows)
    assert np.mean(steady) == pytest.approx(want, rel=0.03)
    assert np.ptp(steady) < 0.02 * abs(want)   # steady indeed


@pytest.mark.parametrize("name", ["tff-csc-pd", "tff-csc-pid", "zpetc-csc-sf"])
def test_feedforward_removes_the_circle_radius_error(circle, name):
    rows, _ = simulate(linear_plant(), name, circle)
    sf, _ = simulate(linear_plant(), "csc-sf", circle)
    assert np.max(np.abs(_steady(rows))) < 1e-3 * np.mean(_steady(sf))


def test_lccc_removes_the_steady_circle_error_that_ccc_cannot(circle):
    """The thesis (3.4.2): cross-coupling's integral in the normal direction removes SF's
    radius error. With the contour measured to the osculating circle it does; Koren's linear
    estimate n.E, with SF's 16 ms lag spanning half a radian of this circle, does not."""
    sf = np.mean(_steady(simulate(linear_plant(), "csc-sf", circle)[0]))
    lccc = _steady(simulate(linear_plant(), "lccc-sf", circle)[0])
    ccc = _steady(simulate(linear_plant(), "ccc-sf", circle)[0])
    assert np.max(np.abs(lccc)) < 0.01 * sf
    assert np.max(np.abs(ccc)) > sf


def test_state_feedback_low_frequency_group_delay_is_two_over_wc():
    v = 0.01                                    # m/s along x, far below the bandwidth
    n = 20000
    ref = np.column_stack([1.0 + 1e3 * v * T * np.arange(n), np.full(n, 2.0)])
    rows, _ = simulate(linear_plant(), "csc-sf", ref)
    lag = rows["e_tangential"][(rows["t"] > 0.5) & (rows["t"] < 0.75)]
    assert np.mean(lag) / v == pytest.approx(2.0 / WC, rel=0.01)
    for name in ("csc-pd", "csc-pid"):          # Table 3.1: zero delay for PD and PID
        rows, _ = simulate(linear_plant(), name, ref)
        lag = rows["e_tangential"][(rows["t"] > 0.5) & (rows["t"] < 0.75)]
        assert abs(np.mean(lag)) / v < 0.01 * 2.0 / WC


@pytest.mark.parametrize("name, rejects", [("csc-sf", False), ("csc-pd", False),
                                           ("csc-pid", True), ("tff-csc-pid", True)])
def test_only_pid_returns_to_zero_static_error_under_coulomb_friction(name, rejects):
    tc = 0.02                                   # N m
    plant = linear_plant(coulomb=tc)
    ref = _planned("G1 X1 Y0.5 F1200\nM2\n")
    rows, _ = simulate(plant, name, ref, settle=0.6)
    final = np.abs(rows["e"][-1])
    band = tc * 1.01e-3 / (WC**2 * JX)           # m: friction / Kp, the SF and PD dead band
    if rejects:
        assert np.all(final < 0.02 * band)
    else:
        assert final[0] > 0.3 * band and final[0] < 1.05 * band


def test_current_limit_clips_and_flags():
    plant = plant_from_dict({"x": {"encoder_counts": 0}, "y": {"encoder_counts": 0}}, T)
    n = 5000
    ref = np.column_stack([np.where(np.arange(n) > 10, 1.0, 0.0), np.zeros(n)])  # 1 mm step
    rows, summary = simulate(plant, "csc-pd", ref)
    cur, sat = rows["current"], rows["sat"]
    assert summary["peak_current_a"]["x"] == pytest.approx(5.0)
    flagged = (sat & 1) > 0
    assert flagged.any() and np.allclose(np.abs(cur[flagged, 0]), 5.0)
    assert np.all(np.abs(cur[~flagged, 0]) <= 5.0)
    assert summary["saturated_samples"] == int(np.count_nonzero(sat))
    assert summary["saturated_samples_per_axis"]["y"] == 0


def test_voltage_limit_with_back_emf_holds():
    plant = plant_from_dict({"x": {"u_max": 30.0, "i_max": 20.0, "encoder_counts": 0},
                             "y": {"encoder_counts": 0}}, T)
    ref = _planned("G1 X20 F12000\nM2\n")       # 200 mm/s: 92 V of back-EMF wanted
    sim = Simulator(plant, get_controller("tff-csc-pid"), ErrorsWriter(None, T), settle=0.1)
    sim.push(ref)
    summary = sim.finish()
    assert summary["peak_voltage_v"]["x"] <= 30.0 * (1 + 1e-12)
    assert summary["saturated_samples_per_axis"]["x"] > 0
    # the table cannot reach 200 mm/s on 30 V: it lags far behind
    assert summary["max_axis_error_mm"]["x"] > 1.0


def test_streaming_in_any_chunks_gives_the_same_rows(circle):
    plant = plant_from_dict({}, T)             # quantised encoder, filter, limits: the default
    outs = []
    for size in (len(circle), 997, 40000):
        buf = io.BytesIO()
        sim = Simulator(plant, get_controller("zpetc-csc-pid"), ErrorsWriter(buf, T))
        for i in range(0, len(circle), size):
            sim.push(circle[i:i + size])
        sim.finish()
        outs.append(buf.getvalue())
    assert outs[0] == outs[1] == outs[2]


def test_settling_rows_follow_the_reference_end(circle):
    rows, summary = simulate(linear_plant(), "csc-sf", circle, settle=0.1)
    assert summary["samples"] == len(circle) + round(0.1 / T)
    assert np.all(rows["ref"][len(circle):] == rows["ref"][len(circle) - 1])
    assert np.max(np.abs(rows["e"][-1])) < 1e-7   # at rest on the end point again


def test_currents_follow_the_plant_inverse_under_feedforward(circle):
    rows, _ = simulate(linear_plant(), "tff-csc-pid", circle)
    ref = rows["ref"]
    acc = (ref[2:] - 2 * ref[1:-1] + ref[:-2]) / T**2
    want = acc[:, 0] * JX / (KT * 1.01e-3)
    got = rows["current"][1:-1, 0]
    mid = slice(len(want) // 3, 2 * len(want) // 3)
    np.testing.assert_allclose(got[mid], want[mid], atol=2e-3 * np.max(np.abs(want)))


EXAMPLES = int(os.environ.get("CNCINTERP_EXAMPLES", "25"))
_point = st.tuples(st.floats(-3, 3), st.floats(-3, 3))


@settings(max_examples=EXAMPLES, deadline=None)
@given(name=st.sampled_from(sorted(CONTROLLERS)),
       vertices=st.lists(_point, min_size=1, max_size=4),
       feed=st.floats(600, 12000),
       coulomb=st.sampled_from([0.0, 0.01, 0.1]),
       viscous=st.sampled_from([0.0, 1e-3]),
       counts=st.sampled_from([0, 1000, 4000]),
       i_max=st.floats(1.0, 6.0), u_max=st.floats(20.0, 110.0),
       wf=st.sampled_from([0.0, 500.0, 1000.0]))
def test_any_controller_on_any_table_keeps_the_physics(name, vertices, feed, coulomb, viscous,
                                                       counts, i_max, u_max, wf):
    axis = {"coulomb": coulomb, "viscous": viscous, "encoder_counts": counts,
            "i_max": i_max, "u_max": u_max}
    plant = plant_from_dict({"derivative_filter": wf, "x": axis, "y": dict(axis)}, T)
    program = "".join(f"G1 X{x:.4f} Y{y:.4f} F{feed:.1f}\n" for x, y in vertices) + "M2\n"
    ref = _planned(program)
    rows, summary = simulate(plant, name, ref, settle=0.02)
    cur, volt, sat = rows["current"], rows["voltage"], rows["sat"]
    for col in ("pos", "e", "e_contour", "e_tangential", "current", "voltage"):
        assert np.all(np.isfinite(rows[col]))
    assert np.all(np.abs(cur) <= i_max * (1 + 1e-12))
    assert np.all(np.abs(volt) <= u_max * (1 + 1e-9))
    for a in range(2):
        flagged = (sat & (1 << a)) > 0
        at_limit = (np.abs(cur[:, a]) >= i_max * (1 - 1e-12)) | \
            (np.abs(volt[:, a]) >= u_max * (1 - 1e-9))
        assert np.all(at_limit[flagged])
    np.testing.assert_array_equal(rows["e"], rows["ref"] - rows["pos"])
    # the tick's own reference point lies on the path: the contour error is no larger
    assert np.all(np.abs(rows["e_contour"]) <= np.hypot(*rows["e"].T) * (1 + 1e-9) + 1e-15)
    assert summary["samples"] == len(ref) + round(0.02 / T)


def test_buffer_is_bounded_by_the_look_ahead_not_the_program():
    from cncinterp.servo import BLOCK
    sim = Simulator(linear_plant(), get_controller("zpetc-csc-pid"), ErrorsWriter(None, T))
    chunk = 5000
    peak = 0
    for i in range(60):                           # 300k ticks, 12 s at 25 kHz
        s = np.arange(i * chunk, (i + 1) * chunk) * 4e-3      # mm, 100 mm/s along a line
        sim.push(np.column_stack([s, 0.5 * s]))
        peak = max(peak, len(sim.buf))
    bound = sim.history + sim.ahead + 2 * BLOCK + chunk
    assert peak <= bound < 60 * chunk / 3


@pytest.fixture(scope="module")
def corners():
    return _planned((SAMPLES / "thesis_corners.nc").read_text())


def test_lccc_keeps_the_last_osculating_circle_after_the_reference_stops(circle):
    """Issue 8.15: the reference's last ticks on the circle move in Y only (X's step is below
    the resolution), so their curvature reads 0; the circle of the ticks before is kept."""
    rows, summary = simulate(plant_from_dict({}, T), "lccc-sf", circle, settle=0.08)
    after = np.abs(rows["e_contour"][len(circle):])
    assert summary["max_contour_error_mm"] < 0.065            # 95.7 um with a straight line
    assert np.max(after) < 0.065e-3


def test_path_frame_holds_the_curvature_where_the_resolution_hides_it(circle):
    ref = np.vstack([circle[:1], circle, circle[-1:]]) * 1e-3
    _, kappa = path_frame(ref, T, np.array([1.0, 0.0]), 0.0, 1e-13)
    assert np.all(np.abs(kappa[len(circle) // 10:] * R_MM * 1e-3 - 1.0) < 0.03)
    _, bare = path_frame(ref, T, np.array([1.0, 0.0]), 0.0, 0.0)
    assert bare[-1] == 0.0                    # the last moving tick alone says: straight


def test_contour_error_after_a_closed_contour_includes_its_start(corners):
    """Issue 8.17: settling at the end point of the square, the table is measured against
    the first side too (with 1000-count encoders, 3.1 um at t = 0.5024 s where the end point
    is 7.4 um away)."""
    rows, _ = simulate(plant_from_dict({}, T), "tff-csc-pid", corners, settle=0.08)
    n = len(corners)
    pos = rows["pos"][n - 1000:]
    whole = contour_errors(pos, corners * 1e-3)
    np.testing.assert_allclose(np.abs(rows["e_contour"][n - 1000:]), np.abs(whole),
                               rtol=1e-9, atol=1e-15)
    to_end = np.hypot(*(pos - corners[-1] * 1e-3).T)
    assert np.count_nonzero(np.abs(whole) < 0.5 * to_end) > 100   # the start side is nearer


@pytest.mark.parametrize("name, ticks", [("tff-csc-pid", None), ("lccc-sf", 2500),
                                         ("tc-pid", 2500), ("ccc-sf", 2500)])
def test_the_python_phase_writes_the_compiled_bytes(circle, monkeypatch, name, ticks):
    """The simulation's kernels as Python (the contour search stays compiled), as a
    command does while numba's cache is cold, give the compiled run's errors CSV: one
    controller of each frame, with Coulomb friction (sticking) and the current limit, the
    whole circle (its end searched against its start) or its first ticks."""
    from cncinterp import jit

    plant = plant_from_dict({"x": {"coulomb": 0.02}, "y": {"coulomb": 0.02}}, T)
    outs = []
    monkeypatch.setattr(jit._State, "pinned", True)
    for compiled in (True, False):
        monkeypatch.setattr(jit._State, "compiled", compiled)
        buf = io.BytesIO()
        sim = Simulator(plant, get_controller(name), ErrorsWriter(buf, T))
        sim.push(circle[:ticks])
        summary = sim.finish()
        outs.append(buf.getvalue())
    assert summary["saturated_samples"] > 0
    assert outs[0] == outs[1]
