"""LinuxCNC's own interpreter tests (../shared/linuxcnc-interp, see its MANIFEST.md) as a
conformance suite: for every case in scope the interpreter's segments end where LinuxCNC's
canonical calls (``expected``) say, in order, to their 4 printed decimals, in the program's
length units, its (DEBUG,...) and (MSG,...) comments print what LinuxCNC's MESSAGE calls
printed, and its G64 R sets the planner mode LinuxCNC 2.10's SET_PLANNER_MODE calls print; every ``bad/`` program in scope is refused with a line of the program.

Canonical positions are program coordinates: LinuxCNC's canon adds the G92 offset, the
coordinate system's rotation and origin and the tool length offset below the interpreter, as
the calls SET_G92_OFFSET, SET_XY_ROTATION, SET_G5X_OFFSET and USE_TOOL_LENGTH_OFFSET print
them. So the expected ends are taken to machine coordinates the same way and compared with our
machine positions, within what the printed 4 decimals of each term allow. A canonical move
that does not move the machine is dropped, as the interpreter drops zero-length moves (a full
circle, which ends where it starts, is dropped from both); so is one that moves no axis here
but only an axis we refuse. The machine has all nine axes; the canonical calls print X Y Z A B C
(A B C in degrees, which G20 does not scale), and those six are compared.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter, read_lines
from cncinterp.program.oword import expand
from cncinterp.program.parameters import Parameters
from cncinterp.stream.errors import GCodeError
from cncinterp.program.words import read_block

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
    "abort-hot-comment": "Python (abort hot comment via INI remap)",
    "oword-unwind": "INI-file remaps",
    "sequence-number": "INI-file settings (Python)",
    "value-returned": "INI-file Python remap",
    "g52/g92-offset-persistence": "G92 persistence through a .var parameter file and INI",
    "m98m99/09-disable-fanuc-subs": "INI-file setting (DISABLE_FANUC_STYLE_SUB)",
    "nested-sub-error": "INI-file SUBROUTINE_PATH test of LinuxCNC's own error text",
    "nested-sub-in-file-error": "INI-file SUBROUTINE_PATH test of LinuxCNC's own error text",
    "sub-call-from-sub": "INI-file SUBROUTINE_PATH",
    "m98m99/11-main-program-oword": "one case runs several programs in a shell loop",
}
for _plane in ("g17", "g18", "g19"):
    for _mode in ("g98", "g99"):
        OUT_OF_SCOPE[f"g84/{_plane}/{_mode}"] = "spindle-synchronised tapping cycle (G84)"

#: In scope, but needing what is not done yet (xfail with the reason).
NOT_YET: dict = {}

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


_NUMBERS = re.compile(r"-?\d+\.\d+")
#: The axes compared (X Y Z A B C, as the canonical calls print them) and their units per
#: program unit in inch: A B C are degrees whatever the units.
COMPARED = 6
INCH = np.array([25.4, 25.4, 25.4, 1.0, 1.0, 1.0])


class _Canon:
    """LinuxCNC's canon state as its calls print it (program units): the G5x origin, the G92
    offset, the XY rotation (degrees) and the tool length offset; ``machine(p)`` is where
    emccanon.cc sends program point ``p``: Rz(rotation) (p + G92) + G5x + tool."""

    def __init__(self):
        self.units, self.plane, self.rotation = "mm", (0, 1, 2), 0.0
        self.g5x, self.g92, self.tool = (np.zeros(COMPARED) for _ in range(3))

    def read(self, line):
        """Take in one printed call that changes the state."""
        if "USE_LENGTH_UNITS" in line:
            units = "inch" if "INCHES" in line else "mm"
            if units != self.units:           # offsets follow until they are printed again
                f = 1 / INCH if units == "inch" else INCH
                self.g5x, self.g92, self.tool = self.g5x * f, self.g92 * f, self.tool * f
            self.units = units
        for key, value in _PLANES.items():
            if f"SELECT_PLANE({key})" in line:
                self.plane = value
        numbers = [float(x) for x in _NUMBERS.findall(line)]
        if "SET_G5X_OFFSET(" in line:
            self.g5x = _padded(numbers)
        elif "SET_G92_OFFSET(" in line:
            self.g92 = _padded(numbers)
        elif "SET_XY_ROTATION(" in line:
            self.rotation = numbers[0]
        elif "USE_TOOL_LENGTH_OFFSET(" in line:
            self.tool = _padded(numbers)

    def machine(self, p):
        """Machine point of program point ``p`` and the tolerance of its printed terms."""
        u = np.asarray(p, float) + self.g92
        t = math.radians(self.rotation)
        c, sn = math.cos(t), math.sin(t)
        m = np.array([c * u[0] - sn * u[1], sn * u[0] + c * u[1], *u[2:]]) + self.g5x + self.tool
        terms = sum(bool(np.any(v != 0)) for v in (self.g92, self.g5x, self.tool))
        terms += self.rotation != 0.0
        return m, 1.01e-4 + 7.1e-5 * terms + 1e-6 * float(np.hypot(u[0], u[1]))


def _padded(numbers):
    """The first COMPARED printed values (zeros for those a call does not print)."""
    out = np.zeros(COMPARED)
    out[: min(len(numbers), COMPARED)] = numbers[:COMPARED]
    return out


def expected_ends(path: Path):
    """Machine end points (X Y Z A B C in the printed units) of the canonical moves, with
    the unit and the tolerance the printed 4 decimals allow. A move that ends where the last
    one did (the machine starts at the origin) is dropped."""
    canon, ends, last = _Canon(), [], np.zeros(COMPARED)
    for line in path.read_text(errors="replace").splitlines():
        m = _MOVE.search(line)
        if m is None:
            canon.read(line)
            continue
        v = [float(x) for x in m.group(2).replace(" ", "").split(",")]
        if m.group(1) == "ARC_FEED":
            p, plane = [0.0] * 3 + v[6:9], canon.plane
            p[plane[0]], p[plane[1]], p[plane[2]] = v[0], v[1], v[5]
        else:
            p = v[:COMPARED]
        point, tol = canon.machine(p)
        if np.max(np.abs(point - last)) > tol:
            ends.append((tuple(point), canon.units, tol))
        last = point
    return ends


def _program(case_dir: Path):
    script = (case_dir / "test.sh").read_text()
    m = re.search(r"-g\s+(\S+\.ngc)", script) or re.search(r"(\S+\.ngc)", script)
    tools = re.search(r"-t\s+(\S+)", script)
    return case_dir / m.group(1), (case_dir / tools.group(1) if tools else None)


def ini_parameters(case_dir: Path) -> dict:
    """The numeric values of the case's INI file (rs274 -i) as #<_ini[SECTION]NAME> values,
    the machine file's [parameters] keys; {} without one."""
    import configparser

    m = re.search(r"-i\s+(\S+)", (case_dir / "test.sh").read_text())
    if m is None:
        return {}
    ini = configparser.ConfigParser(strict=False, interpolation=None)
    ini.read(case_dir / m.group(1))
    out = {}
    for section in ini.sections():
        for name, value in ini.items(section):
            try:
                out[f"_ini[{section}]{name}"] = float(value)
            except ValueError:
                pass
    return out


def linuxcnc_error(case_dir: Path):
    """(message, program text) of the error LinuxCNC printed in ``expected``: the first line
    that is not a canonical call, and the program line it echoed after it."""
    rows = [r for r in (case_dir / "expected").read_text().splitlines()
            if r != "executing" and not re.match(r"\s+\d+ N", r)]
    return (rows[0], rows[1]) if len(rows) >= 2 else (None, None)


def conformance_machine(tool_file=None, parameters=None):
    """A large machine of all nine axes; tool lengths (Z) and diameters from a LinuxCNC tool table
    (rs274's standalone tool table holds its diameters in inches, as its canonical output of
    cam-nisley shows: D0.0625 offsets a metric path by 0.79375 mm); ``parameters`` its
    [parameters] table (the case's INI values)."""
    tools = {}
    if tool_file is not None:
        for row in tool_file.read_text().splitlines():
            words = dict((w[0].upper(), w[1:]) for w in row.split(";")[0].split() if w)
            if "T" in words:
                tools[words["T"]] = {"length": float(words.get("Z", 0.0)),
                                     "diameter": 25.4 * float(words.get("D", 0.0))}
    return machine_from_dict({"servo_period": 1e-3, "tools": tools,
                              "parameters": parameters or {}, "axes": {
                                  a: {"vmax": 100.0, "amax": 1000.0} for a in "xyzabcuvw"}})


_MESSAGE = re.compile(r'MESSAGE\("(.*)"\)')
_PRINTED = re.compile(r"\(\s*(?:debug|msg)\s*,([^)]*)\)", re.IGNORECASE)


def expected_messages(path: Path):
    """The texts of LinuxCNC's MESSAGE calls, in order."""
    return [m.group(1) for m in map(_MESSAGE.search, path.read_text(errors="replace")
                                    .splitlines()) if m]


def interpreted(program: Path, machine, units_of):
    """Segment ends in machine coordinates, in the units LinuxCNC printed them, and the
    texts of the (DEBUG,...)/(MSG,...) comments as the macro layer expanded them."""
    params = Parameters()
    it = Interpreter(machine, params=params, program_dir=program.parent)
    ends, messages, last = [], [], np.zeros(COMPARED)

    def tap(lines):
        for number, text in lines:
            messages.extend(m.group(1) for m in _PRINTED.finditer(text))
            yield number, text

    with program.open("rb") as f:
        lines = tap(expand(read_lines(f, program.name), params, program.parent))
        for item in it.run(lines, expanded=True):
            if isinstance(item, Stop):
                continue
            k = len(ends)
            scale = INCH if k < len(units_of) and units_of[k] == "inch" else 1.0
            end = np.asarray(item.end[:COMPARED], float) / scale
            # a full circle ends where it starts: dropped, as expected_ends drops it
            if np.max(np.abs(end - last)) > 1.01e-4:
                ends.append(tuple(end))
            last = end
    return ends, messages


_PLANNER_MODE = re.compile(r"SET_PLANNER_MODE\(type=(\d+), peak_scale=(-?[\d.]+)\)")


def expected_planner_modes(path: Path):
    """LinuxCNC's SET_PLANNER_MODE calls, in order, as (type, peak scale)."""
    return [(int(m.group(1)), float(m.group(2))) for m in map(_PLANNER_MODE.search, path
            .read_text(errors="replace").splitlines()) if m]


def planner_modes(program: Path, machine):
    """The interpreter's planner mode after each line with G64 R, as SET_PLANNER_MODE prints
    it: type 1 and the peak scale within the jerk limits, type 0 and -1 without them."""
    it = Interpreter(machine, params=Parameters(), program_dir=program.parent)
    modes = []
    with program.open("rb") as f:
        for number, text in expand(read_lines(f, program.name), it.params, program.parent):
            block = read_block(number, text)
            list(it.line(number, text))
            if block is not None and "G64" in block.g and "R" in block.words:
                modes.append((1, round(it.peak_scale, 6)) if it.jerk else (0, -1.0))
    return modes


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
        params = ini_parameters(case_dir)
        for prog in [case_dir / p for p in refused] or [program]:
            with pytest.raises(GCodeError) as info, prog.open("rb") as f:
                list(Interpreter(conformance_machine(None, params), program_dir=case_dir)
                     .run(read_lines(f, prog.name)))
            assert info.value.line >= 1
            message, echoed = linuxcnc_error(case_dir)
            if params and message:             # an INI case: LinuxCNC's words and line
                assert info.value.message.startswith(message)
                lines = prog.read_text().splitlines()
                assert lines[info.value.line - 1].strip() == echoed.strip()
        return
    expected = expected_ends(case_dir / "expected")
    got, messages = interpreted(program, conformance_machine(tool_file),
                                [u for _, u, _ in expected])
    if "awk '/MESSAGE/" not in script:      # else the case printed its messages alone
        assert len(got) == len(expected)
        for k, (g, (w, _, tol)) in enumerate(zip(got, expected)):
            assert max(abs(a - b) for a, b in zip(g, w)) <= tol, (k, g, w)
    if '$1=""' in script:                   # the case's awk rebuilds each line's spacing
        messages = [re.sub(r"\s+", " ", m) for m in messages]
    if "-0\\.0000/0.0000" in script:        # the case's own sed, applied to ours too
        messages = [m.replace("-0.0000", "0.0000") for m in messages]
    assert messages == expected_messages(case_dir / "expected")
    modes = expected_planner_modes(case_dir / "expected")
    if modes:
        assert planner_modes(program, conformance_machine(tool_file)) == modes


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
