"""The background warm-up of numba's cache (cncinterp/warm.py): only once at a time, on
programs that plan; who starts it is in test_cli_warmup.py."""

from __future__ import annotations

import fcntl
import os

import pytest

from cncinterp import warm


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
