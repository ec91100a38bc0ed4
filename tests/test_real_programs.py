"""Every real program in ../shared (CAM output, LinuxCNC's samples and interpreter tests) that
cncinterp accepts plans on a 1 kHz router with every guarantee checked at the servo rate
(issue 8). Programs the interpreter refuses are skipped with its message; the suite skips when
../shared is absent. To keep the suite within its time, a program longer than ``PREFIX`` lines
is checked on its first ``PREFIX`` lines (then M2); ``CNCINTERP_FULL_PROGRAMS=1`` checks every
line (stellabee1's 169k lines take about two minutes)."""

import os
from itertools import islice

import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.stream.segments import Segment
from cncinterp.program.interpreter import Interpreter, read_lines
from cncinterp.pipeline.planner import plan_program
from cncinterp.stream.errors import GCodeError

from .conftest import SHARED
from .streaming_check import StreamingCheck

ROUTER = {"servo_period": 0.001, "axes": {
    "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0},
    "z": {"vmax": 50.0, "amax": 500.0}}}


def _programs():
    found = []
    gcode = SHARED / "gcode"
    if gcode.is_dir():
        found += sorted(p for p in gcode.iterdir() if p.name != "MANIFEST.md")
    interp = SHARED / "linuxcnc-interp"
    if interp.is_dir():
        found += sorted(p for p in interp.rglob("*.ngc")
                        if p.relative_to(interp).parts[0] != "bad" and "subs" not in p.parts)
    return found


PREFIX = None if os.environ.get("CNCINTERP_FULL_PROGRAMS") else 10000


def _lines(path):
    with open(path, "rb") as f:
        n = 0
        for n, text in islice(read_lines(f, str(path)), PREFIX):
            yield n, text
        if PREFIX is not None and n == PREFIX:
            yield n + 1, "M2"


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared is not beside the checkout")
@pytest.mark.parametrize("path", _programs(), ids=lambda p: str(p.relative_to(SHARED)))
def test_real_program_keeps_every_guarantee_on_a_router(path):
    machine = machine_from_dict(ROUTER)
    try:
        segs = [s for s in Interpreter(machine, program_dir=path.parent).run(_lines(path))
                if isinstance(s, Segment)]
    except GCodeError as exc:
        pytest.skip(f"refused at line {exc.line}: {exc.message}")
    check = StreamingCheck(machine, segs)
    summary = plan_program(_lines(path), machine, None, observer=check,
                           program_dir=path.parent)
    assert summary["window_overflows"] == 0
    if segs:
        check.tol = max(check.tol, (summary.get("tolerance_allowed_mm") or 0.0) + 1e-6)
        check.assert_ok(segs[0].start, segs[-1].end)
