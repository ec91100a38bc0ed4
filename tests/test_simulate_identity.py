"""``simulate`` without the flexible-axis keys is chapter 3's rigid table, byte for byte: the
errors CSV and the summary JSON of sample runs against SHA-256 hashes recorded in
tests/data/simulate_identity.json by the code before the flexible mode existed (commit
91b9260, with the kernels compiled: CNCINTERP_KERNELS=compiled), with the versions they were
made with.

The errors depend on libm's exp and log (the exact friction step), so a hash that differs
where those versions differ is reported as such, as tests/test_byte_identity.py does. A
deliberate change of the rigid plant regenerates the file:

    CNCINTERP_KERNELS=compiled python -m tests.test_simulate_identity --update
"""

from __future__ import annotations

import argparse
import hashlib
import json

import pytest
from click.testing import CliRunner

from cncinterp.cli import main

from .conftest import DATA, SAMPLES
from .test_byte_identity import made_with

GOLDEN = DATA / "simulate_identity.json"
#: Table 3.2 with 0.2 N m of Coulomb and some viscous friction: the friction step's branches.
FRICTION = """servo_period = 4.0e-5
[axes.x]
vmax = 200.0
amax = 5000.0
[axes.y]
vmax = 200.0
amax = 5000.0
[plant.x]
coulomb = 0.2
viscous = 1e-4
[plant.y]
coulomb = 0.2
encoder_counts = 0
"""
#: name -> (program in samples/, machine file in samples/ or "friction", controller).
CASES = {
    "corners/tff-csc-pid": ("thesis_corners.nc", "table3.2.toml", "tff-csc-pid"),
    "corners/lccc-sf": ("thesis_corners.nc", "table3.2.toml", "lccc-sf"),
    "circle/zpetc-csc-pid": ("thesis_circle.nc", "table3.2.toml", "zpetc-csc-pid"),
    "circle/friction/tc-pid": ("thesis_circle.nc", "friction", "tc-pid"),
}


def run_hashes(name, tmp) -> dict:
    """SHA-256 (hex) of the errors CSV and of the summary JSON of case ``name``, simulated
    into the directory ``tmp``."""
    program, machine, controller = CASES[name]
    if machine == "friction":
        path = tmp / "friction.toml"
        path.write_text(FRICTION)
    else:
        path = SAMPLES / machine
    out, summary = tmp / "errors.csv", tmp / "summary.json"
    r = CliRunner().invoke(main, ["simulate", str(SAMPLES / program), "--machine", str(path),
                                  "--controller", controller, "-q", "-o", str(out),
                                  "--summary", str(summary)])
    assert r.exit_code == 0, r.output
    return {"csv": hashlib.sha256(out.read_bytes()).hexdigest(),
            "summary": hashlib.sha256(summary.read_bytes()).hexdigest()}


@pytest.mark.parametrize("name", sorted(CASES))
def test_rigid_plant_errors_and_summary_match_the_golden_hashes(name, tmp_path):
    golden = json.loads(GOLDEN.read_text())
    got = run_hashes(name, tmp_path)
    if got != golden["hashes"][name]:
        then = golden["made_with"]
        changed = [f"{k} {then.get(k)} -> {v}" for k, v in made_with().items()
                   if then.get(k) != v]
        why = ("versions differ: " + ", ".join(changed)) if changed else \
            "with the golden file's versions: the rigid plant's output changed"
        pytest.fail(f"{name}: {got} != {golden['hashes'][name]} ({why})")


def _update():
    import tempfile
    from pathlib import Path

    hashes = {}
    for name in sorted(CASES):
        with tempfile.TemporaryDirectory() as tmp:
            hashes[name] = run_hashes(name, Path(tmp))
    GOLDEN.write_text(json.dumps({"made_with": made_with(), "hashes": hashes}, indent=2)
                      + "\n")
    print(f"wrote {GOLDEN}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--update", action="store_true", help="regenerate the golden file")
    if parser.parse_args().update:
        _update()
