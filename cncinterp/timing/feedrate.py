"""Feedrate modulation (thesis, chapter 4): keep the position increments, choose a sample time
for each so that at every knot one axis sits on its velocity or acceleration limit.

The rules at one knot are knot_rules.py's (the windows of the knot kinds and the search for
those around an exact corner are knot_windows.py's); ``optimize`` applies them knot by knot
over the look-ahead window, with backtracking (rule 3x): whenever dt_i rises, knot i-1 is
checked again, and so on backwards, which stops by itself within the stopping distance
(4.18, 4.19, 4.32).

``FeedrateStage`` streams: increments go in, and leave once they are farther than the
stopping distance behind the newest one (or behind a full stop), so memory is bounded by the
look-ahead window, not by the program.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constraints import least_times
from ..jit import kernel
from .knot_rules import THESIS_KINDS, rest_time, solve_rows, within
from .knot_windows import solve_searched
from .kinds import EDGE_IN
from .records import Record, Timed
from ..portable_math import row_norms

# Relative amount by which a sample time must grow to count as a change.
_GROW = 1e-12


@kernel
def optimize(dx, dt, rest_after, kinds, inv_amax, lo, start):
    """Apply the chapter-4 rules in place to the knots from ``start`` on.

    dx: (n, d) increments (mm); dt: (n,) sample times (s), only ever increased; rest_after: (n,)
    True where increment i ends at rest (its knot is a full stop); kinds: (n,) window kind of
    knot i. Sample times below index ``lo`` are frozen (already sent on). Returns (next knot to
    process, number of times the backtracking wanted to change a frozen sample time).
    """
    n = dx.shape[0]
    overflow = 0
    front = start            # first knot never solved so far
    k = start
    while k < n:
        b_grew = False
        if rest_after[k]:
            a = rest_time(dx[k], inv_amax, kinds[k])
        else:
            if k + 1 >= n:
                break                    # knot k waits for increment k+1
            a, b = dt[k], dt[k + 1]
            if kinds[k] >= EDGE_IN:
                a, b = solve_searched(a, b, dx[k], dx[k + 1], inv_amax, kinds[k])
            elif not within(a, b, dx, k, inv_amax, kinds[k]):
                a, b = solve_rows(a, b, dx, k, inv_amax, kinds[k])
            if b > dt[k + 1] * (1.0 + _GROW):
                dt[k + 1] = b
                b_grew = True
        a_grew = False
        if a > dt[k] * (1.0 + _GROW):
            if k < lo:
                overflow += 1            # a frozen sample time would have to rise
            else:
                dt[k] = a
                a_grew = True
        if k + 1 > front:
            front = k + 1
        if a_grew and k > 0 and not rest_after[k - 1]:
            if b_grew:
                front = k + 1            # knot k+1 was solved with the old dt_{k+1}
            k -= 1                       # 3x: dt_k rose, so knot k-1 must be checked again
        elif b_grew:
            k += 1                       # dt_{k+1} rose: knot k+1 must be checked again
        else:
            k = front
    return k, overflow


@kernel
def _final_rows(length, dt_start, rest_after, done, window_mm, inv_amax_max):
    """The final rows of a feedrate stage's buffer (length mm, dt_start s, rest_after), with
    ``done`` knots processed: one past the last processed full stop, or past the last
    increment (but for the last 16 processed) whose path to the end (mm, summed from the
    end as np.cumsum of the reversed lengths) exceeds the backtracking's reach."""
    cut = 0
    for i in range(min(done, len(rest_after)) - 1, -1, -1):
        if rest_after[i]:
            cut = i + 1
            break
    # The backtracking reaches at most the stopping distance from the speeds in the
    # buffer (4.18, 4.19): sample times only grow, so length / dt_start bounds them.
    v = -np.inf
    for i in range(len(length)):
        r = length[i] / dt_start[i]
        if r > v or r != r:               # as np.max: a NaN wins
            v = r
            if v != v:
                break
    far = 1.5 * v * v * inv_amax_max / 2.0 + 1e-6
    reach = far if far < window_mm else window_mm
    tail = 0.0
    for i in range(len(length) - 1, -1, -1):
        tail += length[i]
        if i < done - 16 and tail > reach:   # and a few increments always
            return max(cut, i + 1)
    return cut


@kernel
def _optimize_window(dx, dt, rest_after, kinds, inv_amax, lo, start, length, dt_start,
                     window_mm, inv_amax_max, final):
    """A feedrate stage's step over its buffer (FeedrateStage._run), one kernel to load:
    ``optimize`` from knot ``start`` on, then the index up to which the buffer is final
    (all of it when ``final``; else ``_final_rows``: the last processed full stop, or what
    lies more than the backtracking's reach behind the newest increment). Returns (next
    knot to process, overflow count, that index)."""
    done, overflow = optimize(dx, dt, rest_after, kinds, inv_amax, lo, start)
    if final:
        return done, overflow, len(dt)
    return done, overflow, _final_rows(length, dt_start, rest_after, done, window_mm,
                                       inv_amax_max)


@dataclass(frozen=True)
class _Window(Record):
    """The look-ahead buffer of a feedrate stage: the record and its per-increment state."""

    inc: Record             # the increments pushed, m rows
    dt: np.ndarray          # (m,) s: sample times, raised in place by ``optimize``
    dt_min: np.ndarray      # (m,) s: velocity-rule times (what the stage reports)
    dt_start: np.ndarray    # (m,) s: velocity-rule times after the start-from-rest rule
    length: np.ndarray      # (m,) mm
    kind: np.ndarray        # (m,) int64: window kind of the knot at the end


class FeedrateStage:
    """Streaming chapter-4 optimizer with a look-ahead window of ``window_mm`` of path.

    ``push(rec)`` appends a record (records.Increments or ServoIncrements): the least sample
    time of each increment is the largest of the ``velocity`` constraints' (constraints.py),
    then the ``knot`` constraint (constraints.AxisAcceleration) raises them at every knot.
    It returns the increments that can no longer change as a records.Timed (or None);
    ``finish()`` returns the rest, and the last increment pushed must end at rest. ``kind``
    is the window kind of every knot, or None to read the record's ``kind``. ``overflow``
    counts the times the backtracking wanted to change an increment already sent on.
    """

    def __init__(self, velocity, knot, window_mm, kind=None, rest_before_first=True):
        self.velocity = tuple(velocity)
        self.knot = knot
        self.inv_amax, self._reach_scale = knot.kernel_params()
        self.window_mm = float(window_mm)
        self.kind = kind
        self._buf = None
        self._processed = 0
        self._guard = 0              # 1 once a frozen increment is kept at index 0
        self._rest_pending = rest_before_first
        self.overflow = 0

    def push(self, rec) -> Timed | None:
        if rec is None or len(rec) == 0:
            return None
        length = row_norms(rec.dx)
        dt_min = least_times(self.velocity, rec, length)
        kind = rec.kind if self.kind is None else np.full(len(rec), self.kind)
        dt = np.array(dt_min, float)
        self._start_from_rest(rec, dt, kind)
        self._buf = _Window.concat([self._buf, _Window(rec, dt, dt_min, dt.copy(),
                                                       length, np.asarray(kind, np.int64))])
        return self._run(final=False)

    def _start_from_rest(self, rec, dt, kind):
        """A start from rest (first increment, or after a stop): rule 2x with a zero
        increment before; raises ``dt`` in place."""
        rest_after = rec.rest_after
        starts = np.empty(len(dt), bool)
        starts[0] = self._rest_pending
        starts[1:] = rest_after[:-1]
        self._rest_pending = bool(rest_after[-1])
        if starts.any():
            scale = np.where(np.isin(np.asarray(kind)[starts], THESIS_KINDS), 2.0, 1.0)  # q_scale
            dt[starts] = np.maximum(dt[starts], self.knot.rest_start(rec.dx[starts], scale))

    def finish(self) -> Timed | None:
        if self._buf is None:
            return None
        return self._run(final=True)

    def _run(self, final):
        b = self._buf
        dx = np.ascontiguousarray(b.inc.dx, float)
        self._processed, over, cut = _optimize_window(
            dx, b.dt, b.inc.rest_after, b.kind, self.inv_amax, self._guard, self._processed,
            b.length, b.dt_start, self.window_mm, self._reach_scale, final)
        self.overflow += over
        n = len(b)
        lo = self._guard
        if cut <= lo:
            return None
        out = b[lo:cut]
        keep = cut - 1 if not final else n
        self._buf = b[keep:] if not final else None
        self._guard = 1 if not final else 0
        self._processed = max(self._processed - keep, 0)
        return Timed(out.inc, out.dt, out.dt_min)
