"""CSV rows of fixed-point numbers, formatted by a compiled kernel: formatting text is the
costliest part of writing a CSV (benchmarks/plan_speed.py).

    write_rows(stream, vals, decimals)     # int64 (m, c); vals[i, j] * 10**-decimals[j]
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel

_PAIRS = np.array([ord(c) for i in range(100) for c in f"{i:02d}"], np.uint8)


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


@kernel(python=_format_rows_numpy)
def format_rows(vals, decimals, out, pairs):
    """Write the int64 matrix ``vals`` (m, c) as CSV rows into the uint8 buffer ``out``; the
    value v in column j stands for v * 10**-decimals[j]. Trailing fraction zeros are dropped.
    Returns the number of bytes written. Digits come two at a time from ``pairs`` (the
    200-byte table ``_PAIRS``: "00" to "99")."""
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


def write_rows(stream, vals, decimals):
    """Format the int64 matrix ``vals`` with ``format_rows`` and write it to ``stream``."""
    buf = np.empty(vals.size * 24, np.uint8)      # 24 bytes hold any int64 and its separator
    nbytes = format_rows(vals, decimals, buf, _PAIRS)
    stream.write(memoryview(buf)[:nbytes])      # no copy of the bytes


def time_decimals(period: float) -> int:
    """The fewest decimals (1 to 12) that write multiples of ``period`` (s) exactly."""
    for d in range(1, 13):
        if abs(period * 10**d - round(period * 10**d)) < 1e-9 * period * 10**d:
            return d
    return 12
