"""The errors CSV of ``cncinterp simulate``: one row per servo tick, mm, s and A.

    writer = ErrorsWriter(stream, period)
    writer.write(cols)                     # the simulator's columns (SI) of a block
"""

from __future__ import annotations

import numpy as np

from .rows import time_decimals, write_rows


#: Columns of the errors CSV written by ``cncinterp simulate``.
ERROR_COLUMNS = ("t", "x_ref", "y_ref", "x", "y", "e_x", "e_y", "e_contour", "e_tangential",
                 "i_x", "i_y", "saturation")
#: Decimals of lengths (mm) and currents (A) in the errors CSV: 0.1 nm and 1 uA.
ERROR_MM_DECIMALS = 7
CURRENT_DECIMALS = 6


class ErrorsWriter:
    """Streams the simulation's rows as CSV to the binary ``stream`` (None: nothing written).
    Input columns are SI (m, A) as ``simulate.Simulator`` produces them; rows are mm, s, A."""

    def __init__(self, stream, period):
        self.stream = stream
        self.tdec = time_decimals(period)
        self.period = period
        d = [self.tdec] + [ERROR_MM_DECIMALS] * 8 + [CURRENT_DECIMALS] * 2 + [0]
        self.decimals = np.array(d, np.int64)
        self.rows = 0
        if stream is not None:
            stream.write((",".join(ERROR_COLUMNS) + "\n").encode())

    def write(self, cols):
        m = len(cols["t"])
        self.rows += m
        if self.stream is None or m == 0:
            return
        mm = 1e3 * 10.0**ERROR_MM_DECIMALS
        vals = np.empty((m, len(ERROR_COLUMNS)), np.int64)
        vals[:, 0] = np.rint(cols["t"] * 10.0**self.tdec)
        vals[:, 1:3] = np.rint(cols["ref"] * mm)
        vals[:, 3:5] = np.rint(cols["pos"] * mm)
        vals[:, 5:7] = np.rint(cols["e"] * mm)
        vals[:, 7] = np.rint(cols["e_contour"] * mm)
        vals[:, 8] = np.rint(cols["e_tangential"] * mm)
        vals[:, 9:11] = np.rint(cols["current"] * 10.0**CURRENT_DECIMALS)
        vals[:, 11] = cols["sat"]
        write_rows(self.stream, vals, self.decimals)
