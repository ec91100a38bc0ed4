"""CSV rows of fixed-point numbers, formatted by a compiled kernel: formatting text is the
costliest part of writing a CSV (benchmarks/plan_speed.py).

    write_rows(stream, vals, decimals)     # int64 (m, c); vals[i, j] * 10**-decimals[j]
    rows = RowStream(stream, decimals)     # the same, formatted and written by a thread
    rows.write(vals); rows.close()         # (once the kernels run compiled, on 2+ CPUs)
"""

from __future__ import annotations

import os
import queue
import signal
import threading

import numpy as np

from .. import jit
from ..jit import kernel

#: The digits "00" to "99" as 200 ASCII bytes: ``format_rows`` writes two digits at a time.
DIGIT_PAIRS = np.array([ord(c) for i in range(100) for c in f"{i:02d}"], np.uint8)


def _format_rows_numpy(vals, decimals, out, pairs):
    """``format_rows`` in numpy (the same bytes) for the kernels' Python phase (jit.py): each
    value gets k + 3 slots (sign, digits k-1 .. d, '.', digits d-1 .. 0, separator), and the
    slots kept are written in order: a digit q where zeros <= q < max(digits, d + 1) (zeros:
    the fraction's trailing zeros), the '.' unless the fraction is all zeros."""
    m, c = vals.shape
    a = np.abs(vals)
    dec = np.asarray(decimals, np.int64)
    half = (max(len(str(int(a.max()))) if a.size else 1, int(dec.max(initial=0)) + 1) + 1) // 2
    k = 2 * half                                        # digits per value, two at a time
    two = a[:, :, None] // 100 ** np.arange(half, dtype=np.int64) % 100
    digits = np.asarray(pairs).reshape(100, 2)[two][..., ::-1].reshape(m, c, k)  # digit q
    nonzero = digits != 48
    ndig = np.where(a == 0, 0, k - np.argmax(nonzero[:, :, ::-1], axis=2))
    zeros = np.where(a == 0, dec, np.minimum(np.argmax(nonzero, axis=2), dec))
    slot = np.arange(k + 3)
    point = (k + 1 - dec)[:, None]                      # (c, 1): the '.' slot
    q = np.where(slot < point, k - slot, k + 1 - slot)  # (c, k + 3): digit at each slot
    chars = np.take_along_axis(digits, np.clip(q, 0, k - 1)[None], axis=2)
    chars[:, :, 0] = 45
    chars[:, slot == point] = 46
    chars[:, :, k + 2] = 44
    chars[:, -1, k + 2] = 10
    q[slot == point] = dec - 1                          # kept iff zeros <= d - 1
    q[:, k + 2] = dec                                   # the separator: always kept
    keep = (zeros[:, :, None] <= q) & (q < np.maximum(ndig, dec + 1)[:, :, None])
    keep[:, :, 0] = vals < 0
    text = chars[keep]
    out[:len(text)] = text
    return len(text)


@kernel(python=_format_rows_numpy, nogil=True)
def format_rows(vals, decimals, out, pairs):
    """Write the int64 matrix ``vals`` (m, c) as CSV rows into the uint8 buffer ``out``; the
    value v in column j stands for v * 10**-decimals[j]. Trailing fraction zeros are dropped.
    Returns the number of bytes written. Digits come two at a time from ``pairs`` (the
    200-byte table ``DIGIT_PAIRS``: "00" to "99")."""
    m, c = vals.shape
    digits = np.empty(24, np.uint8)
    p = 0
    for i in range(m):
        for j in range(c):
            v = vals[i, j]
            sep = 44 if j < c - 1 else 10
            if v == 0:
                out[p] = 48
                out[p + 1] = sep
                p += 2
                continue
            d = decimals[j]
            if v < 0:
                out[p] = 45            # '-'
                p += 1
                v = -v
            k = 0                      # digits[0] is the least significant
            while v >= 100:
                r = (v % 100) * 2
                v //= 100
                digits[k] = pairs[r + 1]
                digits[k + 1] = pairs[r]
                k += 2
            if v >= 10:
                digits[k] = pairs[2 * v + 1]
                digits[k + 1] = pairs[2 * v]
                k += 2
            else:
                digits[k] = 48 + v
                k += 1
            while k <= d:              # at least one digit before the point
                digits[k] = 48
                k += 1
            z = 0                      # trailing zeros of the fraction
            while z < d and digits[z] == 48:
                z += 1
            for q in range(k - 1, d - 1, -1):
                out[p] = digits[q]
                p += 1
            if z < d:
                out[p] = 46            # '.'
                p += 1
                for q in range(d - 1, z - 1, -1):
                    out[p] = digits[q]
                    p += 1
            out[p] = sep
            p += 1
    return p


def write_rows(stream, vals, decimals, formatter=format_rows):
    """Format the int64 matrix ``vals`` with ``format_rows`` (or its compiled ``formatter``)
    and write it to ``stream``."""
    buf = np.empty(vals.size * 24, np.uint8)      # 24 bytes hold any int64 and its separator
    nbytes = formatter(vals, decimals, buf, DIGIT_PAIRS)
    stream.write(memoryview(buf)[:nbytes])      # no copy of the bytes


def time_decimals(period: float) -> int:
    """The fewest decimals (1 to 12) that write multiples of ``period`` (s) exactly."""
    for d in range(1, 13):
        if abs(period * 10**d - round(period * 10**d)) < 1e-9 * period * 10**d:
            return d
    return 12


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity where the system tells it)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


class RowStream:
    """``write_rows`` to ``stream`` with the ``decimals`` of each column, in a thread of its
    own once the kernels run compiled (``format_rows`` releases the GIL, and so do the
    stream's writes), where this process may run on two CPUs or more: the text then takes
    no time of the thread that plans. The rows reach ``stream`` in order; ``close()`` waits
    for the last of them and raises what the thread met (an OSError of the stream, or what a
    stream's write raised): ``write`` raises it too, again on each call, as rows were lost;
    ``close(abandon=True)``, on an error of the caller's, drops the rows not yet written.
    At most ``DEPTH`` chunks wait for the thread."""

    DEPTH = 2

    def __init__(self, stream, decimals):
        self.stream = stream
        self.decimals = decimals
        self._thread = None
        self._queue = None
        self._error = None
        self._abandon = False
        self._cpus = usable_cpus()

    def write(self, vals):
        """Write the int64 rows ``vals`` (m, c): now, or queued for the thread."""
        if self._error is not None:
            raise self._error
        if self._thread is None:
            if self._cpus < 2 or not jit.compiled():
                write_rows(self.stream, vals, self.decimals)
                return
            self._queue = queue.Queue(self.DEPTH)
            self._thread = threading.Thread(target=self._run, name="cncinterp-rows",
                                            daemon=True)
            self._thread.start()
        self._queue.put(vals)

    def close(self, abandon=False):
        """Wait for the thread to write what is queued (``abandon``: to drop it); raise its
        error unless abandoning."""
        if self._thread is not None:
            self._abandon = abandon
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        if self._error is not None and not abandon:
            error, self._error = self._error, None
            raise error

    def _run(self):
        if hasattr(signal, "pthread_sigmask"):   # signals go to the main thread, which acts
            signal.pthread_sigmask(signal.SIG_BLOCK, signal.valid_signals())
        while (vals := self._queue.get()) is not None:
            if self._error is None and not self._abandon:
                try:                            # numba's kernel: no Python phase here
                    write_rows(self.stream, vals, self.decimals, format_rows.dispatcher)
                except BaseException as e:      # noqa: BLE001 (handed to the caller)
                    self._error = e
