"""Kernels run as Python first, compiled later (cncinterp/jit.py): the same bits either way,
the switch rules, and a short program's plan without numba."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from itertools import islice

import numpy as np
import pytest

from cncinterp import jit
from cncinterp.machine.config import load_machine, preset
from cncinterp.program.interpreter import read_lines

from .conftest import DATA, SAMPLES
from .test_byte_identity import csv_hash


@pytest.fixture
def python_kernels(monkeypatch):
    """Every kernel run as Python, whatever the budget."""
    monkeypatch.setattr(jit._State, "compiled", False)
    monkeypatch.setattr(jit._State, "pinned", True)


SMALL = [(p.name, 0.0) for p in sorted(SAMPLES.glob("*.nc")) if p.name != "hsm_pocket.nc"] + \
    [("corner.nc", 0.02)]


@pytest.mark.parametrize("name,tolerance", SMALL)
def test_python_kernels_write_the_golden_bytes(python_kernels, name, tolerance):
    golden = json.loads((DATA / "byte_identity.json").read_text())["hashes"]
    key = f"samples/{name}" + ("@0.02" if tolerance else "")
    assert csv_hash(SAMPLES / name, preset, tolerance, None) == golden[key]
    assert not jit.compiled()


def _hsm_head(tmp_path, lines):
    """The first ``lines`` lines of samples/hsm_pocket.nc, then M2."""
    with open(SAMPLES / "hsm_pocket.nc", "rb") as f:
        head = [text for _, text in islice(read_lines(f, "hsm"), lines)]
    path = tmp_path / "head.nc"
    path.write_text("\n".join(head + ["M2"]) + "\n")
    return path


def test_python_and_compiled_kernels_agree_on_a_cam_program_with_a_band(tmp_path, monkeypatch):
    """Every kernel of the band, the corners and the Parabola: 20 lines of hsm_pocket at
    0.02 mm."""
    python, compiled = _hashes_both_ways(_hsm_head(tmp_path, 20), 0.02, monkeypatch)
    assert python == compiled


def test_python_and_compiled_kernels_agree_on_two_axes_in_conflict(tmp_path, monkeypatch):
    """630 lines of hsm_pocket at 0 mm reach the feedrate's ray search at exact corners
    (_best_ray), whose np.exp and np.log of a scalar (numpy's SIMD routines) gave the Python
    phase other sample times than numba's libm: the CLI's output depended on when the
    budget ran out."""
    python, compiled = _hashes_both_ways(_hsm_head(tmp_path, 630), 0.0, monkeypatch)
    assert python == compiled


def _hashes_both_ways(path, tolerance, monkeypatch):
    """The CSV hashes of ``path`` planned on samples/mill3.toml at ``tolerance`` (mm) with
    every kernel run as Python, then compiled."""
    mill = lambda: load_machine(SAMPLES / "mill3.toml")  # noqa: E731
    monkeypatch.setattr(jit._State, "pinned", True)
    hashes = []
    for compiled in (False, True):
        monkeypatch.setattr(jit._State, "compiled", compiled)
        hashes.append(csv_hash(path, mill, tolerance, None))
    return hashes


@pytest.fixture
def fresh_state(monkeypatch):
    """Nothing pinned, no budget spent, numba not yet used, its cache warm:
    ``python_first()`` may start the Python phase, with the warm budget."""
    for name, value in (("pinned", False), ("compiled", True), ("spent", 0.0),
                        ("numba", False), ("budget", jit.BUDGET_S), ("cold", False)):
        monkeypatch.setattr(jit._State, name, value)
    monkeypatch.setattr(jit, "cold_budget", lambda: jit.BUDGET_S)


@jit.kernel
def _double_sum(x):
    """Twice the sum of ``x`` (a loop, so both modes add in the same order)."""
    acc = 0.0
    for v in x:
        acc += v
    return _twice(acc)


@jit.kernel
def _twice(v):
    return 2.0 * v


@jit.kernel
def _running_sum(x, out):
    """Adds x[0] + ... + x[i] onto out[i] in place (a restart must find ``out`` put back);
    returns the sum."""
    acc = 0.0
    for i in range(len(x)):
        acc += x[i]
        out[i] += acc
    return acc


def test_the_python_phase_lasts_until_its_budget_is_spent(fresh_state, monkeypatch):
    jit.python_first()
    assert not jit.compiled()
    assert _double_sum(np.arange(3.0)) == 6.0
    assert not jit.compiled() and 0.0 < jit._State.spent < jit.BUDGET_S
    monkeypatch.setattr(jit._State, "spent", jit.BUDGET_S)
    assert _double_sum(np.arange(4.0)) == 12.0              # compiled, nested call included
    assert jit.compiled() and jit._State.numba
    jit.python_first()                                        # numba's start-up is paid
    assert jit.compiled()


def test_a_call_that_runs_over_the_budget_is_redone_compiled(fresh_state, monkeypatch):
    """The timer stops the Python loop (seconds of it) after 0.05 s of CPU; ``out`` is put
    back before the compiled run, which adds onto it once."""
    monkeypatch.setattr(jit, "BUDGET_S", 0.05)
    jit.python_first()
    x = np.arange(6e6) / 7.0
    out = np.ones_like(x)
    total = _running_sum(x, out)
    assert jit.compiled() and not jit._State.armed and jit._State.depth == 0
    assert jit._State.spent < 0.5                            # not the Python loop's seconds
    assert np.array_equal(out, 1.0 + np.cumsum(x)) and total == np.cumsum(x)[-1]


@jit.kernel
def _running_sum_packed(x, packed):
    """``_running_sum`` with ``out`` inside a tuple, as simulate's run_loop takes its state."""
    (out,) = packed
    return _running_sum(x, out)


def test_arrays_packed_in_tuples_are_put_back_too(fresh_state, monkeypatch):
    """A call stopped by the timer is redone compiled from the state it was given, also where
    that state is packed in tuples (simulate's loop once went on from the half-advanced
    state: 12.6 mm of contour error instead of 0.23 mm, in 2 of 8 runs here)."""
    monkeypatch.setattr(jit, "BUDGET_S", 0.05)
    jit.python_first()
    x = np.arange(6e6) / 7.0
    out = np.ones_like(x)
    _running_sum_packed(x, (out,))
    assert jit.compiled()
    assert np.array_equal(out, 1.0 + np.cumsum(x))


#: CPU s of numba's start-up (its import and tables, jit._load_numba) on the machine where
#: jit.BUDGET_S was chosen, as jit.py's docstring gives it: the budget is that share of it.
NUMBA_START_S = 0.25


def test_a_short_program_plans_without_numba_or_scipy(tmp_path):
    """The start-up the Python phase saves: numba and scipy.linalg are never imported, and a
    one-line program's Python phase costs less than the share ``BUDGET_S / NUMBA_START_S``
    of numba's start-up, both measured in one process here, so the machine's speed and load
    (and CI's masked SIMD loops) cancel; in absolute CPU time that phase needs 0.09-0.20 s
    on a loaded 2-CPU machine, about BUDGET_S, the ratio 0.15-0.29. In the plan the budget
    is raised, so that only the plan's own imports count, not when its phase ends."""
    prog = tmp_path / "one.nc"
    prog.write_text("G21 G90\nG1 X1 F600\nM2\n")
    child = ("import json, sys, time\nfrom cncinterp import jit\nfrom cncinterp.cli import main\n"
             "jit.BUDGET_S = 60.0\n"
             f"try:\n    main(['plan', {str(prog)!r}, '-o', {str(tmp_path / 'o.csv')!r}, '-q'])\n"
             "except SystemExit as exc:\n    assert exc.code == 0, exc.code\n"
             "seen = sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'scipy'})\n"
             "python, compiled = jit._State.spent, jit.compiled()\n"
             "t0 = time.process_time()\njit._State.compiled = True\njit.load_numba()\n"
             "print(json.dumps([seen, compiled, python, time.process_time() - t0]))\n")
    r = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True,
                       check=True, env={**os.environ, "CNCINTERP_KERNELS": ""})
    seen, compiled, python, start_up = json.loads(r.stdout)
    assert seen == [] and not compiled and python > 0.0
    assert (tmp_path / "o.csv").read_text().count("\n") > 2000
    assert python < jit.BUDGET_S / NUMBA_START_S * start_up, (python, start_up)


def test_preload_loads_the_kernels_python_calls_and_not_those_kernels_call():
    """jit.preload loads the cached signatures of a module's entry kernels, so that their
    first calls find them compiled; a kernel that only other kernels call is left alone, and
    so is one named in ``skip``.
    In fresh processes: the first plans a sample (filling numba's cache), the second
    preloads speed_law.py and ranks.py (merge_rank is called by speed_law's kernel)."""
    env = {**os.environ, "CNCINTERP_KERNELS": "compiled"}
    subprocess.run([sys.executable, "-m", "cncinterp.cli", "plan", str(SAMPLES / "corner.nc"),
                    "-o", os.devnull, "-q"], check=True, env=env)
    probe = ("from cncinterp import jit; from cncinterp.timing import ranks, speed_law; "
             "jit.preload(speed_law, ranks, skip=('law_nodes',)); "
             "print(speed_law.law_nodes._dispatcher is None); jit.preload(speed_law, ranks); "
             "print(bool(speed_law.law_nodes._dispatcher and "
             "speed_law.law_nodes._dispatcher.overloads), ranks.merge_rank._dispatcher)")
    out = subprocess.run([sys.executable, "-c", probe], check=True, env=env,
                         capture_output=True, text=True).stdout.split()
    assert out == ["True", "True", "None"]


def test_numbas_llvm_lock_events_are_off_once_numba_is_loaded():
    """_load_numba unregisters numba's per-call events on llvmlite's lock (a sixth of a
    kernel's load from the cache); kernels still run and numba still compiles new ones."""
    from llvmlite.binding import ffi
    from numba import njit

    from cncinterp.timing import knot_windows

    jit.load_numba()
    if not jit.compiled():
        pytest.skip("kernels pinned to Python")
    assert not [a for a, _ in ffi.lib._lock._cblist if a.__module__ == "numba.core.base"]
    assert knot_windows.window(1.0, 2.0, 1) >= 0.0
    assert njit(lambda x: 2 * x)(21) == 42


def test_a_cold_cache_gives_the_python_phase_the_cold_budget(fresh_state, monkeypatch):
    """Warm, ``python_first(cold_only=True)`` leaves the kernels compiled and
    ``python_first()`` gives BUDGET_S; cold, both give the larger budget, and the budget
    grows with the kernels missing from numba's cache up to COLD_BUDGET_S."""
    jit.python_first(cold_only=True)
    assert jit.compiled()
    jit.python_first()
    assert not jit.compiled() and jit._State.budget == jit.BUDGET_S and not jit._State.cold
    for cold_only in (True, False):
        monkeypatch.setattr(jit._State, "compiled", True)
        monkeypatch.setattr(jit, "cold_budget", lambda: jit.COLD_BUDGET_S)
        jit.python_first(cold_only=cold_only)
        assert not jit.compiled() and jit._State.budget == jit.COLD_BUDGET_S
        assert jit._State.cold and jit.ran_cold()
    monkeypatch.setattr(jit._State, "spent", jit.BUDGET_S)      # over the warm budget only
    assert _double_sum(np.arange(3.0)) == 6.0 and not jit.compiled()
    monkeypatch.undo()
    from cncinterp import numba_cache

    for n, budget in ((0, jit.BUDGET_S), (1, jit.BUDGET_S), (10, 1.5),
                      (len(jit._KERNELS), jit.COLD_BUDGET_S)):
        monkeypatch.setattr(numba_cache, "missing", lambda fs, n=n: list(fs)[:n])
        assert jit.cold_budget() == pytest.approx(budget)


def test_the_cache_index_is_where_numba_keeps_it_and_missing_until_compiled(tmp_path):
    """numba_cache.index_path agrees with numba's own cache (NUMBA_CACHE_DIR, and the
    __pycache__ beside the source), and ``missing`` names a kernel until numba has compiled
    it into the cache; an index for another source counts as missing. In a fresh process
    (numba reads NUMBA_CACHE_DIR when imported)."""
    probe = (
        "import json, os, shutil\n"
        "from cncinterp import numba_cache, portable_math\n"
        "f = portable_math.exp\n"
        "ours = numba_cache.index_path(f.py_func)\n"
        "theirs = f.dispatcher._cache._cache_file._index_path\n"
        "before = numba_cache.missing([f.py_func]) == [f.py_func]\n"
        "f.dispatcher(1.0)\n"
        "after = numba_cache.missing([f.py_func])\n"
        "numba_cache._source_digest = lambda path: b'another source' * 3\n"
        "stale = numba_cache.missing([f.py_func]) == [f.py_func]\n"
        "print(json.dumps([ours == theirs, before, after == [], stale]))\n")
    for env in ({"NUMBA_CACHE_DIR": str(tmp_path / "cache")}, {}):
        run = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                           check=True, env={**run, **env, "CNCINTERP_KERNELS": "compiled"})
        same_path, before, after, stale = json.loads(r.stdout)
        assert same_path and after and stale
        assert before or not env                 # the fresh NUMBA_CACHE_DIR starts empty
