"""The Python API: G-code in, numpy arrays out (mm, s), for scripts and notebooks.

    import cncinterp
    r = cncinterp.plan("samples/corner.nc")            # the default preset's machine
    r.t, r.position[:, 0], r.velocity[:, 1]            # s, mm, mm/s
    r.summary["cycle_time_s"]                          # the CLI's --summary figures
    for block in cncinterp.plan_blocks("long.nc"):     # bounded memory, block by block
        ...
    s = cncinterp.simulate(r, controller="tff-csc-pid")   # errors (mm), currents (A)

``plan`` gives the numbers of ``cncinterp plan``'s CSV exactly (the same doubles its text
parses to), ``simulate`` those of ``cncinterp simulate``'s errors CSV before their rounding to
its decimals. The CLI runs on the same steps (runner.py: ``load_machine``, ``PlanOptions``,
``run_plan``, ``controller_and_plant``, ``simulation_summary``).

Errors: a program line that cannot be run raises ``GCodeError`` (``line``, 1-based, and
``message``), a machine file that cannot be used ``MachineError`` (``key``, e.g.
"axes.x.vmax", and ``message``); both are ValueErrors.
"""

from __future__ import annotations

import dataclasses
import io
import os
from dataclasses import dataclass

import numpy as np

from .machine.config import Machine
from .pipeline.runner import (PlanOptions, controller_and_plant, load_machine,
                              simulation_summary)

#: Reference rows a ``Trajectory`` is simulated in at a time (``simulate``).
SIMULATE_CHUNK = 65536


# -- results -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrajectoryBlock:
    """Consecutive servo ticks of a planned trajectory, the rows of the trajectory CSV.

    t             (m,) s, tick j at j * servo_period
    position      (m, n) mm, one column per axis of ``axes``
    increment     (m, n) mm, position minus the previous tick's (0 before the first tick)
    velocity      (m, n) mm/s, increment / servo_period (to 1e-6 mm/s, as the CSV)
    acceleration  (m, n) mm/s^2, increment's difference / servo_period^2 (to 1e-3)
    line          (m,) int, the program line each tick comes from
    axes          the axis names, e.g. ("x", "y", "z")
    """

    t: np.ndarray
    position: np.ndarray
    increment: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    line: np.ndarray
    axes: tuple

    def column(self, name: str) -> np.ndarray:
        """A column by its CSV name: "t", "x", "dx", "vx", "ax", "line" and so on."""
        if name in ("t", "line"):
            return getattr(self, name)
        fields = {"": self.position, "d": self.increment, "v": self.velocity,
                  "a": self.acceleration}
        for prefix, values in fields.items():
            if name[len(prefix):] in self.axes and name.startswith(prefix):
                return values[:, self.axes.index(name[len(prefix):])]
        raise KeyError(f"no column {name!r}")

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Trajectory(TrajectoryBlock):
    """A whole planned trajectory (``plan``): the fields of TrajectoryBlock over every tick,
    the ``machine`` it was planned for and the ``summary`` dict (``cncinterp plan
    --summary``'s figures: cycle_time_s, path_length_mm, max_velocity_mm_s, ...)."""

    machine: Machine = dataclasses.field(repr=False)
    summary: dict = dataclasses.field(repr=False)


@dataclass(frozen=True)
class SimulationBlock:
    """Consecutive servo ticks of a simulation, the rows of the errors CSV (X and Y).

    t                 (m,) s
    reference         (m, 2) mm, the planned position
    position          (m, 2) mm, the table's position
    error             (m, 2) mm, reference - position per axis
    contour_error     (m,) mm, signed distance to the reference path
    tangential_error  (m,) mm, error along the path's tangent (+ when the table lags)
    current           (m, 2) A, motor currents
    voltage           (m, 2) V, amplifier voltages
    saturation        (m,) int, bit 0 X, bit 1 Y at a current or voltage limit
    """

    t: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    error: np.ndarray
    contour_error: np.ndarray
    tangential_error: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    saturation: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Simulation(SimulationBlock):
    """A whole simulation (``simulate``): SimulationBlock's fields over every tick, the
    settling after the reference included, and the ``summary`` dict (``cncinterp simulate
    --summary``'s figures: max_contour_error_mm, peak_current_a, ..., and "plan" for a
    G-code input)."""

    summary: dict = dataclasses.field(repr=False)


def _joined(cls, blocks, **extra):
    """One ``cls`` of the ``blocks``' arrays end to end, with the fields ``extra``."""
    names = [f.name for f in dataclasses.fields(cls) if f.name not in extra]
    arrays = {n: np.concatenate([getattr(b, n) for b in blocks])
              for n in names if n != "axes"}
    if "axes" in names:
        arrays["axes"] = blocks[0].axes
    return cls(**arrays, **extra)


class _Rows:
    """TrajectoryWriter's row sink (output.parquet.ParquetSink's protocol: ``start``,
    ``write_rows``): keeps each chunk's fixed-point rows until ``take`` makes a block."""

    def __init__(self, axes):
        self.axes = tuple(axes)
        self.pending = []
        self.scale = None

    def start(self, columns, metadata: str):
        """Nothing to write: the columns are TrajectoryWriter's, in TrajectoryBlock's order."""

    def write_rows(self, vals, decimals):
        self.pending.append(vals)
        self.scale = 10.0 ** decimals.astype(float)

    def take(self) -> TrajectoryBlock | None:
        """The rows since the last ``take`` as a block (None if there are none)."""
        if not self.pending:
            return None
        vals = np.concatenate(self.pending) if len(self.pending) > 1 else self.pending[0]
        self.pending = []
        values = vals[:, :-1] / self.scale[:-1]      # the CSV text's doubles, exactly
        n = len(self.axes)
        return TrajectoryBlock(values[:, 0], *(values[:, 1 + k * n:1 + (k + 1) * n]
                                               for k in range(4)),
                               vals[:, -1].copy(), self.axes)


# -- programs ----------------------------------------------------------------------------------

def _program_lines(program, text):
    """((number, text) lines, the open file or None, the program's folder or None) of a
    ``program`` path or iterable of lines, or of the G-code string ``text``."""
    from .program.interpreter import read_lines

    if (program is None) == (text is None):
        raise TypeError("give a program (a path or an iterable of lines) or text=, one of them")
    if text is not None:
        return read_lines(io.BytesIO(text.encode("utf-8", "surrogateescape")), "<text>"), \
            None, None
    if isinstance(program, (str, os.PathLike)):
        f = open(program, "rb")             # noqa: SIM115 (PlanBlocks.close closes it)
        return read_lines(f, str(program)), f, os.path.dirname(os.path.abspath(program))
    return ((n, str(s).rstrip("\r\n")) for n, s in enumerate(program, start=1)), None, None


class PlanBlocks:
    """The iterator ``plan_blocks`` returns: TrajectoryBlock after TrajectoryBlock, then
    ``summary`` (the summary dict; None before the end). Memory holds one chunk of ticks
    (some thousands) and the planner's look-ahead, however long the program. ``close()``
    (or leaving a ``with`` block) stops the plan early."""

    def __init__(self, chunks, rows, file, machine):
        self._chunks, self._rows, self._file = chunks, rows, file
        self.machine = machine
        self.summary = None

    def __iter__(self):
        return self

    def __next__(self) -> TrajectoryBlock:
        try:
            while True:
                try:
                    next(self._chunks)
                except StopIteration as done:
                    self.summary = done.value
                    raise
                block = self._rows.take()
                if block is not None:
                    return block
        except BaseException:              # the end, an error or an interrupt
            self.close()
            raise

    def close(self):
        """Stop the plan (if it runs) and close the program file."""
        self._chunks.close()
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def plan_blocks(program=None, machine=None, *, preset: str | None = None,
                text: str | None = None, tolerance: float = 0.0, smoother: str = "adaptive",
                exact: bool = False, feed_override: float = 1.0, block_delete: bool = False,
                subroutine_path=(), processes: int = 1, jerk: bool = True) -> PlanBlocks:
    """Plan a program block by block: ``plan``'s arguments; returns a ``PlanBlocks``
    iterator of TrajectoryBlock, whose ``summary`` is set once the last block is out."""
    from .pipeline.planner import plan_chunks

    m = load_machine(machine, preset)
    lines, file, folder = _program_lines(program, text)
    options = PlanOptions(tolerance, smoother, exact, feed_override, block_delete,
                          tuple(subroutine_path), folder, processes, jerk=jerk)
    rows = _Rows(m.axes)
    return PlanBlocks(plan_chunks(lines, m, rows, options), rows, file, m)


def plan(program=None, machine=None, *, preset: str | None = None, text: str | None = None,
         tolerance: float = 0.0, smoother: str = "adaptive", exact: bool = False,
         feed_override: float = 1.0, block_delete: bool = False, subroutine_path=(),
         processes: int = 1, jerk: bool = True) -> Trajectory:
    """Plan a G-code program into servo-rate positions, as ``cncinterp plan`` does.

    program    the path of a G-code file, or an iterable of its lines (str)
    machine    a Machine or the path of a machine TOML file (default: ``preset``)
    preset     a built-in machine's name (default config.DEFAULT_PRESET)
    text       the G-code as one string, in place of ``program``
    tolerance  corner tolerance (mm) where the program sets none with G64 P
    the rest   as PlanOptions: smoother, exact, feed_override (1.0 = 100 %), block_delete,
               subroutine_path (folders), processes (1 or 2), jerk (False: without the
               axes' jmax)

    Returns a Trajectory: t (s), position, increment (mm), velocity (mm/s), acceleration
    (mm/s^2) per axis, line, the machine and the summary. Raises GCodeError (with ``line``)
    for the program, MachineError (with ``key``) for the machine, OSError for a file."""
    with plan_blocks(program, machine, preset=preset, text=text, tolerance=tolerance,
                     smoother=smoother, exact=exact, feed_override=feed_override,
                     block_delete=block_delete, subroutine_path=subroutine_path,
                     processes=processes, jerk=jerk) as blocks:
        parts = list(blocks)
    return _joined(Trajectory, parts, machine=blocks.machine, summary=blocks.summary)


# -- simulation --------------------------------------------------------------------------------

class _Columns:
    """The simulator's writer: keeps each block's columns (SI) as SimulationBlocks (mm)."""

    def __init__(self):
        self.pending = []

    def write(self, cols):
        mm = 1e3
        self.pending.append(SimulationBlock(
            cols["t"], mm * cols["ref"], mm * cols["pos"], mm * cols["e"],
            mm * cols["e_contour"], mm * cols["e_tangential"], cols["current"],
            cols["voltage"], np.asarray(cols["sat"]).astype(np.int64)))

    def take(self) -> list:
        out, self.pending = self.pending, []
        return out


def simulate_blocks(program=None, machine=None, *, controller: str, preset: str | None = None,
                    settle: float | None = None, **plan_options):
    """``simulate`` block by block: a generator of SimulationBlock (one per simulated block
    of simulate.BLOCK ticks) that returns the summary (``StopIteration.value``)."""
    from .servo import Simulator

    if isinstance(program, Trajectory):
        given = machine is not None or preset is not None
        m = load_machine(machine, preset) if given else program.machine
        blocks = None
        chunks = (program.position[i:i + SIMULATE_CHUNK]
                  for i in range(0, len(program), SIMULATE_CHUNK))
    else:
        blocks = plan_blocks(program, machine, preset=preset, **plan_options)
        m, chunks = blocks.machine, (block.position for block in blocks)
    try:
        plant, ctrl = controller_and_plant(m, controller)
        columns = _Columns()
        sim = Simulator(plant, ctrl, columns, settle)
        for chunk in chunks:
            sim.push(chunk)
            yield from columns.take()
        summary = sim.finish()
        yield from columns.take()
    finally:
        if blocks is not None:
            blocks.close()
    return simulation_summary(summary, (program if blocks is None else blocks).summary)


def simulate(program=None, machine=None, *, controller: str, settle: float | None = None,
             **plan_options) -> Simulation:
    """Run a program through the table and a servo controller, as ``cncinterp simulate``.

    program     a G-code path or iterable of lines (planned first, with ``plan``'s keywords:
                preset, text, tolerance, ...), or a Trajectory from ``plan`` (simulated on
                its machine unless ``machine`` or ``preset`` is given)
    controller  a name of simulate.CONTROLLERS, e.g. "tff-csc-pid"
    settle      s simulated after the reference ends (default 10 / the plant's bandwidth)

    Returns a Simulation: t (s), reference, position, error (mm, X and Y), contour and
    tangential error (mm), current (A), voltage (V), saturation flags, and the summary."""
    steps = simulate_blocks(program, machine, controller=controller, settle=settle,
                            **plan_options)
    parts = []
    while True:
        try:
            parts.append(next(steps))
        except StopIteration as done:
            return _joined(Simulation, parts, summary=done.value)
