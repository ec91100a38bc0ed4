"""LinuxCNC's own interpreter tests (../shared/linuxcnc-interp, see its MANIFEST.md) as a
conformance suite: for every case in scope the interpreter's segments end where LinuxCNC's
canonical calls (``expected``) say, in order, to their 4 printed decimals, in the program's
length units; every ``bad/`` program in scope is refused with a line of the program.

Canonical positions do not include the tool length offset (LinuxCNC applies it below the
interpreter), so it is taken off our machine positions before comparing. A canonical move
that does not change the position is dropped, as the interpreter drops zero-length moves (and
a full circle, which ends where it starts, is dropped from both).
"""

import re
from pathlib import Path

import pytest

from cncinterp.config import machine_from_dict
from cncinterp.gcode import GCodeError, Interpreter, read_lines
from cncinterp.interpolate import Stop

from .conftest import SHARED

SUITE = SHARED / "linuxcnc-interp"

#: Cases out of scope, with the reason (issue 11 and MANIFEST.md).
OUT_OF_SCOPE = {
    "compile": "a C++ API test, no G-code",
    "g33.1": "spindle-synchronised motion (G33.1)",
    "g76": "spindle-synchronised threading cycle (G76)",
    "g71-endless-loop": "lathe cycle (G71)",
    "g71-endless-loop2": "lathe cycle (G71)",
    "g71-endless-loop_2": "lathe cycle (G71)",
    "g71-with-g70": "lathe cycles (G70/G71)",
    "g72-facing": "lathe cycle (G72)",
    "g72-missing-iteration": "lathe cycle (G72)",
    "m19": "spindle orientation (M19)",
    "pymove": "Python plug-in (remap)",
    "python-self": "Python plug-in",
    "plug/absolute": "interpreter plug-in (canterp.so)",
    "plug/filename": "interpreter plug-in (canterp.so)",
    "plug/relative": "interpreter plug-in (canterp.so)",
    "iniparam": "INI-file parameters ([RS274NGC] PARAMETER_FILE and Python)",
    "iniparam-failassign": "INI-file parameters",
    "abort-hot-comment": "Python (abort hot comment via INI remap)",
    "oword-unwind": "INI-file remaps",
    "sequence-number": "INI-file settings (Python)",
    "value-returned": "INI-file Python remap",
    "g52/g92-offset-persistence": "G92 persistence through a .var parameter file and INI",
    "rotation/abs-pts": "coordinate system rotation (G10 L2 R) is not supported",
    "rotation/g28": "coordinate system rotation (G10 L2 R) is not supported",
    "rotation/g53": "coordinate system rotation (G10 L2 R) is not supported",
    "m98m99/09-disable-fanuc-subs": "INI-file setting (DISABLE_FANUC_STYLE_SUB)",
    "nested-sub-error": "INI-file SUBROUTINE_PATH test of LinuxCNC's own error text",
    "nested-sub-in-file-error": "INI-file SUBROUTINE_PATH test of LinuxCNC's own error text",
    "sub-call-from-sub": "INI-file SUBROUTINE_PATH",
    "exists": "axis A (refused: an XYZ planner)",
    "unit-conversion": "axis A (refused: an XYZ planner)",
    "machine-coord-params": "coordinate system rotation (G10 L2 R) is not supported",
    "g10/g10-l2-while-active": "coordinate system rotation (G10 L2 R) is not supported",
    "g10/g10-l20-while-active": "coordinate system rotation (G10 L2 R) is not supported",
    "g10/g10-with-g92": "coordinate system rotation (G10 L2 R) is not supported",
    "g64-r-planner": "G64 R is not a word of LinuxCNC 2.9's G64 (P and Q)",
    "m98m99/11-main-program-oword": "one case runs several programs in a shell loop",
}
for _plane in ("g17", "g18", "g19"):
    for _mode in ("g98", "g99"):
        OUT_OF_SCOPE[f"g84/{_plane}/{_mode}"] = "spindle-synchronised tapping cycle (G84)"

#: In scope, but needing what is not done yet (xfail with the reason).
NOT_YET = {
    "m98m99/05-M98-loops": "macro layer: M98 L repeats give 50 moves where LinuxCNC has 40",
    "g10/g10-l1-l10": "coordinate system rotation (G10 L2 R) is not supported",
    "g10/g10-l11": "coordinate system rotation (G10 L2 R) is not supported",
}

#: bad/ programs out of scope, with the reason.
BAD_OUT_OF_SCOPE = {
    "g64-m19-r-ambiguous.ngc": "spindle orientation (M19)",
}

#: bad/ programs refused, but before LinuxCNC's reason is reached (the message we expect).
BAD_REFUSED_OTHERWISE = {}

#: bad/ programs refused with LinuxCNC's own words (the program's first line).
BAD_LINUXCNC_TEXT = {"ccomp-arcexit.ngc", "ccomp-gouging.ngc"}

_MOVE = re.compile(r"(STRAIGHT_TRAVERSE|STRAIGHT_FEED|ARC_FEED)\(([^)]*)\)")
_PLANES = {"CANON_PLANE_XY": (0, 1, 2), "CANON_PLANE_XZ": (2, 0, 1),
           "CANON_PLANE_YZ": (1, 2, 0)}


def _cases():
    if not SUITE.is_dir():
        return []
    return sorted(str(p.parent.relative_to(SUITE)) for p in SUITE.rglob("expected"))


def expected_ends(path: Path):
    """End points (X, Y, Z in the printed units, with the unit) of the canonical moves."""
    units, plane, ends, last = "mm", (0, 1, 2), [], (0.0, 0.0, 0.0)   # start at the origin
    for line in path.read_text(errors="replace").splitlines():
        if "USE_LENGTH_UNITS" in line:
            units = "inch" if "INCHES" in line else "mm"
        for key, value in _PLANES.items():
            if f"SELECT_PLANE({key})" in line:
                plane = value
        m = _MOVE.search(line)
        if m is None:
            continue
        v = [float(x) for x in m.group(2).replace(" ", "").split(",")]
        if m.group(1) == "ARC_FEED":
            p = [0.0] * 3
            p[plane[0]], p[plane[1]], p[plane[2]] = v[0], v[1], v[5]
        else:
            p = v[:3]
        p = tuple(round(x, 4) for x in p)
        if p != last:
            ends.append((p, units))
        last = p
    return ends


def _program(case_dir: Path):
    script = (case_dir / "test.sh").read_text()
    m = re.search(r"-g\s+(\S+\.ngc)", script) or re.search(r"(\S+\.ngc)", script)
    tools = re.search(r"-t\s+(\S+)", script)
    return case_dir / m.group(1), (case_dir / tools.group(1) if tools else None)


def conformance_machine(tool_file=None):
    """A large XYZ machine; tool lengths (Z) and diameters from a LinuxCNC tool table
    (rs274's standalone tool table holds its diameters in inches, as its canonical output of
    cam-nisley shows: D0.0625 offsets a metric path by 0.79375 mm)."""
    tools = {}
    if tool_file is not None:
        for row in tool_file.read_text().splitlines():
            words = dict((w[0].upper(), w[1:]) for w in row.split(";")[0].split() if w)
            if "T" in words:
                tools[words["T"]] = {"length": float(words.get("Z", 0.0)),
                                     "diameter": 25.4 * float(words.get("D", 0.0))}
    return machine_from_dict({"servo_period": 1e-3, "tools": tools, "axes": {
        a: {"vmax": 100.0, "amax": 1000.0} for a in "xyz"}})


def interpreted_ends(program: Path, machine, units_of):
    """Segment ends with the tool offset taken off, in the units LinuxCNC printed them."""
    it = Interpreter(machine, program_dir=program.parent)
    ends = []
    with program.open("rb") as f:
        for item in it.run(read_lines(f, program.name)):
            if isinstance(item, Stop):
                continue
            k = len(ends)
            scale = 25.4 if k < len(units_of) and units_of[k] == "inch" else 1.0
            end = tuple(round(float(v) / scale, 4) for v in item.end - it.tool_offset[: it.n])
            # a full circle ends where it starts: dropped, as expected_ends drops it
            if not ends or max(abs(a - b) for a, b in zip(end, ends[-1])) > 1.01e-4:
                ends.append(end)
    return ends


@pytest.mark.parametrize("case", _cases())
def test_case_ends_where_linuxcnc_says(case):
    if case in OUT_OF_SCOPE:
        pytest.skip(f"out of scope: {OUT_OF_SCOPE[case]}")
    if case in NOT_YET:
        pytest.xfail(NOT_YET[case])
    case_dir = SUITE / case
    program, tool_file = _program(case_dir)
    script = (case_dir / "test.sh").read_text()
    refused = re.findall(r"!\s*rs274\s+-g\s+(\S+\.ngc)", script)
    if "expected to fail" in script or refused:
        for prog in [case_dir / p for p in refused] or [program]:
            with pytest.raises(GCodeError) as info, prog.open("rb") as f:
                list(Interpreter(conformance_machine(), program_dir=case_dir)
                     .run(read_lines(f, prog.name)))
            assert info.value.line >= 1
        return
    expected = expected_ends(case_dir / "expected")
    got = interpreted_ends(program, conformance_machine(tool_file), [u for _, u in expected])
    want = [p for p, _ in expected]
    assert len(got) == len(want)
    for k, (g, w) in enumerate(zip(got, want)):
        assert max(abs(a - b) for a, b in zip(g, w)) <= 1.01e-4, (k, g, w)


def _bad_cases():
    bad = SUITE / "bad"
    return sorted(p.name for p in bad.glob("*.ngc")) if bad.is_dir() else []


@pytest.mark.parametrize("name", _bad_cases())
def test_bad_program_is_refused_with_its_line(name):
    if name in BAD_OUT_OF_SCOPE:
        pytest.skip(f"out of scope: {BAD_OUT_OF_SCOPE[name]}")
    path = SUITE / "bad" / name
    n_lines = len(path.read_bytes().splitlines())
    with pytest.raises(GCodeError) as info:
        with path.open("rb") as f:
            list(Interpreter(conformance_machine(), program_dir=path.parent)
                 .run(read_lines(f, name)))
    assert 1 <= info.value.line <= n_lines and info.value.message
    if name in BAD_REFUSED_OTHERWISE:
        assert info.value.message == BAD_REFUSED_OTHERWISE[name]
    if name in BAD_LINUXCNC_TEXT:
        assert info.value.message == path.read_text().splitlines()[0].lstrip(";")


def test_the_suite_is_here_or_skipped():
    if not SUITE.is_dir():
        pytest.skip("../shared/linuxcnc-interp is not here")
    assert len(_cases()) > 50 and len(_bad_cases()) > 15
