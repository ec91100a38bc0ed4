"""Each controller against its closed-loop transfer function (Table 3.1), and ZPETC."""

import numpy as np
import pytest
from scipy import signal

from cncinterp.servo.controllers import CONTROLLERS, get_controller
from cncinterp.servo.feedforwards import zpetc_design
from cncinterp.servo.regulators import PD, PID, SF, closed_loop
from cncinterp.servo.plant import AxisPlant

from .servo import T, WC, continuous_response, linear_plant, run_frame, table_3_1

N = 6000                       # 0.24 s: the loops settle in about 10 / wc = 0.08 s
t = np.arange(N) * T
AMP = 1e-5                     # m: small inputs
INPUTS = {
    "step": np.where(t > 0.01, AMP, 0.0),
    "ramp": np.where(t > 0.01, (t - 0.01) * 2e-3, 0.0),
    "sinusoid": AMP * np.sin(np.pi * 15.0 * t) ** 2,     # 15 Hz, starting at rest
}
#: Controller -> (T(s) along the path or axis, T(s) across it) by Table 3.1.
ALONG_ACROSS = {
    "csc-sf": ("sf", "sf"), "csc-pd": ("pd", "pd"), "csc-pid": ("pid", "pid"),
    "tc-pd": ("pd", "pd"), "tc-pid": ("pid", "pid"),
    "ccc-sf": ("sf", "ccc"), "lccc-sf": ("sf", "ccc"),
}


def _tf(kind):
    if kind == "ccc":      # SF axis loops + the contour PID (2 wc^2, wc, wc^3) across the path
        return [WC, 3 * WC**2, WC**3], np.poly([-WC] * 3)
    return table_3_1(kind)


def test_unknown_controller_lists_the_valid_ones():
    with pytest.raises(KeyError) as exc:
        get_controller("csc-lqr")
    for name in CONTROLLERS:
        assert name in exc.value.args[0]


@pytest.mark.parametrize("name", sorted(ALONG_ACROSS))
@pytest.mark.parametrize("kind", sorted(INPUTS))
def test_loop_follows_its_transfer_function(name, kind):
    """A straight path at 30 degrees: the motion along it responds with the along-path T(s),
    a small motion across it with the across-path T(s)."""
    d = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    n = np.array([-d[1], d[0]])
    u = INPUTS[kind]
    along_tf, across_tf = (_tf(k) for k in ALONG_ACROSS[name])
    plant = linear_plant()
    for direction, tf in ((d, along_tf), (n, across_tf)):
        cmd = 0.01 + u[:, None] * direction
        pos = run_frame(plant, name, cmd, d)
        got = (pos - 0.01) @ direction
        want = continuous_response(tf, t, u)
        scale = np.max(np.abs(u))
        # sampling and the one-period computation delay cost about wc T = 0.5 %
        assert np.max(np.abs(got - want)) < 0.015 * scale, (direction, kind)
        off = (pos - 0.01) @ np.array([-direction[1], direction[0]])
        assert np.max(np.abs(off)) < 1e-6 * scale        # rounding only


@pytest.mark.parametrize("regulator, name", [(SF, "csc-sf"), (PD, "csc-pd"), (PID, "csc-pid")])
@pytest.mark.parametrize("wf", [0.0, 1000.0])
def test_simulated_loop_equals_the_discrete_linear_model(regulator, name, wf):
    """The compiled loop is exactly the state-space closed loop that ZPETC inverts."""
    plant = linear_plant(derivative_filter=wf)
    u = INPUTS["sinusoid"] + INPUTS["step"]
    pos = run_frame(plant, name, np.column_stack([u, np.zeros(N)]), [1.0, 0.0])
    reg = regulator(WC, T, wf)
    A, B, C, D = closed_loop(plant.axes[0], reg, T)
    _, y, _ = signal.dlsim((A, B, C, D, T), u)
    np.testing.assert_allclose(pos[:, 0], y[:, 0], atol=1e-12 * AMP)


@pytest.mark.parametrize("regulator", [SF, PD, PID])
@pytest.mark.parametrize("wf", [0.0, 1000.0])
def test_zpetc_has_zero_phase_and_unit_dc_gain(regulator, wf):
    axis = AxisPlant(viscous=1e-4)
    reg = regulator(WC, T, wf)
    f = zpetc_design(axis, reg, T)
    A, B, C, D = closed_loop(axis, reg, T)
    num, den = signal.ss2tf(A, B, C, D)
    w = np.array([1e-3, 0.1, 0.5, 1.0, 2.0]) * WC * T        # rad/sample
    _, loop = signal.freqz(num[0], den, worN=w)
    _, pre = signal.freqz(f.numerator, f.denominator, worN=w)
    z = np.exp(1j * w)
    advance = sum(c * z**(f.delay + j) for j, c in enumerate(f.advance))
    total = loop * pre * advance
    np.testing.assert_allclose(np.angle(total), 0.0, atol=1e-6)
    assert abs(total[0]) == pytest.approx(1.0, abs=1e-6)
    # the sampling zero near -1 is not inverted: the prefilter's poles are all stable
    assert np.all(np.abs(np.roots(f.denominator)) < 1.0)


@pytest.mark.parametrize("name", ["tff-csc-pd", "tff-csc-pid", "tff-tc-pid", "zpetc-csc-sf",
                                  "zpetc-csc-pd", "zpetc-csc-pid"])
@pytest.mark.parametrize("kind", sorted(INPUTS))
def test_feedforward_makes_the_loop_unity(name, kind):
    """With feedforward the closed loop is 1: the table follows step, ramp and sinusoid
    (after the step's own sample, and before the end, where these references stop dead),
    while feedback alone lags by its T(s)."""
    from .servo import simulate
    plant = linear_plant(viscous=2e-4)
    u = INPUTS[kind]
    ref = np.column_stack([u, 0.5 * u]) * 1e3 + 1.0          # mm, along a sloping line
    rows, _ = simulate(plant, name, ref)
    fb, _ = simulate(plant, name.split("-", 1)[1], ref)
    inner = (t > 0.01 + 5 * T) & (t < t[-1] - 5 * T)
    err = np.max(np.abs(rows["e"][:N][inner]))
    # what remains is the feedforward's sampling of an acceleration step (the sinusoid's
    # start): 1.3e-4 of the amplitude for TFF, decaying at the loop's own rate
    assert err < 3e-4 * np.max(np.abs(u))
    assert err < 1e-2 * np.max(np.abs(fb["e"][:N][inner]))
