"""The trajectory CSV bytes that ``planner.plan_program`` writes stay the same across a
refactoring (issue 9): SHA-256 of each program's CSV against tests/data/byte_identity.json.

Cases: every program in samples/ (hsm_pocket.nc on samples/mill3.toml, the others on the
default preset; corner.nc and hsm_pocket.nc also at tolerance 0.02 mm), and every program in
../shared/gcode that plans, on a 1 kHz router (its first ``PREFIX`` lines, then M2). The
shared cases skip when ../shared is absent. A deliberate change of behaviour regenerates the
golden file:

    python -m tests.test_byte_identity --update
"""

from __future__ import annotations

import argparse
import hashlib
import json
from itertools import islice

import pytest

from cncinterp.config import load_machine, machine_from_dict, preset
from cncinterp.gcode import GCodeError, read_lines
from cncinterp.planner import plan_program

from .conftest import DATA, SAMPLES, SHARED

GOLDEN = DATA / "byte_identity.json"
PREFIX = 3000        # lines of a long shared program that are planned (then M2)
ROUTER = {"servo_period": 0.001, "axes": {
    "x": {"vmax": 100.0, "amax": 1000.0}, "y": {"vmax": 100.0, "amax": 1000.0},
    "z": {"vmax": 50.0, "amax": 500.0}}}


class _Hasher:
    """A binary stream that keeps only the SHA-256 of what is written to it."""

    def __init__(self):
        self.h = hashlib.sha256()

    def write(self, data):
        self.h.update(data)
        return len(data)


def _cases():
    """(name, path, machine factory, tolerance mm, prefix lines or None)."""
    out = []
    for path in sorted(SAMPLES.glob("*.nc")):
        mill = path.name == "hsm_pocket.nc"
        factory = (lambda: load_machine(SAMPLES / "mill3.toml")) if mill else preset
        out.append((f"samples/{path.name}", path, factory, 0.0, None))
        if path.name in ("corner.nc", "hsm_pocket.nc"):
            out.append((f"samples/{path.name}@0.02", path, factory, 0.02, None))
    gcode = SHARED / "gcode"
    if gcode.is_dir():
        for path in sorted(p for p in gcode.iterdir() if p.name != "MANIFEST.md"):
            out.append((f"shared/{path.name}", path, lambda: machine_from_dict(ROUTER),
                        0.0, PREFIX))
    return out


def _lines(path, prefix):
    """The (number, text) lines of ``path``, cut to ``prefix`` lines then M2 (None: all)."""
    with open(path, "rb") as f:
        lines = list(islice(read_lines(f, str(path)), prefix))
    if prefix is not None and len(lines) == prefix:
        lines.append((lines[-1][0] + 1, "M2"))
    return lines


def csv_hash(path, factory, tolerance, prefix):
    """SHA-256 (hex) of the trajectory CSV, or None when the interpreter refuses the program
    (a refusal is then checked to stay one)."""
    out = _Hasher()
    try:
        plan_program(_lines(path, prefix), factory(), out, tolerance=tolerance,
                     program_dir=path.parent)
    except GCodeError:
        return None
    return out.h.hexdigest()


CASES = _cases()


@pytest.mark.parametrize("name,path,factory,tolerance,prefix", CASES, ids=[c[0] for c in CASES])
def test_csv_bytes_match_the_golden_hash(name, path, factory, tolerance, prefix):
    golden = json.loads(GOLDEN.read_text())
    assert name in golden, f"{name} has no golden hash: run python -m tests.test_byte_identity --update"
    assert csv_hash(path, factory, tolerance, prefix) == golden[name]


def test_every_sample_has_a_golden_hash():
    golden = json.loads(GOLDEN.read_text())
    missing = [c[0] for c in CASES if c[0].startswith("samples/") and c[0] not in golden]
    assert not missing


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--update", action="store_true", help="rewrite the golden file")
    args = parser.parse_args()
    hashes = {name: csv_hash(*rest) for name, *rest in CASES}
    if args.update:
        GOLDEN.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(hashes)} hashes to {GOLDEN}")
    else:
        golden = json.loads(GOLDEN.read_text())
        bad = [n for n, h in hashes.items() if golden.get(n) != h]
        print("differ:", ", ".join(bad) if bad else "none")


if __name__ == "__main__":
    main()
