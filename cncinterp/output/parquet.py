"""Trajectories as Parquet (the optional extra ``cncinterp[parquet]``, pyarrow): the columns of
the trajectory CSV, compressed, with the CSV's ``#`` line as the file's key-value metadata.

    with atomic_output("part.parquet") as f:
        sink = ParquetSink(f)                  # TrajectoryWriter(sink, machine) writes to it
    info = parquet_info(path)                  # TrajectoryInfo, or None
    for block in parquet_blocks(path, ["t", "x", "y"]):   # float arrays (m, 3)
        ...

Values are the CSV's fixed-point numbers as doubles (counts x 10^-decimals), so a Parquet
trajectory equals its CSV to the printed resolution.
"""

from __future__ import annotations

import numpy as np

#: Compression of the column chunks.
COMPRESSION = "zstd"
#: Rows per row group (but the last): the writer keeps each group's metadata (some 14 KB)
#: until the footer, so groups of the planner's chunks (about 8000 rows) would make a
#: trajectory of days hold hundreds of MB; this many rows (15 MB of int64 for 15 columns)
#: keep both small.
ROW_GROUP_ROWS = 1 << 17


class ParquetMissing(RuntimeError):
    """pyarrow is not installed."""


def _pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise ParquetMissing("Parquet needs pyarrow: pip install 'cncinterp[parquet]'") \
            from None
    return pyarrow, pyarrow.parquet


def is_parquet_name(path) -> bool:
    """Whether ``path`` (str) names a Parquet file by its extension."""
    return str(path).lower().endswith((".parquet", ".pq"))


class ParquetSink:
    """A binary stream that ``TrajectoryWriter`` fills with row groups instead of CSV text."""

    def __init__(self, stream):
        self.pa, self.pq = _pyarrow()
        self.stream = stream
        self.writer = None
        self._held, self._n_held = [], 0      # rows of the next row group

    def start(self, columns, metadata: str):
        """Begin the file: ``columns`` names, ``metadata`` the CSV's ``#`` line."""
        pairs = dict(p.split("=", 1) for p in metadata.lstrip("#").split() if "=" in p)
        self.columns = list(columns)
        schema = self.pa.schema([(c, self.pa.int64() if c == "line" else self.pa.float64())
                                 for c in self.columns], metadata=pairs)
        floats = [c for c in self.columns if c != "line"]
        self.writer = self.pq.ParquetWriter(self.stream, schema, compression=COMPRESSION,
                                            use_dictionary=["line"],
                                            use_byte_stream_split=floats)

    def write_rows(self, vals, decimals):
        """The fixed-point int64 matrix ``vals`` (m, c) and its column ``decimals``, as
        ``rows.write_rows`` takes them, as columns of doubles (and the int64 ``line``): a
        row group is written once ``ROW_GROUP_ROWS`` rows are held."""
        arrays = [self.pa.array(vals[:, j]) if c == "line" else
                  self.pa.array(vals[:, j] / 10.0 ** int(decimals[j]))
                  for j, c in enumerate(self.columns)]
        self._held.append(self.pa.record_batch(arrays, names=self.columns))
        self._n_held += len(vals)
        if self._n_held >= ROW_GROUP_ROWS:
            self._write_group()

    def _write_group(self):
        """One row group of the rows held (their batches, not joined into one first)."""
        table = self.pa.Table.from_batches(self._held)
        self.writer.write_table(table, row_group_size=self._n_held)
        self._held, self._n_held = [], 0

    def close(self):
        """Write the rows held and the footer (the file is not readable before)."""
        if self.writer is not None:
            if self._held:
                self._write_group()
            self.writer.close()


def parquet_info(path):
    """The ``TrajectoryInfo`` of a Parquet trajectory's metadata (None if it has none)."""
    from .reader import parse_metadata

    _, pq = _pyarrow()
    meta = pq.ParquetFile(path).schema_arrow.metadata or {}
    if b"servo_period" not in meta:
        return None
    line = "# " + " ".join(f"{k.decode()}={v.decode()}" for k, v in meta.items())
    return parse_metadata(line.encode())


def parquet_columns(path) -> list:
    """The column names of a Parquet trajectory."""
    _, pq = _pyarrow()
    return list(pq.ParquetFile(path).schema_arrow.names)


def parquet_blocks(path, columns, rows=65536):
    """Yield float arrays (m, len(columns)) of ``columns``, ``rows`` at a time."""
    _, pq = _pyarrow()
    for batch in pq.ParquetFile(path).iter_batches(batch_size=rows, columns=list(columns)):
        yield np.column_stack([batch.column(c).to_numpy().astype(float) for c in columns])


class ParquetLines:
    """A Parquet trajectory read as the lines of its CSV (header, ``#`` line, rows), text
    exactly as ``plan`` writes it, so every CSV reader takes Parquet alike. Rows are formatted
    a block at a time: memory stays flat."""

    def __init__(self, path, rows=65536):
        from .reader import TrajectoryFormatError
        from .rows import time_decimals
        from .trajectory import ACC_DECIMALS, VEL_DECIMALS, metadata_line

        self.path = path
        self.rows = rows
        self.info = parquet_info(path)
        if self.info is None:
            raise TrajectoryFormatError(1, "a Parquet trajectory needs the metadata plan "
                                           "writes (servo_period, axes, limits, resolution)")
        self.columns = parquet_columns(path)
        pdec = int(round(-np.log10(self.info.resolution)))
        special = {"t": time_decimals(self.info.servo_period), "line": 0}
        special.update({f"v{a}": VEL_DECIMALS for a in self.info.axes})
        special.update({f"a{a}": ACC_DECIMALS for a in self.info.axes})
        self.decimals = np.array([special.get(c, pdec) for c in self.columns], np.int64)
        self.head = [(",".join(self.columns) + "\n").encode(),
                     metadata_line(self.info, self.info.resolution).encode()]
        self.body = self._body()

    def _body(self):
        from .rows import DIGIT_PAIRS, format_rows

        for block in parquet_blocks(self.path, self.columns, self.rows):
            vals = np.rint(block * 10.0 ** self.decimals).astype(np.int64)
            buf = np.empty(vals.size * 24, np.uint8)
            text = buf[:format_rows(vals, self.decimals, buf, DIGIT_PAIRS)].tobytes()
            yield from text.splitlines(keepends=True)

    def readline(self):
        if self.head:
            return self.head.pop(0)
        return next(self.body, b"")

    def __iter__(self):
        while line := self.readline():
            yield line

    def close(self):
        self.body.close()
