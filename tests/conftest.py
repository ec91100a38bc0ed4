"""Shared fixtures: the thesis table (XY) and a three-axis machine, and a helper that plans a
program text through the whole pipeline and returns the written CSV as arrays."""

import io
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from cncinterp.machine.config import machine_from_dict, preset
from cncinterp.program.interpreter import Interpreter
from cncinterp.pipeline.planner import plan_program

#: Property tests draw the same examples on every run ("ci", so that a red run is the code's,
#: not the draw's); HYPOTHESIS_PROFILE=explore draws new ones each run (with
#: CNCINTERP_EXAMPLES=300 for a longer search).
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: No background warm-up of numba's cache (cncinterp/warm.py) from the commands tests run.
os.environ["CNCINTERP_WARM"] = "0"

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = Path(__file__).resolve().parent / "data"
SAMPLES = Path(__file__).resolve().parents[1] / "samples"


@pytest.fixture
def xy():
    return preset("table5.1")


@pytest.fixture
def xyz():
    return machine_from_dict({"servo_period": 4e-5, "axes": {
        "x": {"vmax": 120.0, "amax": 5000.0}, "y": {"vmax": 120.0, "amax": 5000.0},
        "z": {"vmax": 60.0, "amax": 2000.0}}})


def lines_of(text):
    return list(enumerate(text.splitlines(), start=1))


def segments(text, machine):
    """Motion items of a program (segments and stops)."""
    return list(Interpreter(machine).run(lines_of(text)))


def refusal(text, machine):
    """The GCodeError the interpreter raises on ``text`` (the test fails if it raises none)."""
    from cncinterp.stream.errors import GCodeError
    with pytest.raises(GCodeError) as info:
        segments(text, machine)
    return info.value


def run_plan(text, machine, **options):
    """Plan ``text`` (``options``: plan_program's keywords); returns (summary, columns dict
    of float arrays)."""
    buf = io.BytesIO()
    summary = plan_program(lines_of(text), machine, buf, **options)
    buf.seek(0)
    header = buf.readline().decode().strip().split(",")
    data = np.loadtxt(buf, delimiter=",", ndmin=2)
    return summary, {name: data[:, i] for i, name in enumerate(header)}
