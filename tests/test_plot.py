"""Plots: streaming reductions (envelope, stride) against brute force, flat memory, limits
from the file or named, Z drawn."""

import tracemalloc

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from cncinterp.cli import main
from cncinterp.analysis.plot import Envelope, Stride, _scan

from .conftest import SAMPLES


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 3000), cuts=st.lists(st.integers(0, 3000), max_size=6),
       bins=st.integers(2, 50), points=st.integers(2, 80))
def test_envelope_and_stride_are_brute_force_and_independent_of_blocks(n, cuts, bins,
                                                                       points):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-3
    v = rng.normal(size=(n, 2))
    env, stride = Envelope(bins), Stride(points)
    edges = [0, *sorted(c for c in cuts if c < n), n]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        env.add(t[a:b], v[a:b])
        stride.add(v[a:b])
    bt, lo, hi = env.arrays()
    w = env.width
    assert len(bt) <= bins and (w == 1 or -(-n // (w // 2)) > bins)
    for j in range(len(bt)):
        run = v[j * w:(j + 1) * w]
        assert bt[j] == t[j * w]
        np.testing.assert_array_equal(lo[j], run.min(axis=0))
        np.testing.assert_array_equal(hi[j], run.max(axis=0))
    kept = stride.array()
    assert len(kept) <= points
    np.testing.assert_array_equal(kept, v[::stride.step])


def _long_csv(path, rows):
    t = np.arange(rows) * 4e-5
    x = np.sin(t)
    with open(path, "w") as f:
        f.write("t,x,y,dx,dy,vx,vy,ax,ay,line\n# servo_period=4e-05 axes=x,y vmax=100.0,100.0 "
                "amax=1000.0,1000.0 resolution=1e-10\n")
        np.savetxt(f, np.column_stack([t, x, x, x, x, x, x, x, x, np.ones(rows)]),
                   delimiter=",", fmt="%.6g")


def test_scan_memory_does_not_grow_with_the_file(tmp_path, monkeypatch):
    import cncinterp.output.reader as reader
    monkeypatch.setattr(reader, "READ_BLOCK", 4096)
    peaks = []
    for rows in (40000, 160000):
        path = tmp_path / f"t{rows}.csv"
        _long_csv(path, rows)
        tracemalloc.start()
        _, info, reduced = _scan(path)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert info.vmax[0] == 100.0 and len(reduced.path.array()) <= 20000
    assert peaks[1] < 1.3 * peaks[0]


def test_plot_says_whose_limits_it_draws_and_draws_z(tmp_path):
    traj, old = tmp_path / "t.csv", tmp_path / "old.csv"
    r = CliRunner().invoke(main, ["plan", "-", "--machine", str(SAMPLES / "mill3.toml"), "-q",
                                  "-o", str(traj)], input="G1 X1 Y1 Z-1 F600\nM2\n")
    assert r.exit_code == 0, r.output
    lines = traj.read_text().splitlines(keepends=True)
    old.write_text(lines[0] + "".join(lines[2:]))
    runs = {}
    for name, args in (("file", [str(traj)]), ("old", [str(old)]),
                       ("other", [str(traj), "--preset", "table3.2", "--machine",
                                  str(SAMPLES / "table3.2.toml")])):
        out = tmp_path / f"{name}.svg"
        r = CliRunner().invoke(main, ["plot", *args, "-o", str(out)])
        assert r.exit_code == 0, r.output
        runs[name] = (out.read_text(), r.stderr)
    assert "(from the file)" in runs["file"][0] and "vz, limit" in runs["file"][0]
    assert "(preset table5.1-xyz)" in runs["old"][0]
    assert "from the file" not in runs["old"][0]
    assert runs["other"][1].startswith(f"{traj}: warning: the file was planned for")
    assert runs["file"][1] == ""


@pytest.mark.parametrize("bad", ["t,x,y,dx,dy,vx,vy,ax,ay,line\n0,0,0,0,0,0,0,0,0,1\nx\n"])
def test_plot_names_the_bad_line(tmp_path, bad):
    csv = tmp_path / "bad.csv"
    csv.write_text(bad)
    r = CliRunner().invoke(main, ["plot", str(csv), "-o", str(tmp_path / "p.png")])
    assert r.exit_code == 2 and r.stderr.startswith(f"{csv}:3:")
