"""How a program is planned: ``PlanOptions``, the one object that ``planner.plan_program``,
the front (in either process), the CLI and the API take (mm, s).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from ..path.budget import CORNER_TOL


@dataclass(frozen=True)
class PlanOptions:
    """How a program is planned (``cncinterp plan``'s options).

    tolerance        corner tolerance (mm) where the program sets none with G64 P
    smoother         how corners use the tolerance (smooth.SMOOTHERS' names)
    exact            ignore G64 P/Q: no corner is rounded
    feed_override    scale of every feed move's F (1.0 = 100 %; rapids keep their speed)
    block_delete     skip lines that start with '/'
    subroutine_path  folders searched for NAME.ngc after ``program_dir``
    program_dir      the program's own folder (None for stdin or lines)
    processes        1, or 2 to plan in two processes (Linux; the same output)
    text_thread      format the CSV text in a thread of its own where that helps
    poll             called between chunks, in both processes (the CLI raises signals there)
    jerk             plan within the axes' jmax (False: --no-jerk, for comparison)
    corner_tol       how far (mm) an exact corner's blend may cut (path.budget.CORNER_TOL)
    """

    tolerance: float = 0.0
    smoother: str = "adaptive"
    exact: bool = False
    feed_override: float = 1.0
    block_delete: bool = False
    subroutine_path: tuple = ()
    program_dir: str | None = None
    processes: int = 1
    text_thread: bool = True
    poll: object = None
    jerk: bool = True
    corner_tol: float = CORNER_TOL

    def with_choices(self, **choices) -> "PlanOptions":
        """These options with some fields given anew (``plan_program(..., tolerance=0.02)``);
        an unknown name raises TypeError."""
        return replace(self, **choices) if choices else self

    def keywords(self) -> dict:
        """The fields by name (``plan_program(lines, machine, stream, **keywords)``)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
