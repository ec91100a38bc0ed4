"""The pipeline's front in a second process, so that a long program plans on two cores.

    front = ForkedFront(lines, machine, timeloss, options)   # forks; as front.Front
    for x in front.outputs(): ...       # feedrate stage 1's outputs, in order
    front.reports(); front.close()

The child (os.fork) runs front.Front: the macro layer, interpreter, band stage, corner
smoother and nominal interpolator. It sends the interpolator's records to the calling
process, which runs the stages after it (stages.Stage1 and ServoStages) and writes the
output. Stage 1 on the caller's side balances the two processes best: on hsm_pocket the
caller's share is 0.52 s of CPU against the child's 0.41 s, and with stage 1 in the child
both commands were slower (1.35 s against 1.31 s, and 1.86 s against 1.76 s on the CAM-like
program of benchmarks/cases.py). The records arrive as they were made, so the output is
the same bits as in one process. Each message (see _Channel for how it travels) is a pickle
(protocol 5) of ``(kind, events, segments, payload)``:

- ``events``: what the program side of the caller's timeloss.TimeLoss learnt meanwhile
  (timeloss.ProgramEvents), replayed into it before the payload is used;
- ``"record"``: an interpolator record; the ``segment`` column of a records.Increments (the
  geometry the time law samples) travels as ``segments``, each Segment once, as (ordinal,
  object) pairs, without the caches the front's stages keep on it (_CACHES) and with the
  float arrays of all the message's segments in one buffer (_SegmentPickler);
- ``"end"``: the Front's reports; ``"error"``: the exception the front raised, re-raised
  by the caller as is where it survives pickling (a errors.GCodeError; the CLI's signal
  exceptions, as a signal noted before the fork is the child's too), else a
  FrontProcessError with the child's traceback.

Memory stays bounded: the child waits while it is more than _Channel.WINDOW messages (or
BYTES_AHEAD bytes) ahead, and the caller keeps only the segments of the record in hand
(whose arrays keep the mapping of the message that brought them).
Linux only (os.fork, SEQPACKET sockets, memfd); the child dies with its parent.
"""

from __future__ import annotations

import copyreg
import dataclasses
import gc
import io
import itertools
import math
import mmap
import operator
import os
import pickle
import signal
import socket
import struct
import sys
import tempfile
import traceback
from collections import deque

import numpy as np

from ..timing.records import Increments

class FrontProcessError(RuntimeError):
    """The front's process failed outside the program's own errors (its traceback)."""


class ForkedFront:
    """front.Front run in a child process (see the module docstring); ``timeloss`` gets
    the program side's events."""

    def __init__(self, lines, machine, timeloss, options, poll=None):
        from ..jit import load_numba

        load_numba()                       # once, here: the child inherits it
        sys.stdout.flush()                 # nothing buffered to be written twice
        sys.stderr.flush()
        # Python's advice before a fork; here it also spares both processes' full
        # collections numba's 10^5 objects (a full collection took 0.07 s on hsm_pocket).
        gc.freeze()
        ours = theirs = None
        try:
            ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            parent = os.getpid()
            pid = os.fork()
            if pid == 0:                   # the child: never returns
                try:
                    ours.close()
                    _serve(_Channel(theirs), lines, machine, options, parent, poll)
                finally:
                    os._exit(1)
        except BaseException:
            gc.unfreeze()
            for sock in (ours, theirs):
                if sock is not None:
                    sock.close()
            raise
        theirs.close()
        self._pid = pid
        self._channel = _Channel(ours)
        self._tl, self._machine, self._poll = timeloss, machine, poll
        self._segments: dict = {}          # ordinal -> Segment, of the records in hand
        self._reports = None
        _preload_the_back()

    def outputs(self):
        """Stage 1's outputs, made here of the records the child sends."""
        from .stages import stage1_outputs

        return stage1_outputs(self._received(), self._machine)

    def _received(self):
        """The records the child sends, in order; ``poll()`` (if given) before each."""
        try:
            while True:
                if self._poll is not None:
                    self._poll()
                try:
                    kind, events, segments, payload = self._channel.receive()
                except EOFError:
                    if self._poll is not None:
                        self._poll()       # a signal that ended the child too
                    raise FrontProcessError(
                        f"the front process ended without finishing ({self._status()})") \
                        from None
                self._tl.replay(events)
                if kind == "end":
                    self._reports = payload
                    return
                if kind == "error":
                    try:
                        raise payload
                    finally:
                        del payload        # no cycle through the traceback
                yield self._restored(payload, segments)
        finally:
            self.close()

    def reports(self) -> dict:
        """front.Front.reports() of the child, once the records have all arrived."""
        return self._reports

    def close(self):
        """Stop the child (if still running) and reap it; unfreeze the collector."""
        if self._pid:
            if self._reports is None:
                os.kill(self._pid, signal.SIGKILL)
            self._reap()

    def _status(self) -> str:
        """Reap the child that ended early; how it ended, in words."""
        status = self._reap()
        if status is None:
            return "its status is unknown"
        code = os.waitstatus_to_exitcode(status)
        return f"killed by signal {-code}" if code < 0 else f"exit code {code}"

    def _reap(self):
        """Wait for the child; its wait status (None where SIGCHLD is ignored)."""
        gc.unfreeze()
        try:
            _, status = os.waitpid(self._pid, 0)
        except ChildProcessError:          # the caller ignores SIGCHLD: reaped already
            status = None
        self._pid = 0
        self._channel.close()
        return status

    def _restored(self, rec, segments):
        """``rec`` with its segment column rebuilt from the segments sent so far."""
        if not isinstance(rec, Increments) or not len(rec):
            return rec
        table = self._segments
        table.update(segments)
        heads, index = _runs(rec.seg)
        ordinals = rec.seg[heads]
        for k in [k for k in table if k < ordinals[0]]:
            del table[k]                   # behind every record still to come
        column = np.empty(len(ordinals), object)
        for i, k in enumerate(ordinals.tolist()):
            column[i] = table[k]
        return dataclasses.replace(rec, segment=column[index])


def _preload_the_back():
    """Load the kernels of the stages after the front from numba's cache while the child
    reaches its first record (about 0.06 s on hsm_pocket; loading them takes some 0.045 s
    that would otherwise come after it)."""
    from ..jit import preload
    from ..output import rows, trajectory
    from ..path import parabola
    from ..timing import (constraints, feedrate, knot_rules, knot_windows, ramps, ranks,
                          resample, speed_law, timelaw, timeloss)

    # parabola's per-blend Newton kernels are the front's: the back samples the blends of a
    # piece in one batch (parabola.parabola_points), and loading them would cost 8 ms
    preload(constraints, feedrate, knot_rules, knot_windows, parabola, timelaw, speed_law,
            ranks, resample, ramps, timeloss, rows, trajectory,
            skip=("_newton_start", "_parabola_points"))


def _runs(seg):
    """The runs of one ordinal in a segment column ``seg`` (m,), which rises
    (interpolate.py): the row where each run begins, and each row's run."""
    change = seg[1:] != seg[:-1]
    return (np.flatnonzero(np.concatenate(([True], change))),
            np.concatenate(([0], np.cumsum(change))))


def _heads(seg):
    """The rows where the runs of ``seg`` (m,) begin (_runs' first half)."""
    heads = np.flatnonzero(seg[1:] != seg[:-1])
    heads += 1
    return np.concatenate(([0], heads))


def _serve(channel, lines, machine, options, parent, poll=None):
    """The child: run the Front, send its records on ``channel`` (``poll()`` before each:
    a signal the child got is raised there and sent on as its error), exit."""
    from .front import Front
    from ..timing.timeloss import ProgramEvents

    code = 1
    try:
        _die_with(parent)
        with channel:
            send = _Sender(channel)
            side = ProgramEvents(machine)
            front = Front(lines, machine, side, options)
            try:
                for rec in front.records():
                    if poll is not None:
                        poll()
                    send("record", side.take(), rec)
                send("end", side.take(), front.reports())
            except BaseException as exc:   # the caller raises it (a signal's too)
                send("error", side.take(), _transportable(exc))
            channel.drain()
        code = 0
    except (BrokenPipeError, EOFError):    # the caller stopped reading
        code = 0
    finally:
        try:
            sys.stderr.flush()
        finally:
            os._exit(code)


def _die_with(parent):
    """Have Linux kill this process when ``parent`` (its pid) dies (prctl's
    PR_SET_PDEATHSIG), so that a child in a long loop without motion, which sends nothing
    for a while, does not outlive a parent killed by SIGKILL."""
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:             # it died before the call
        os._exit(1)


def _transportable(exc):
    """``exc`` if it survives pickling, else a FrontProcessError naming it; either way with
    the child's traceback as a note."""
    note = "in the front process:\n" + "".join(traceback.format_exception(exc))
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        exc = FrontProcessError(f"the front process failed: {type(exc).__name__}: {exc}")
    exc.__notes__ = [*getattr(exc, "__notes__", []), note]
    return exc


class _Sender:
    """Sends messages on the channel, each Segment of an Increments' column once."""

    def __init__(self, channel):
        self.channel = channel
        self.last = -1                     # highest segment ordinal sent

    def __call__(self, kind, events, payload):
        segments = []
        if isinstance(payload, Increments) and len(payload):
            payload, segments = self._split(payload)
        self.channel.send((kind, events, segments, payload))

    def _split(self, rec):
        """``rec`` without its segment column, and the (ordinal, Segment) pairs not sent."""
        seg = rec.seg
        new = int(np.searchsorted(seg, self.last, side="right"))  # a tail: the column rises
        pairs = []
        if new < len(seg):
            heads = _heads(seg[new:]) + new
            pairs = list(zip(seg[heads].tolist(), rec.segment[heads]))
            self.last = int(seg[-1])
        return dataclasses.replace(rec, segment=None), pairs


#: What a segment keeps of its own, recomputed where asked for: Line's unit direction,
#: Parabola's end tangents and curvature table. The back asks for none of them (resample
#: reads points and curvature), so they stay behind. (The interpolator's speed caps are not
#: on the segments: timing/caps.SpeedCaps keeps them.)
_CACHES = frozenset({"_unit", "_end_tangents", "_k_s", "_k_apex", "_k_tab"})
_FLOAT = np.dtype(np.float64)


class _SegmentPickler(pickle.Pickler):
    """A pickler that sends a segments.Segment as its class and its state without its caches
    (_CACHES) and its float arrays, and the float arrays of all the message's segments at the
    end (``dump((obj, _TAIL))``) as one buffer for _filled: per layout (the names and shapes
    of a segment's arrays) a block of one row per segment. Pickled one by one, a segment's
    arrays (about eight of three to nine elements) cost some 50 us a segment, most of the
    transport's time on a program of short moves."""

    def __init__(self, file, buffers: list):
        from ..stream.segments import Segment

        super().__init__(file, protocol=5, buffer_callback=buffers.append)
        self.segment_class = Segment
        self.groups: dict = {}             # (names, shapes) -> (segments, their arrays)

    def reducer_override(self, obj):
        if obj is _TAIL:
            return _tail, (*self._blocks(),)
        if not isinstance(obj, self.segment_class) or not hasattr(obj, "__dict__"):
            return NotImplemented
        layout, arrays, state = _split_state(obj.__dict__)
        group = self.groups.get(layout)
        if group is None:
            group = self.groups[layout] = [], []
        group[0].append(obj)
        group[1].extend(arrays)
        return copyreg.__newobj__, (type(obj),), state

    def _blocks(self):
        """[(names, shapes, segments)] per layout, and the arrays of them all, flat."""
        parts = list(itertools.chain.from_iterable(arrays for _, arrays in self.groups.values()))
        flat = np.concatenate(parts, axis=None) if parts else np.empty(0)
        return [(*layout, group[0]) for layout, group in self.groups.items()], flat


_SHAPE = operator.attrgetter("shape")
_DTYPE = operator.attrgetter("dtype")
_ARRAY, _FLOATS = frozenset({np.ndarray}), frozenset({_FLOAT})
_SPLITS: dict = {}      # a segment's attribute names -> _split_state's names and getters


def _split_state(state: dict):
    """A segment's ``__dict__`` without _CACHES: its layout (the names and shapes of its
    float64 arrays of one dimension or more), those arrays, and a dict of the rest. The
    names come from the first segment with the same attributes, checked (in C) on each."""
    keys = tuple(state)
    split = _SPLITS.get(keys)
    if split is not None:
        names, arrays_of, rest, rest_of = split
        arrays = arrays_of(state)
        if set(map(type, arrays)) <= _ARRAY and set(map(_DTYPE, arrays)) <= _FLOATS:
            shapes = tuple(map(_SHAPE, arrays))
            if () not in shapes:
                return (names, shapes), arrays, dict(zip(rest, rest_of(state)))
    names = tuple(k for k, v in state.items() if k not in _CACHES and
                  v.__class__ is np.ndarray and v.dtype is _FLOAT and v.ndim)
    rest = tuple(k for k in keys if k not in _CACHES and k not in names)
    _SPLITS[keys] = names, _getter(names), rest, _getter(rest)
    arrays = tuple(state[k] for k in names)
    return (names, tuple(map(_SHAPE, arrays))), arrays, {k: state[k] for k in rest}


def _getter(names):
    """A function of a dict: the tuple of its values under ``names``."""
    if len(names) > 1:
        return operator.itemgetter(*names)
    return lambda d: tuple(d[k] for k in names)


#: Pickled last in every message: the segments' arrays (_SegmentPickler).
_TAIL = object()


def _tail(groups, flat):
    """The tail as _SegmentPickler made it: groups (names, shapes, segments) and arrays."""
    return groups, flat


def _filled(groups, flat):
    """Give the segments of each group (names, shapes, segments) the arrays it names: views
    of ``flat`` (float64), which holds a block per group of a row per segment."""
    at = 0
    for names, shapes, segments in groups:
        sizes = [math.prod(shape) for shape in shapes]
        width, k = sum(sizes), len(segments)
        block = flat[at:at + k * width].reshape(k, width)
        at += k * width
        states, start = list(map(vars, segments)), 0
        for name, shape, size in zip(names, shapes, sizes):
            rows = block[:, start:start + size].reshape((k, *shape))
            deque(map(operator.setitem, states, itertools.repeat(name), rows), 0)
            start += size


class _Channel:
    """One end of the child-to-caller channel: a Unix SEQPACKET socket that carries, per
    message, its size and the descriptor of an unlinked file in memory (os.memfd_create).
    The file holds a table of spans (count, then offset and length of each), the message's
    pickle and its out-of-band array buffers (pickle protocol 5), each at a multiple of
    ALIGN bytes. The receiver maps the file and unpickles the arrays in place: no copy
    through a pipe (which cost more than a third of a second of CPU on hsm_pocket). It
    acknowledges each message; the sender waits while more than WINDOW messages, or more
    than BYTES_AHEAD bytes in more than one message, are unread."""

    WINDOW = 16
    BYTES_AHEAD = 64 << 20
    ALIGN = 64

    def __init__(self, sock):
        self.sock = sock
        self.unread = deque()              # sizes (bytes) of the messages not acknowledged

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.sock.close()

    def send(self, obj):
        buffers = []
        head = io.BytesIO()
        _SegmentPickler(head, buffers).dump((obj, _TAIL))
        parts = [head.getbuffer()] + [b.raw() for b in buffers]
        table = 8 * (1 + 2 * len(parts))
        spans, chunks, at = [len(parts)], [None], table
        for part in parts:
            pad = -at % self.ALIGN
            if pad:
                chunks.append(bytes(pad))
            spans += [at + pad, part.nbytes]
            chunks.append(part)
            at += pad + part.nbytes
        chunks[0] = struct.pack(f"<{len(spans)}q", *spans)
        fd = _memory_file()
        try:
            _write_all(fd, chunks)
            socket.send_fds(self.sock, [struct.pack("<q", at)], [fd])
        finally:
            os.close(fd)
        self.unread.append(at)
        while len(self.unread) > self.WINDOW or \
                len(self.unread) > 1 and sum(self.unread) > self.BYTES_AHEAD:
            self._acknowledged()

    def drain(self):
        """Wait until every message sent has been received (then closing loses none)."""
        while self.unread:
            self._acknowledged()

    def _acknowledged(self):
        if not self.sock.recv(1):
            raise EOFError("the receiver has gone")
        self.unread.popleft()

    def receive(self):
        """The next message; EOFError when the sender has closed its end."""
        try:
            header, fds, flags, _ = socket.recv_fds(self.sock, 64, 1)
        except ConnectionResetError:       # the sender died with acknowledgements unread
            raise EOFError("the sender has gone") from None
        if not header or not fds or flags & (socket.MSG_TRUNC | socket.MSG_CTRUNC):
            for fd in fds:
                os.close(fd)
            if header and fds:
                raise FrontProcessError("a message from the front process was truncated")
            raise EOFError("the sender has gone")
        try:
            view = memoryview(mmap.mmap(fds[0], struct.unpack("<q", header)[0],
                                        flags=_MAP_FLAGS))
        finally:
            os.close(fds[0])
        n = struct.unpack_from("<q", view)[0]
        spans = struct.unpack_from(f"<{2 * n}q", view, 8)
        pieces = [view[at:at + size] for at, size in zip(spans[::2], spans[1::2])]
        obj, (groups, flat) = pickle.loads(pieces[0], buffers=pieces[1:])
        _filled(groups, flat)
        try:
            self.sock.send(b"k")
        except (BrokenPipeError, ConnectionResetError):
            pass                           # the sender has gone: the next receive says so
        return obj


#: The receiver's mapping: shared, its pages mapped in one go where Linux offers it.
_MAP_FLAGS = mmap.MAP_SHARED | getattr(mmap, "MAP_POPULATE", 0)


def _memory_file() -> int:
    """A descriptor of an unlinked file, in memory where the system has memfd_create."""
    if hasattr(os, "memfd_create"):
        return os.memfd_create("cncinterp-front", os.MFD_CLOEXEC)
    f = tempfile.TemporaryFile()
    fd = os.dup(f.fileno())
    f.close()
    return fd


def _write_all(fd, chunks):
    """Write the buffers ``chunks`` to ``fd`` in order (os.writev, as often as it takes)."""
    pending = [memoryview(c).cast("B") for c in chunks]
    limit = getattr(os, "IOV_MAX", None) or os.sysconf("SC_IOV_MAX")
    while pending:
        n = os.writev(fd, pending[:limit])
        while pending and n >= len(pending[0]):
            n -= len(pending[0])
            pending.pop(0)
        if n:
            pending[0] = pending[0][n:]
