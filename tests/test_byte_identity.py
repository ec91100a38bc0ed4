"""The trajectory CSV bytes that ``planner.plan_program`` writes stay the same across a
refactoring (issue 9) and across CPUs (issue 19): SHA-256 of each program's CSV against
tests/data/byte_identity.json, which also records the versions it was made with.

Cases: every program in samples/ (hsm_pocket.nc on samples/mill3.toml, the others on the
default preset; corner.nc and hsm_pocket.nc also at tolerance 0.02 mm), and every program in
../shared/gcode that plans, on a 1 kHz router (its first ``PREFIX`` lines, then M2). The
shared cases skip, with the reason, when ../shared is absent. The bytes depend only on the
program, the machine and the versions recorded (``made_with``): not on the CPU, its SIMD
width or BLAS kernel, which .ci/run checks by running this file again with CPU features
masked. A deliberate change of behaviour regenerates the golden file:

    python -m tests.test_byte_identity --update
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
from importlib import metadata
from itertools import islice

import pytest

from cncinterp.machine.config import load_machine, machine_from_dict, preset
from cncinterp.program.interpreter import read_lines
from cncinterp.pipeline.planner import plan_program
from cncinterp.stream.errors import GCodeError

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


def made_with() -> dict:
    """The versions the CSV bytes may depend on: Python, the numeric packages, the BLAS that
    numpy was built with and the C library (its libm)."""
    import numpy as np

    blas = np.__config__.CONFIG.get("Build Dependencies", {}).get("blas", {})
    versions = {"python": platform.python_version(), "machine": platform.machine(),
                "glibc": os.confstr("CS_GNU_LIBC_VERSION") if hasattr(os, "confstr") else "",
                "blas": f"{blas.get('name', '?')} {blas.get('version', '?')}"}
    for package in ("numpy", "numba", "llvmlite", "scipy", "pygcode"):
        versions[package] = metadata.version(package)
    return versions


def _golden() -> dict:
    return json.loads(GOLDEN.read_text())


def _mismatch(name, got, golden) -> str:
    """Why ``name``'s hash may differ: the versions that differ from the golden file's."""
    here, then = made_with(), golden.get("made_with", {})
    changed = [f"{k} {then.get(k)} -> {v}" for k, v in here.items() if then.get(k) != v]
    why = ("versions differ from the golden file's: " + ", ".join(changed)
           + "; a different output may come from them") if changed else \
        "with the golden file's versions: the planner's output changed"
    return f"{name}: CSV hash {got[:12]} != golden {golden['hashes'].get(name, '?')[:12]} ({why})"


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
#: Shared cases the golden file has but this checkout cannot run: ../shared is absent.
ABSENT = sorted(n for n in _golden()["hashes"] if n.startswith("shared/")
                and n not in {c[0] for c in CASES})


@pytest.mark.parametrize("name,path,factory,tolerance,prefix", CASES, ids=[c[0] for c in CASES])
def test_csv_bytes_match_the_golden_hash(name, path, factory, tolerance, prefix):
    golden = _golden()
    assert name in golden["hashes"], \
        f"{name} has no golden hash: run python -m tests.test_byte_identity --update"
    got = csv_hash(path, factory, tolerance, prefix)
    if got != golden["hashes"][name]:
        pytest.fail(_mismatch(name, str(got), golden) if got else f"{name} is now refused")


@pytest.mark.parametrize("name", ABSENT)
def test_shared_cases_skip_without_shared(name):
    pytest.skip(f"{name}: ../shared/gcode is absent beside this checkout ({SHARED})")


def test_every_sample_has_a_golden_hash():
    golden = _golden()["hashes"]
    missing = [c[0] for c in CASES if c[0].startswith("samples/") and c[0] not in golden]
    assert not missing


def test_the_golden_file_records_how_it_was_made():
    assert set(made_with()) <= set(_golden()["made_with"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--update", action="store_true", help="rewrite the golden file")
    args = parser.parse_args()
    hashes = {name: csv_hash(*rest) for name, *rest in CASES}
    if args.update:
        if ABSENT:
            raise SystemExit(f"../shared is absent: {len(ABSENT)} shared cases would be lost")
        GOLDEN.write_text(json.dumps({"made_with": made_with(), "hashes": hashes}, indent=1,
                                     sort_keys=True) + "\n")
        print(f"wrote {len(hashes)} hashes to {GOLDEN}")
    else:
        golden = _golden()["hashes"]
        bad = [n for n, h in hashes.items() if golden.get(n) != h]
        print("differ:", ", ".join(bad) if bad else "none")


if __name__ == "__main__":
    main()
