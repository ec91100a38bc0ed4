"""The controllers of thesis chapter 3, by name: each is a frame, one regulator per channel and
a feedforward.

    ctrl = CONTROLLERS["tff-csc-pid"]
    ctrl.frame, ctrl.build(plant), ctrl.build_feedforward(plant, regulators)

A new controller from existing parts is one more entry in ``_CONTROLLERS``; a controller of
a new kind adds its part in one module (a frame in frames.py, a regulator in regulators.py,
a feedforward in feedforwards.py) and its entry here.

TC+PD and TC+PID use the named regulator in both directions: that is what makes the thesis's
TC+PD worse than CSC+PD on the circle (a PD across the path has a steady error under the
constant centripetal acceleration) and its TC+PID as good as LCCC+SF. LCCC follows the
variable-gain cross-coupling of Koren and Lo, "Variable-gain cross-coupling controller for
contouring", CIRP Annals 40(1):371-374, 1991; the thesis's ref. [62] (Rahaman et al.) does
not say more than that LCCC needs no radius of curvature.
"""

from __future__ import annotations

from dataclasses import dataclass

from .feedforwards import NoFeedforward, TorqueFeedforward, ZpetcPrefilter
from .frames import AXES, CROSS_COUPLED, CROSS_COUPLED_CIRCLE, TANGENT_NORMAL
from .regulators import PD, PID, SF, contour_pid


@dataclass(frozen=True)
class Controller:
    """A named controller: frame (frames.py), one regulator builder per channel
    (regulators.py), feedforward class (feedforwards.py)."""

    name: str
    frame: int
    regulators: tuple
    feedforward: type
    description: str

    def build(self, plant):
        """The regulators for ``plant`` (its bandwidth, period and derivative filter)."""
        return [r(plant.bandwidth, plant.period, plant.derivative_filter)
                for r in self.regulators]

    def build_feedforward(self, plant, regulators):
        """The feedforward for ``plant`` and the built ``regulators``."""
        return self.feedforward(plant, regulators)


NONE, TFF, ZPETC = NoFeedforward, TorqueFeedforward, ZpetcPrefilter
_CONTROLLERS = [
    Controller("csc-sf", AXES, (SF, SF), NONE, "axis state feedback"),
    Controller("csc-pd", AXES, (PD, PD), NONE, "axis PD"),
    Controller("csc-pid", AXES, (PID, PID), NONE, "axis PID"),
    Controller("ccc-sf", CROSS_COUPLED, (SF, SF, contour_pid), NONE,
               "axis SF + Koren's cross-coupled contour PID (linear contour)"),
    Controller("lccc-sf", CROSS_COUPLED_CIRCLE, (SF, SF, contour_pid), NONE,
               "axis SF + cross-coupled contour PID on the osculating circle"),
    Controller("tc-pd", TANGENT_NORMAL, (PD, PD), NONE,
               "PD along and across the path"),
    Controller("tc-pid", TANGENT_NORMAL, (PID, PID), NONE,
               "PID along and across the path"),
    Controller("tff-csc-pd", AXES, (PD, PD), TFF, "torque feedforward + axis PD"),
    Controller("tff-csc-pid", AXES, (PID, PID), TFF, "torque feedforward + axis PID"),
    Controller("tff-tc-pid", TANGENT_NORMAL, (PID, PID), TFF,
               "torque feedforward + PID along and across the path"),
    Controller("zpetc-csc-sf", AXES, (SF, SF), ZPETC, "ZPETC prefilter + axis SF"),
    Controller("zpetc-csc-pd", AXES, (PD, PD), ZPETC, "ZPETC prefilter + axis PD"),
    Controller("zpetc-csc-pid", AXES, (PID, PID), ZPETC, "ZPETC prefilter + axis PID"),
]
CONTROLLERS = {c.name: c for c in _CONTROLLERS}


def get_controller(name: str) -> Controller:
    """The controller called ``name``; an unknown name raises KeyError listing the valid
    ones."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; choose one of "
                       f"{', '.join(CONTROLLERS)}") from None
