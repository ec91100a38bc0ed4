import io
import os
import threading
from decimal import Decimal

import numpy as np
import pytest

from cncinterp import jit
from cncinterp.machine.config import preset
from cncinterp.output import DIGIT_PAIRS, TrajectoryFormatError, TrajectoryWriter, atomic_output, \
    coarsest_resolution, format_rows, parse_metadata, position_decimals, position_resolution, \
    read_metadata, read_trajectory, write_rows
from cncinterp.output.rows import RowStream
from cncinterp.pipeline.planner import plan_program


def test_format_rows_matches_exact_decimal_text():
    rng = np.random.default_rng(1)
    vals = rng.integers(-10**15, 10**15, size=(500, 4))
    vals[:20] = 0
    vals[20:40] = rng.integers(-20, 20, size=(20, 4))
    decimals = np.array([0, 3, 10, 12])
    buf = np.empty(vals.size * 24, np.uint8)
    n = format_rows(vals, decimals, buf, DIGIT_PAIRS)
    rows = buf[:n].tobytes().decode().splitlines()
    for row, ints in zip(rows, vals, strict=False):
        for text, v, d in zip(row.split(","), ints, decimals, strict=False):
            assert Decimal(text) == Decimal(int(v)).scaleb(-int(d))
            assert not (("." in text) and text.endswith("0"))     # no trailing zeros


def test_the_numpy_twins_give_the_kernels_bytes_and_numbers():
    """The Python phase (jit.py) runs numpy twins of the CSV kernels: the same results as the
    compiled kernels on random rows (zeros, negatives, 0 to 12 decimals, 1 to 19 digits)."""
    from cncinterp.output.rows import _format_rows_numpy
    from cncinterp.output.trajectory import _rows, _rows_numpy

    rng = np.random.default_rng(3)
    for trial in range(200):
        m, c = int(rng.integers(0, 30)), int(rng.integers(1, 15))
        vals = rng.integers(-10 ** int(rng.integers(0, 19)), 10**18, size=(m, c))
        vals[rng.random((m, c)) < 0.2] = 0
        decimals = rng.integers(0, 13, size=c)
        bufs = [np.zeros(vals.size * 24, np.uint8) for _ in range(2)]
        n = [f(vals, decimals, b, DIGIT_PAIRS) for f, b in zip((format_rows, _format_rows_numpy),
                                                          bufs, strict=True)]
        assert n[0] == n[1] and bufs[0][:n[0]].tobytes() == bufs[1][:n[1]].tobytes()
        n_axes, period, q = 1 + trial % 3, (4e-5, 1e-3, 1 / 3000)[trial % 3], 1e-10
        pos = np.cumsum(rng.normal(0, 1e-3, (m + 1, n_axes)), axis=0) + rng.random(n_axes)
        out = []
        for f in (_rows, _rows_numpy):
            vals = np.zeros((m + 1 if trial % 4 else 0, 2 + 4 * n_axes), np.int64)
            peaks = np.full(n_axes, 0.5), np.full(n_axes, 3.0)
            got = f(pos, q, np.rint(pos[0] / q).astype(np.int64) - 3, np.full(n_axes, 2),
                    q / period, q / period**2, *peaks, vals, 7, 4, period, 1e5,
                    trial % 2 == 0, np.arange(m + 1), 1e6, 1e3, 1e10)
            out.append((vals, *peaks, *got))
        assert all(np.array_equal(x, y) for x, y in zip(*out, strict=True))


def test_position_resolution_is_fine_enough_for_the_acceleration_limit():
    m = preset()
    q = 10.0 ** -position_decimals(m)
    assert 2 * q / m.servo_period**2 <= 1e-4 * m.amax.min()


def test_increments_sum_exactly_to_positions_over_a_long_run():
    m = preset("table5.1")
    buf = io.BytesIO()
    w = TrajectoryWriter(buf, m)
    rng = np.random.default_rng(2)
    steps = np.cumsum(rng.normal(0, 1e-3, size=(50_000, 2)), axis=0) + 123.456789
    for chunk in np.array_split(steps, 7):
        w.write(chunk, np.ones(len(chunk), np.int64))
    rows = buf.getvalue().decode().splitlines()
    header = rows[0].split(",")
    ix, idx = header.index("x"), header.index("dx")
    assert rows[1].startswith("# servo_period=")
    x = [Decimal(r.split(",")[ix]) for r in rows[2:]]
    dx = [Decimal(r.split(",")[idx]) for r in rows[2:]]
    total = x[0]
    for d, xi in zip(dx[1:], x[1:], strict=False):
        total += d
        assert total == xi
    assert w.summary()["samples"] == 50_000


def test_atomic_output_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError):
        with atomic_output(target) as f:
            f.write(b"partial")
            raise RuntimeError("bad program")
    assert list(tmp_path.iterdir()) == []
    with atomic_output(target) as f:
        f.write(b"done")
    assert target.read_bytes() == b"done"


def test_atomic_output_gets_an_ordinary_file_mode(tmp_path):
    import os

    from cncinterp.output import atomic_output
    umask = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "f.csv") as f:
            f.write(b"x\n")
    finally:
        os.umask(umask)
    assert (tmp_path / "f.csv").stat().st_mode & 0o777 == 0o644


def test_atomic_output_writes_devices_in_place_and_follows_links(tmp_path):
    import os

    from cncinterp.output import atomic_output
    with atomic_output("/dev/null") as f:
        f.write(b"x\n")
    assert not os.path.isfile("/dev/null")          # still the device, not a new file
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    with atomic_output(link) as f:
        f.write(b"new\n")
    assert link.is_symlink() and target.read_text() == "new\n"


def test_position_resolution_finds_the_rounding_step():
    rng = np.random.default_rng(3)
    pos = np.cumsum(rng.normal(0.0, 0.01, (200, 2)), axis=0) + 100.0
    for q, d in ((1e-6, 6), (1e-10, 10), (5e-4, 4)):
        got = position_resolution(np.round(pos / q) * q)
        assert got == pytest.approx(q, rel=1e-9)
    assert position_resolution(np.zeros((5, 2))) is None
    assert position_resolution(np.full((5, 2), 2.5)) is None


def _csv_rows(xy, period=4e-5):
    return [f"{i * period:.5f},{x},{y},0,0,0,0,0,0,1\n".encode() for i, (x, y) in
            enumerate(xy)]


def test_reader_refuses_coarse_positions_at_the_first_move(monkeypatch):
    import cncinterp.output.reader as output
    monkeypatch.setattr(output, "READ_BLOCK", 4)
    header = b"t,x,y,dx,dy,vx,vy,ax,ay,line\n"
    still = [(0.0, 0.0)] * 6
    coarse = still + [(round(1e-3 * i**2 + 1e-6 * i, 6), 0.0) for i in range(1, 30)]
    with pytest.raises(TrajectoryFormatError) as err:
        list(read_trajectory(_csv_rows(coarse), header, 4e-5, 1e-8))
    assert err.value.line == 8 and "rounded to 1e-06 mm" in err.value.message
    assert "1e-08 mm or finer" in err.value.message
    fine = still + [(round(1e-3 * i**2 + 1e-8 * i, 8), 0.0) for i in range(1, 30)]
    assert len(np.concatenate([xy for _, xy in read_trajectory(_csv_rows(fine), header,
                                                               4e-5, 1e-8)])) == 35
    assert coarsest_resolution(preset("table3.2")) == pytest.approx(1e-8)


def test_trajectory_csv_records_what_it_was_planned_for():
    """Issue 12: a ``# key=value`` line after the header, read back exactly; the rows are
    read with or without it, and their line numbers count it."""
    m = preset("table3.2")
    buf = io.BytesIO()
    w = TrajectoryWriter(buf, m)
    w.write(np.column_stack([np.arange(5) * 1e-3, np.zeros(5)]), np.ones(5, np.int64))
    header, second, *rows = buf.getvalue().splitlines(keepends=True)
    info = parse_metadata(second)
    assert info.servo_period == m.servo_period and info.axes == m.axes
    assert np.array_equal(info.vmax, m.vmax) and np.array_equal(info.amax, m.amax)
    assert info.resolution == 10.0 ** -position_decimals(m)
    assert info.disagreements(m) == []
    assert info.disagreements(preset("table5.1"))[0].startswith("x vmax 200 mm/s, not")
    got, rest = read_metadata([second, *rows])
    assert got.disagreements(m) == [] and got.resolution == info.resolution
    with_line = np.concatenate([xy for _, xy in read_trajectory(rest, header, 4e-5)])
    without = np.concatenate([xy for _, xy in read_trajectory(rows, header, 4e-5)])
    assert np.array_equal(with_line, without) and len(without) == 5
    assert read_metadata(rows)[0] is None
    bad = rows[:2] + [b"0.00008,abc,0,0,0,0,0,0,0\n"]
    with pytest.raises(TrajectoryFormatError) as err:
        list(read_trajectory([second, *bad], header, 4e-5))
    assert err.value.line == 5
    with pytest.raises(TrajectoryFormatError, match="servo_period"):
        parse_metadata(b"# axes=x,y vmax=1,1 amax=1,1 resolution=1e-6\n")


def test_parquet_round_trip_equals_the_csv_to_its_resolution(tmp_path):
    """Issue 12: -o part.parquet has the CSV's columns and # line; read back, as values and as
    the CSV's text, it equals the CSV."""
    pytest.importorskip("pyarrow")
    from click.testing import CliRunner

    from cncinterp.cli import main
    from cncinterp.output.parquet import ParquetLines, parquet_blocks, parquet_columns, \
        parquet_info

    from .conftest import SAMPLES
    csv, pq = tmp_path / "t.csv", tmp_path / "t.parquet"
    for out in (csv, pq):
        r = CliRunner().invoke(main, ["plan", str(SAMPLES / "circle.nc"), "--preset",
                                      "table3.2", "-q", "-o", str(out)])
        assert r.exit_code == 0, r.output
    header = csv.read_text().splitlines()[0].split(",")
    assert parquet_columns(pq) == header and pq.stat().st_size < 0.6 * csv.stat().st_size
    assert parquet_info(pq).disagreements(preset("table3.2")) == []
    data = np.loadtxt(csv, delimiter=",", skiprows=2)
    back = np.concatenate(list(parquet_blocks(pq, header, rows=1000)))
    decimals = [int(-np.log10(parquet_info(pq).resolution))] * len(header)
    np.testing.assert_allclose(back, data, rtol=0, atol=0.5 * 10.0 ** -min(decimals))
    lines = ParquetLines(pq, rows=777)
    assert b"".join(iter(lines)) == csv.read_bytes()



def test_parquet_row_groups_gather_the_chunks(tmp_path, monkeypatch):
    """The writer keeps each row group's metadata until the footer: groups gather chunks up
    to ROW_GROUP_ROWS rows, so that a long trajectory holds few of them; the rows are those
    written, in order."""
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    import cncinterp.output.parquet as parquet

    monkeypatch.setattr(parquet, "ROW_GROUP_ROWS", 2500)
    path = tmp_path / "t.parquet"
    rows = np.arange(7000 * 3, dtype=np.int64).reshape(7000, 3)
    with open(path, "wb") as f:
        sink = parquet.ParquetSink(f)
        sink.start(["t", "x", "line"], "# servo_period=0.001")
        for k in range(0, 7000, 1000):
            sink.write_rows(rows[k:k + 1000], np.array([3, 6, 0]))
        sink.close()
    meta = pq.ParquetFile(path).metadata
    assert [meta.row_group(i).num_rows for i in range(meta.num_row_groups)] == [3000, 3000,
                                                                                 1000]
    back = np.concatenate(list(parquet.parquet_blocks(path, ["t", "x", "line"])))
    np.testing.assert_array_equal(back, rows / [1e3, 1e6, 1])


class _Chunks(io.BytesIO):
    """A stream that records the thread of each write and can fail at the ``fail_at``-th."""

    def __init__(self, fail_at=None):
        super().__init__()
        self.fail_at, self.writes, self.threads = fail_at, 0, set()

    def write(self, data):
        self.writes += 1
        self.threads.add(threading.current_thread().name)
        if self.writes == self.fail_at:
            raise OSError(28, "No space left on device")
        return super().write(data)


def _random_rows(seed, chunks):
    rng = np.random.default_rng(seed)
    return [rng.integers(-10**12, 10**12, size=(int(rng.integers(1, 300)), 5))
            for _ in range(chunks)]


def _threaded(stream):
    rows = RowStream(stream, np.array([0, 3, 6, 10, 12]))
    rows._cpus = 2                                  # as on a machine of two CPUs or more
    return rows


def test_row_stream_writes_the_same_bytes_in_order_from_its_thread():
    decimals = np.array([0, 3, 6, 10, 12])
    chunks = _random_rows(3, 40)
    direct = io.BytesIO()
    for vals in chunks:
        write_rows(direct, vals, decimals)
    stream = _Chunks()
    rows = _threaded(stream)
    for vals in chunks:
        rows.write(vals)
    rows.close()
    assert stream.getvalue() == direct.getvalue()
    assert stream.threads == {"cncinterp-rows"}
    assert not any(t.name == "cncinterp-rows" for t in threading.enumerate())


def test_row_stream_raises_the_threads_write_error_and_drops_on_abandon():
    chunks = _random_rows(4, 10)
    rows = _threaded(_Chunks(fail_at=3))
    with pytest.raises(OSError, match="No space left"):
        for vals in chunks:
            rows.write(vals)
        rows.close()
    rows.close(abandon=True)                        # the caller's cleanup: no second error
    abandoned = _threaded(stream := _Chunks())
    abandoned.write(chunks[0])
    abandoned.close(abandon=True)
    assert stream.writes <= 1 and not any(t.name == "cncinterp-rows"
                                          for t in threading.enumerate())


def test_row_stream_writes_in_the_callers_thread_on_one_cpu_or_as_python(monkeypatch):
    stream = _Chunks()
    one = RowStream(stream, np.array([0, 3, 6, 10, 12]))
    one._cpus = 1
    one.write(_random_rows(5, 1)[0])
    assert stream.threads == {threading.current_thread().name}
    monkeypatch.setattr(jit._State, "compiled", False)
    python = _threaded(stream := _Chunks())
    python.write(np.zeros((2, 5), np.int64))
    assert stream.threads == {threading.current_thread().name} and python._thread is None


def test_a_plan_whose_stream_fails_raises_the_error_and_leaves_no_thread(tmp_path):
    m = preset("table5.1")
    text = "G21 G90 G17\nG1 X5 Y3 F3000\nG1 X40 Y-7\nG1 X0 Y0\nM2\n"
    failing = _Chunks(fail_at=3)
    with pytest.raises(OSError, match="No space left"):
        plan_program(list(enumerate(text.splitlines(), 1)), m, failing)
    if len(os.sched_getaffinity(0)) > 1:
        assert "cncinterp-rows" in failing.threads   # the rows went through the thread
    assert not any(t.name == "cncinterp-rows" for t in threading.enumerate())
    whole = io.BytesIO()
    plan_program(list(enumerate(text.splitlines(), 1)), m, whole)
    assert whole.getvalue().count(b"\n") > 2000    # the same program, written whole
