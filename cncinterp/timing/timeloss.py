"""Where the cycle time goes: a streaming split of the planned trajectory's time.

    tl = TimeLoss(machine)
    items = tl.watch(items)          # segments and Stops on their way to the planner
    for pos_mm, line in ...:         # the servo ticks as written (m, n_axes) mm, (m,)
        tl.add(pos_mm, line)
    tl.summary()                     # dict of seconds, see ``TimeLoss.summary``

Units: mm, s and mm/s throughout; the summary's keys end in _s (seconds) or _mm.

Each servo interval j (from tick j-1 to tick j, T seconds, on the line of tick j) has the
speed v = |p_j - p_{j-1}| / T and a reference speed v_ref: the programmed feed of its segment
(a rapid: the fastest speed the rapid limits allow along it), capped by the axis velocity
limits in the interval's direction of motion (min_i vmax_i / |u_i|). Its segment is found by
the path length travelled since its line began. Every interval falls into exactly one part,
so the parts add up to the cycle time:

- ``at_feed``: v >= (1 - AT_FEED) v_ref.
- ``stops_dwells``: at rest (v = 0): dwells (G4), the rest at M0/M1/program start and end.
- ``joins_corners``: below the reference speed and within a join's neighbourhood. A join is
  where the motion of one source line meets the next without a Stop between them (a
  corner, a tangent join, the start of a blend the smoother inserted; segments of one line,
  such as a circle split in halves or a blend and the rest of its line, meet without one).
  Its neighbourhood is the path within NEIGHBOURHOOD x the braking distance
  v_ref^2 / (2 a_path) on either side, a_path = min_i amax_i / |u_i| the acceleration limit
  along the motion; the nearer end of the line decides, so a ramp out of a stop that reaches
  a join belongs to whichever is nearer.
- ``accel_curves``: every other interval below the reference speed: ramps away from and to
  rest, the speed held down by curvature on arcs and splines, and changes of feed.

Per source line the time spent on it is compared with the time at the reference speed over
the distance it covers (sum of d_j / v_ref_j, i.e. length / feed); the difference is the time
it lost. Dwell intervals count on the line of their Stop (the G4 or M0 line). Memory is flat:
the segment table holds only the segments ahead of the ticks, and the per-line figures are
pruned to the worst lines whenever they exceed ``KEEP_LINES`` entries.
"""

from __future__ import annotations

import heapq
from collections import deque

import numpy as np

from ..jit import kernel
from ..stream.items import Stop
from ..portable_math import row_norms

#: Relative shortfall of the speed under the reference still counted as at the feed: the
#: planner keeps the speed 1e-4 below the axis limits, and the servo resampler's ramps
#: around knots move it by less than this.
AT_FEED = 1e-3
#: A join's neighbourhood is this many braking distances (from the reference speed) long on
#: each side: a ramp into a corner is one braking distance at the acceleration limit, longer
#: where the optimizer's windows or the curvature take part of the acceleration.
NEIGHBOURHOOD = 1.5
#: Lines whose figures are kept before pruning to the worst ones.
KEEP_LINES = 4096
#: Lines listed by ``summary``.
TOP_LINES = 10
STOP, JOIN = 0, 1
PARTS = ("at_feed_s", "accel_curves_s", "joins_corners_s", "stops_dwells_s")


class _ProgramSide:
    """What TimeLoss learns from the program on its way to the planner, told to the
    ``note_text``, ``stop_at`` and ``extent`` methods of the class it is mixed into."""

    def watch(self, items):
        """Pass ``items`` (segments and Stops) through, recording each segment's extent and
        reference speed and which ends are joins."""
        for item in items:
            if isinstance(item, Stop):
                self.stop_at(item.line)
            elif item.length > 0.0:
                self.extent(item.line, item.length,
                            item.feed if not item.rapid else self._rapid_speed(item))
            yield item

    def _rapid_speed(self, seg):
        t = np.abs(seg.tangent(0.0))
        moving = t > 1e-12
        return float(np.min(self.rapid[moving] / t[moving])) if moving.any() else np.inf

    def lines(self, lines):
        """Pass (number, text) pairs through, noting their text."""
        for number, text in lines:
            self.note_text(number, text)
            yield number, text


class ProgramEvents(_ProgramSide):
    """The program side of a TimeLoss kept in another process: ``lines`` and ``watch``
    record their events, ``take()`` hands them over (and forgets them) for TimeLoss.replay.
    What is held between two takes is bounded by the segments: a line's text is kept once
    (the last), and of a run of Stops only the first and the last count."""

    def __init__(self, machine):
        self.rapid = np.asarray(machine.rapid, float)
        self._texts: dict = {}
        self._events = []

    def note_text(self, number, text):
        self._texts[number] = text

    def stop_at(self, line):
        if len(self._events) >= 2 and self._events[-1][0] == self._events[-2][0] == "stop_at":
            self._events[-1] = ("stop_at", line)
        else:
            self._events.append(("stop_at", line))

    def extent(self, line, length, v_ref):
        self._events.append(("extent", line, length, v_ref))

    def take(self) -> list:
        events = [("note_text", n, t) for n, t in self._texts.items()] + self._events
        self._texts, self._events = {}, []
        return events


class TimeLoss(_ProgramSide):
    """Streaming accumulator of the cycle-time split (see the module docstring)."""

    def __init__(self, machine):
        self.T = machine.servo_period
        self.vmax = np.asarray(machine.vmax, float)
        self.amax = np.asarray(machine.amax, float)
        self.rapid = np.asarray(machine.rapid, float)
        # segment table: (s0, s1, v_ref, event at start, at end, stop line at start, at end)
        self.segs: deque = deque()
        self.base = 0                 # absolute index of segs[0]
        self.n_segs = 0
        self.s_table = 0.0            # path length (mm) of the segments so far
        self.spans: deque = deque()   # [line, first, last absolute segment index], in order
        self.last_stop_line = None    # line of a Stop that the next segment starts from
        self.start_event = STOP
        self.prev = None              # last tick position (mm)
        self.cur_line = None          # line of the last interval
        self.offset = 0.0             # table s - tick s on the current line
        self.span = None              # its span of segments
        self.s_tick = 0.0             # path length of the ticks (mm)
        self.parts = dict.fromkeys(PARTS, 0.0)
        self.lost = dict.fromkeys(PARTS, 0.0)
        self.ideal_t = 0.0
        self.per_line: dict = {}      # line -> [time s, ideal s, length mm, v_ref mm/s]
        self.texts: dict = {}

    # -- what the program asks for (see _ProgramSide) -----------------------------------

    def stop_at(self, line):
        """A Stop on ``line``: the last segment's end and the next one's start are stops."""
        if self.segs and self.segs[-1][4] == JOIN:
            s0, s1, v, e0, _, l0, _ = self.segs[-1]
            self.segs[-1] = (s0, s1, v, e0, STOP, l0, line)
        self.start_event, self.last_stop_line = STOP, line

    def extent(self, line, length, v_ref):
        """A segment of ``length`` mm on ``line`` at the reference speed ``v_ref`` mm/s."""
        s0 = self.s_table
        self.s_table += length
        self.segs.append((s0, self.s_table, v_ref, self.start_event, JOIN,
                          self.last_stop_line, None))
        idx = self.n_segs
        self.n_segs += 1
        if self.spans and self.spans[-1][0] == line and self.spans[-1][2] == idx - 1:
            self.spans[-1][2] = idx
        else:
            self.spans.append([line, idx, idx])
        self.start_event = JOIN

    def note_text(self, number, text):
        """Remember the source text of line ``number`` (pruned with the per-line figures)."""
        self.texts[number] = text.strip()

    def replay(self, events):
        """Apply the events a ProgramEvents recorded (in another process)."""
        for name, *args in events:
            getattr(self, name)(*args)

    # -- what the planner made of it -----------------------------------------------------

    def add(self, pos, line):
        """Account for the servo ticks ``pos`` (m, n_axes) mm on source ``line`` (m,), as
        written; returns v / v_ref of the interval ending at each tick (m,; 0 at rest, 1 for
        the program's first tick)."""
        pos = np.asarray(pos, float)
        line = np.asarray(line, np.int64)
        lead = np.empty(0)
        if self.prev is None and len(pos):
            self.prev, pos, line, lead = pos[0].copy(), pos[1:], line[1:], np.ones(1)
        if not len(pos):
            return lead
        dx = np.empty_like(pos)
        np.subtract(pos[0], self.prev, out=dx[0])
        np.subtract(pos[1:], pos[:-1], out=dx[1:])
        self.prev = pos[-1].copy()
        ratio = self._account(dx, line, np.full(len(dx), self.T), None)
        return np.concatenate([lead, ratio])

    def add_timed(self, dx, line, dt, duration):
        """Account for increments ``dx`` (m, n_axes) mm on ``line`` (m,) taking ``dt`` (m,) s
        each (their speed is |dx| / dt) and counting ``duration`` (m,) s of the cycle time:
        a time-only plan's knots (stages.KnotClock), where a zero increment is time at rest
        (a dwell). The parts then add up to the sum of ``duration``."""
        dx = np.asarray(dx, float)
        if len(dx):
            self._account(dx, np.asarray(line, np.int64), np.asarray(dt, float),
                          np.asarray(duration, float))

    def _account(self, dx, line, dt, duration):
        """Classify the intervals ``dx`` and add them to the parts and the lines; each counts
        one servo period (``duration`` None) or its ``duration``. Returns v / v_ref."""
        d = row_norms(dx)
        cum = self.s_tick + np.cumsum(d)
        self.s_tick = float(cum[-1])
        runs = self._locate(line, cum - d)
        ratio, part, ideal, eff_line, vref = self._classify(dx, d, dt, cum - 0.5 * d, runs,
                                                            line, self._table())
        count = np.bincount(part, minlength=len(PARTS))
        ideal_p = np.bincount(part, ideal, minlength=len(PARTS))
        spent = None if duration is None else np.bincount(part, duration, minlength=len(PARTS))
        for p, name in enumerate(PARTS):
            t_p = self.T * int(count[p]) if spent is None else float(spent[p])
            self.parts[name] += t_p
            self.lost[name] += t_p - float(ideal_p[p])
        self.ideal_t += float(ideal.sum())
        self._per_line(eff_line, ideal, d, vref, duration)
        if self.span is not None:       # keep the segments of the line being traversed
            self._prune_segments(self.span[1])
        return ratio

    def _table(self):
        """The live segment table as arrays: s0, s1, v_ref, events, stop lines."""
        cols = list(zip(*self.segs)) if self.segs else [()] * 7
        s0, s1, v, e0, e1 = (np.asarray(c, float) for c in cols[:5])
        l0 = np.array([-1 if x is None else x for x in cols[5]], np.int64)
        l1 = np.array([-1 if x is None else x for x in cols[6]], np.int64)
        return s0, s1, v, e0, e1, l0, l1

    def _locate(self, line, s_before):
        """The runs of intervals on one line: where each starts, the offset (mm) from the
        tick path (``s_before``, mm, before each interval) to the table's (NaN: the line has
        no segment), and the first and last segment of its line (indices into the live
        table); the tick path is re-aligned with the table where each line begins."""
        starts = _run_starts(line)
        offset, lo, hi = [], [], []          # per run of one line
        numbers = line[starts].tolist()
        for a, number in zip(starts.tolist(), numbers, strict=True):
            if a > 0 or number != self.cur_line:
                self.cur_line = number
                self.span = self._next_span(number)
                self.offset = (self.segs[self.span[1] - self.base][0] - s_before[a]
                               if self.span else np.nan)
            span = self.span
            offset.append(self.offset if span is not None else np.nan)
            lo.append(max(span[1] - self.base, 0) if span is not None else 0)
            hi.append(span[2] - self.base if span is not None else 0)
        return starts, np.array(offset, float), np.array(lo, np.int64), np.array(hi, np.int64)

    def _classify(self, dx, d, dt, s_mid, runs, line, tab):
        """Per interval (of ``dt`` s, its middle at ``s_mid`` mm on the tick path, in the
        ``runs`` of ``_locate``): v / v_ref, part (index into PARTS), ideal time d / v_ref
        (s), the line it counts on, and v_ref (mm/s; 0 at rest)."""
        m = len(d)
        ratio, ideal, vref = np.empty(m), np.empty(m), np.empty(m)
        part, eff_line = np.empty(m, np.int64), np.empty(m, np.int64)
        s0, s1, v_seg, e0, e1, l0, l1 = tab
        classify_intervals(np.ascontiguousarray(dx), d, s_mid, *runs, line, s0, s1,
                           v_seg, e0.astype(np.int64), e1.astype(np.int64), l0, l1,
                           self.vmax, self.amax, dt, ratio, part, ideal, eff_line, vref)
        return ratio, part, ideal, eff_line, vref

    def _per_line(self, eff_line, ideal, d, vref, duration):
        """Add time (one servo period per interval, or ``duration`` s), ideal time, length
        and the reference speed to each line's figures, run by run of intervals on one
        line."""
        starts = _run_starts(eff_line)
        if duration is None:
            spent = self.T * np.diff(np.append(starts, len(eff_line)))
        else:
            spent = np.add.reduceat(duration, starts)
        ideal_l = np.add.reduceat(ideal, starts)
        length = np.add.reduceat(d, starts)
        v = np.maximum.reduceat(vref, starts)
        numbers = eff_line[starts].tolist()
        for i, number in enumerate(numbers):
            rec = self.per_line.setdefault(number, [0.0, 0.0, 0.0, 0.0])
            rec[0] += float(spent[i])
            rec[1] += float(ideal_l[i])
            rec[2] += float(length[i])
            rec[3] = max(rec[3], float(v[i]))
        if len(self.per_line) > KEEP_LINES or len(self.texts) > KEEP_LINES:
            self._prune_lines(set(numbers))

    def _worst(self, n):
        return heapq.nlargest(n, self.per_line, key=lambda x: self.per_line[x][0] -
                              self.per_line[x][1])

    def _prune_lines(self, live):
        """Keep the worst lines, those of the last chunk and the texts of lines ahead."""
        keep = set(self._worst(TOP_LINES)) | live
        self.per_line = {n: r for n, r in self.per_line.items() if n in keep}
        ahead = max(live)
        self.texts = {n: t for n, t in self.texts.items() if n in keep or n >= ahead}

    def _prune_segments(self, current):
        """Forget the segments (and their lines) that lie wholly behind the ticks."""
        while self.base < current and self.segs:
            self.segs.popleft()
            self.base += 1
        while self.spans and self.spans[0][2] < self.base:
            self.spans.popleft()

    def _next_span(self, number):
        """The first live span of segments on line ``number`` (a line met again, as in an
        O-word loop, is a new span); the spans before it have been passed."""
        for i, span in enumerate(self.spans):
            if span[0] == number and span[2] >= self.base:
                for _ in range(i):
                    self.spans.popleft()
                return span
        return None

    def summary(self) -> dict:
        """The split of the cycle time (s, see the module docstring), the time lost in each
        part against the reference speed (s), and the ``TOP_LINES`` lines that lose most."""
        cycle = sum(self.parts.values())
        worst = []
        for number in self._worst(TOP_LINES):
            time_t, ideal_t, length_d, v = self.per_line[number]
            worst.append({"line": number, "text": self.texts.get(number), "time_s": time_t,
                          "reference_time_s": ideal_t, "lost_s": time_t - ideal_t,
                          "length_mm": length_d, "feed_mm_s": v})
        return {"cycle_time_s": cycle, **self.parts,
                "lost_s": {k: v for k, v in self.lost.items()},
                "reference_time_s": self.ideal_t, "total_lost_s": cycle - self.ideal_t,
                "worst_lines": worst}


def _run_starts(x):
    """Indices where a run of equal values of ``x`` (m,) begins (0 first)."""
    return np.flatnonzero(np.concatenate(([True], x[1:] != x[:-1])))


@kernel
def classify_intervals(dx, d, s_mid, starts, offset, lo, hi, line, s0, s1, v_seg, e0, e1, l0,
                       l1, vmax, amax, dt, ratio, part, ideal, eff_line, vref):
    """The module docstring's rules, interval by interval: increments dx (m, n) mm of length
    d (m,) mm, the middle of each at s_mid (m,) mm on the tick path, source line (m,),
    duration dt (m,) s. The intervals of run r (from starts[r], as TimeLoss._locate gives
    them) are at table path position s_mid + offset[r] (mm; not finite: no segment), on
    the segment of the table (s0, s1 mm, v_seg mm/s, end events e0, e1, stop lines l0, l1)
    that holds it, within the first and last segment of their line, lo[r] .. hi[r]. Fills
    ratio = v / v_ref, part (index into PARTS), ideal = d / v_ref (s), eff_line (the line
    the interval counts on) and vref (mm/s, 0 at rest)."""
    r = -1
    for j in range(len(d)):
        if r + 1 < len(starts) and j == starts[r + 1]:
            r += 1
        s_tab, first, last, kj = s_mid[j] + offset[r], lo[r], hi[r], -1
        if np.isfinite(s_tab):
            kj = min(max(np.searchsorted(s1, s_tab), first), last)   # as np.clip
        else:
            s_tab = 0.0
        eff_line[j] = line[j]
        back = ahead = 0.0
        if kj >= 0:
            back = max(s_tab - s0[kj], 0.0)
            ahead = max(s1[kj] - s_tab, 0.0)
        if d[j] <= 0.0:
            ratio[j], part[j], ideal[j], vref[j] = 0.0, 3, 0.0, 0.0
            if kj >= 0:
                stop_line = l0[kj] if back <= ahead else l1[kj]
                if stop_line >= 0:
                    eff_line[j] = stop_line
            continue
        v_inv = 0.0       # max_i |dx_i| / vmax_i: the axis speed limit is d / v_inv
        a_inv = 0.0
        for i in range(dx.shape[1]):
            v_inv = max(v_inv, abs(dx[j, i]) / vmax[i])
            a_inv = max(a_inv, abs(dx[j, i]) / amax[i])
        v = d[j] / v_inv
        if kj >= 0:
            v = min(v, v_seg[kj])
        vref[j] = v
        ratio[j] = d[j] / dt[j] / v
        ideal[j] = d[j] / v
        if ratio[j] >= 1.0 - AT_FEED:
            part[j] = 0
            continue
        part[j] = 1
        if kj >= 0:       # joins are between source lines: measured to the line's ends
            back = max(s_tab - s0[first], 0.0)
            ahead = max(s1[last] - s_tab, 0.0)
            event = e0[first] if back <= ahead else e1[last]
            radius = NEIGHBOURHOOD * v * v / (2.0 * d[j] / a_inv)
            if event == JOIN and min(back, ahead) <= radius:
                part[j] = 2


#: Short names of the parts, for people.
LABELS = {"at_feed_s": "at feed", "accel_curves_s": "accel/decel",
          "joins_corners_s": "joins/corners", "stops_dwells_s": "stops/dwells"}


def describe(split: dict, n_lines: int = 3) -> list[str]:
    """Rows of text for a ``TimeLoss.summary`` dict: the split, what each part lost, and the
    ``n_lines`` worst lines."""
    rows = ["time split    " + "  ".join(f"{LABELS[p]} {split[p]:.4f} s" for p in PARTS),
            f"time lost     {split['total_lost_s']:.4f} s against length / feed: " +
            "  ".join(f"{LABELS[p]} {split['lost_s'][p]:.4f} s" for p in PARTS[1:])]
    worst = split["worst_lines"][:n_lines]
    if worst:
        rows.append("worst lines   " + "  ".join(f"{w['line']} (+{w['lost_s']:.4f} s)"
                                                 for w in worst))
    return rows
