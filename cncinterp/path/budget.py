"""The tolerance budget: how the distance the planned path may keep from the programmed one
(mm) is shared among the stages that take some of it, for one machine and one tolerance.

    budget = ToleranceBudget.of(machine, tolerance=0.02)
    budget.tolerance          # the band's half-width where the program sets none (mm)
    budget.margin             # what a blend leaves of its tolerance for the stages after it
    budget.band_reserve       # what the band stage leaves of a vertex's tolerance

One object, built once per plan (pipeline/front.py) and handed to the band (band.fit_band),
the corner smoothers (smooth.SMOOTHERS) and the nominal interpolator (the exact corners'
blends, the chords and the servo samples' sag: timing/caps.py), so that every share is
read from one place. Each share bounds one distance, and the figure that chose it is named
beside it (docs/constants.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import portable_math as pm

#: Largest distance (mm) from the programmed path allowed for a chord between knots (no
#: figure recorded, ecd7a89).
CHORD_TOL = 5e-5
#: Largest distance (mm) from a programmed corner that the exact-mode corner blend may take;
#: with CORNER_SAG the samples stay within 1 um of the corner.
CORNER_TOL = 5e-4
#: Largest sag (mm) of the chord a servo period spans on a curve (path speed is capped to
#: it): 0.8 um, so that a curve's samples next to a corner stay within 1 um (cf29d9a).
SERVO_SAG = 8e-4
#: The same for the samples on an exact-mode corner's blend (which itself takes CORNER_TOL):
#: CORNER_TOL + CORNER_SAG stays under 1 um (c680884).
CORNER_SAG = 4e-4
#: What the output's rounding may add (mm): 10 nm, 100 times the CSV's resolution.
ROUNDING = 1e-5
#: What the blends leave of the tolerance (mm) at least: the servo samples on a curve may sag
#: from it by up to SERVO_SAG, plus the rounding. ``ToleranceBudget.of`` adds what the
#: written positions' chords take on the machine.
TOLERANCE_MARGIN = SERVO_SAG + ROUNDING
#: Share of the tolerance a vertex may move without G64 Q; the rest rounds its corners (0.6
#: -> 0.8 -> 0.85 with other changes took hsm_pocket at 0.8 mm from 20.10 to 19.20 s,
#: 1d9bbf7 and 00c9803).
MERGE_SHARE = 0.85


@dataclass(frozen=True)
class ToleranceBudget:
    """The shares of one plan (mm): ``tolerance``, the default half-width of the band (0:
    exact, the program's G64 P overrides it per segment); ``corner``, what an exact corner's
    blend takes; ``chord`` a chord between knots; ``servo_sag`` and ``corner_sag`` the sag of
    a servo period's chord on a curve and on an exact corner's blend; ``margin``, what a
    blend leaves of its tolerance (``TOLERANCE_MARGIN`` plus |amax| T^2 / 8 on the machine);
    ``merge_share``, the band stage's share of a vertex's tolerance."""

    tolerance: float = 0.0
    corner: float = CORNER_TOL
    chord: float = CHORD_TOL
    servo_sag: float = SERVO_SAG
    corner_sag: float = CORNER_SAG
    margin: float = TOLERANCE_MARGIN
    merge_share: float = MERGE_SHARE

    @classmethod
    def of(cls, machine=None, tolerance: float = 0.0,
           corner: float = CORNER_TOL) -> "ToleranceBudget":
        """The budget on ``machine`` (None: no machine's chords, ``TOLERANCE_MARGIN``) for
        the default ``tolerance`` and the exact corners' ``corner`` (mm). A motion whose
        acceleration is at most A leaves the chord between two positions written T apart
        by at most A T^2 / 8, so the polyline of the written positions stays in the band
        too (A: the norm of the axis limits)."""
        margin = TOLERANCE_MARGIN
        if machine is not None:
            period = machine.servo_period
            margin += pm.norm(machine.amax) * (period * period) / 8.0
        return cls(tolerance=float(tolerance), corner=corner, margin=margin)

    @property
    def band_reserve(self) -> float:
        """What the band stage leaves of a vertex's tolerance (mm) however large G64 Q is: a
        corner too sharp to blend in what is left is passed exact, within ``corner``, and a
        blend leaves ``TOLERANCE_MARGIN``."""
        return self.corner + TOLERANCE_MARGIN


def as_budget(budget) -> ToleranceBudget:
    """``budget`` as it is, or a tolerance (mm) as the budget of no machine with that
    tolerance (a smoother or the band called on its own, as tests and benchmarks do)."""
    return budget if isinstance(budget, ToleranceBudget) else ToleranceBudget(
        tolerance=float(budget))
