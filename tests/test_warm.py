"""The background warm-up of numba's cache (cncinterp/warm.py): who starts it, and only once."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys

import pytest

from cncinterp import warm

#: A child that runs the console script (cli.run) with warm.spawn replaced by a print.
CHILD = ("import sys\nfrom cncinterp import cli, warm\n"
         "warm.spawn = lambda: print('spawned', flush=True)\n"
         "sys.argv = ['cncinterp'] + sys.argv[1:]\ncli.run()\n")


def _run(tmp_path, extra_env):
    prog = tmp_path / "one.nc"
    prog.write_text("G21 G90\nG1 X1 F600\nM2\n")
    env = {k: v for k, v in os.environ.items() if k not in ("CNCINTERP_KERNELS",
                                                            "NUMBA_CACHE_DIR")}
    return subprocess.run([sys.executable, "-c", CHILD, "plan", str(prog), "-o",
                           str(tmp_path / "o.csv"), "-q"], capture_output=True, text=True,
                          check=True, env={**env, **extra_env}).stdout


def test_a_command_that_ran_cold_starts_the_warm_up_and_a_warm_one_does_not(tmp_path):
    assert _run(tmp_path, {"NUMBA_CACHE_DIR": str(tmp_path / "empty")}) == "spawned\n"
    assert _run(tmp_path, {"CNCINTERP_KERNELS": "compiled"}) == ""


def test_the_switch_turns_it_off(monkeypatch):
    started = []
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: started.append(a))
    for value, expected in (("0", []), ("1", [1])):
        monkeypatch.setenv(warm.SWITCH, value)
        monkeypatch.delenv("CNCINTERP_KERNELS", raising=False)
        started.clear()
        warm.spawn()
        assert len(started) == len(expected)


def test_a_second_warm_up_exits_while_one_holds_the_lock(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CNCINTERP_KERNELS", os.environ.get("CNCINTERP_KERNELS", ""))
    monkeypatch.setattr(os, "nice", lambda n: 0)                # not this test process

    def work():
        raise AssertionError("compiled while another warm-up held the lock")

    monkeypatch.setattr(warm, "programs", work)
    with open(warm.lock_path(), "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        warm.main()                                            # returns at once
    with pytest.raises(AssertionError):
        warm.main()                                            # the lock free: it works


def test_the_warm_up_programs_plan():
    """The built-in programs are valid G-code on the machines the warm-up plans them for:
    the short one (XY) under 4 KB, the CAM-like one (XYZ) over (planned in two processes
    where two CPUs are free)."""
    from cncinterp.machine.config import preset
    from cncinterp.pipeline.planner import plan_program

    programs = warm.programs()
    assert len(programs["short.nc"]) < 4096 < len(programs["cam.nc"])
    for name, machine in (("short.nc", "table3.2"), ("cam.nc", "table5.1-xyz")):
        lines = list(enumerate(programs[name].splitlines(), start=1))
        assert plan_program(lines, preset(machine), None)["cycle_time_s"] > 0.0
