"""LinuxCNC tool-table files (--tool-table): the format, G43's offsets, G41/G42's diameter,
the file against the machine file's [tools], and every refusal's one line."""

import numpy as np
import pytest

from cncinterp.machine.config import machine_from_dict
from cncinterp.timing.interpolate import Stop
from cncinterp.program.tooltable import ToolTableError, read_tool_table, with_tool_table

from .conftest import refusal, segments

TABLE = """; LinuxCNC tool table
T1 P1 Z10.0 D6.0 ;6 mm end mill
t2 p2 x0.5 y-0.25 z+3.25 d3.175 q1 i0 j0

T3 P3 A2 U0 D1 ; an A offset
"""


def machine_with(tmp_path, text=TABLE, tools=None):
    path = tmp_path / "tool.tbl"
    path.write_text(text)
    base = machine_from_dict({"servo_period": 1e-3, "tools": tools or {}, "axes": {
        a: {"vmax": 100.0, "amax": 1000.0} for a in "xyz"}})
    return with_tool_table(base, path)


def test_the_format_is_read(tmp_path):
    path = tmp_path / "t.tbl"
    path.write_text(TABLE)
    tools = read_tool_table(path)
    assert sorted(tools) == [1, 2, 3]
    assert tools[1] == {"length": 10.0, "diameter": 6.0, "x": 0.0, "y": 0.0, "other": {}}
    assert tools[2] == {"length": 3.25, "diameter": 3.175, "x": 0.5, "y": -0.25, "other": {}}
    assert tools[3]["other"] == {"A": 2.0, "U": 0.0}


def test_g43_applies_x_y_and_z_offsets_and_g41_the_diameter(tmp_path):
    machine = machine_with(tmp_path)
    segs = [s for s in segments("G43 H2 G0 X0 Y0 Z0\nG49 G0 X0 Y0 Z0", machine)
            if not isinstance(s, Stop)]
    assert np.allclose(segs[0].end, [0.5, -0.25, 3.25]) and np.allclose(segs[1].end, 0)
    comp = [s for s in segments("G0 X-10 Y-5\nG41 D1 G1 X0 Y0 F100\nG1 X10", machine)
            if not isinstance(s, Stop)]
    assert np.allclose(comp[-1].end[:2], [10, 3])          # left of +X by the radius, 3 mm


def test_the_file_wins_over_the_machine_file_with_a_note(tmp_path):
    machine = machine_with(tmp_path, tools={"1": {"length": 99.0, "diameter": 1.0},
                                            "7": {"length": 7.0}})
    assert machine.tools[1]["length"] == 10.0 and machine.tools[7]["length"] == 7.0
    assert len(machine.notes) == 1 and "tool 1 replaces the machine file's entry" \
        in machine.notes[0]
    segs = [s for s in segments("G43 H7 G0 Z0", machine) if not isinstance(s, Stop)]
    assert np.allclose(segs[0].end, [0, 0, 7])


def test_a_nonzero_offset_on_an_axis_the_machine_lacks_is_refused_at_g43(tmp_path):
    exc = refusal("G43 H3", machine_with(tmp_path))
    assert exc.message == "G43 H3: tool 3's A offset (2) is on an axis this machine lacks"
    assert exc.line == 1
    assert segments("G41 D3 G1 X1 F60\nG40 G1 X2", machine_with(tmp_path))     # D is read


@pytest.mark.parametrize("text,message", [
    ("T1 Z1\nZ2 D1", "t.tbl:2: no tool number (T)"),
    ("T1 K2", "t.tbl:1: word 'K2': 'K' is not a tool-table letter (T P X Y Z A B C U V W "
              "D I J Q)"),
    ("T1 Zx", "t.tbl:1: word 'Zx': 'x' is not a number"),
    ("T1 Z1 Z2", "t.tbl:1: word Z appears twice"),
    ("T1.5 Z1", "t.tbl:1: T1.5 must be a whole number >= 0"),
    ("T-1 Z1", "t.tbl:1: T-1 must be a whole number >= 0"),
    ("T1 P0.5", "t.tbl:1: P0.5 must be a whole number >= 0"),
    ("T1 D-2", "t.tbl:1: diameter D-2 must not be negative"),
    ("T1 Z" + "9" * 400, "t.tbl:1: a value is too large"),
    ("T1 Z1\n\nT1 Z2", "t.tbl:3: tool 1 is also on line 1"),
])
def test_malformed_lines_are_one_line(tmp_path, text, message):
    path = tmp_path / "t.tbl"
    path.write_text(text)
    with pytest.raises(ToolTableError) as info:
        read_tool_table(path)
    assert str(info.value) == str(tmp_path / message)


def test_a_missing_file_is_one_line(tmp_path):
    with pytest.raises(ToolTableError) as info:
        read_tool_table(tmp_path / "none.tbl")
    assert str(info.value) == f"{tmp_path / 'none.tbl'}: No such file or directory"
