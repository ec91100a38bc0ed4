"""Parameters (parameters.py): numbered, named, predefined and the read-only #<_hal[...]> and
#<_ini[...]> ones, as programs read and set them and as the interpreter keeps them current."""

import math

import pytest

from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter
from cncinterp.program.oword import expand
from cncinterp.program.parameters import ParameterError, Parameters
from cncinterp.stream.errors import GCodeError

from .conftest import lines_of
from .expanding import error, run, texts, value


def test_numbered_named_and_indirect_parameters():
    out = texts("#1=2\n#2=99\n#<Tool Dia> = 6\nG1 X#1 Y##1 Z#<tooldia> F#<_f>", params=_with(f=300))
    assert out == ["g1 x2.0 y99.0 z6.0 f300.0"]


def _with(**named):
    p = Parameters()
    for name, v in named.items():
        p["_" + name] = v
    return p


def test_assignments_take_effect_after_the_line():
    p = Parameters()
    assert texts("#1=5 G1 X#1\n#2=#1 #1=7 #3=#1\nG1 X#2 Y#3 Z#1", params=p) == \
        ["g1 x0.0", "g1 x5.0 y5.0 z7.0"]


def test_unset_numbered_reads_zero_and_unset_named_is_an_error():
    assert value("#5220") == 0.0
    err = error("G0 X1\nG1 X#<nope>")
    assert err.line == 2 and "#<nope>" in err.message


def test_parameter_out_of_range_and_exists():
    assert error("#5603=1").message == "Parameter number out of range"
    assert texts("#<a>=1\nG0 X EXISTS[#<a>] Y EXISTS[#<b>] Z EXISTS[#5602] A EXISTS[#5603]") \
        == ["g0 x1.0 y0.0 z1.0 a0.0"]


def test_parameters_api_for_the_interpreter():
    p = Parameters()
    p[5420] = 12.5
    assert p[5420] == 12.5 and p.number(5420.0) == 12.5
    p["_Global Name"] = 1
    assert p["_globalname"] == 1.0 and "_GLOBALNAME" in p and "other" not in p
    with pytest.raises(ParameterError):
        p[0] = 1


def test_system_parameters_written_between_lines_are_current():
    """Lazy: the consumer updates #5420 after each line and a later line reads it."""
    p = Parameters()
    got = []
    for n, t in expand(lines_of("G1 X4\nG1 X[#5420 + 1]"), p):
        got.append(t)
        p[5420] = 4.0
    assert got == ["G1 X4", "g1 x5.0"]


def test_predefined_named_parameters():
    p = Parameters()
    p[5420], p[5422], p[5400] = 1.5, -2.0, 3.0
    prog = "o1 sub\nG1 X#<_call_level>\no1 endsub\nG1 X#<_x> Z#<_Z> F#<_current_tool>\n" \
           "o1 call\nG1 X#<_call_level> Y#<_line>"
    assert texts(prog, params=p) == ["g1 x1.5 z-2.0 f3.0", "g1 x1.0", "g1 x0.0 y6.0"]
    assert "_x" in p and "_nothing" not in p


def test_plan_reads_system_parameters_the_interpreter_keeps_current(xy):
    """Through planner.plan_program: #5420 (current X) after a move, #<_y> alias."""
    from cncinterp.pipeline.planner import plan_program

    prog = "G21 G90 G1 X5 Y2 F600\nG1 X[#5420 + 1] Y[#<_y> * 2]"
    summary = plan_program(lines_of(prog), xy, None)
    assert summary["path_length_mm"] == pytest.approx(math.hypot(5, 2) + math.hypot(1, 2),
                                                      abs=0.01)   # corner


def test_hal_and_ini_names_read_the_provided_values_folded():
    params = Parameters()
    params.provide({"_hal[plasmac.cut-feed-rate]": 3000.0, "_INI[VARS] Toolchange_X": 10})
    assert texts("G1 X#<_ini[vars]toolchange_x> F#<_HAL[plasmac.cut-feed-rate]>",
                 params=params) == ["g1 x10.0 f3000.0"]
    assert texts("(debug, #<_hal[plasmac.cut-feed-rate]> #<_hal[nope]>)",
                 params=params) == ["(debug, 3000.000000 ######)"]
    assert texts("#1=EXISTS[#<_hal[nope]>] #2=EXISTS[#<_hal[plasmac.cut-feed-rate]>]\n"
                 "G1 X#1 Y#2", params=params) == ["g1 x0.0 y1.0"]


def test_a_hal_name_not_given_names_both_ways_to_give_it():
    with pytest.raises(GCodeError) as info:
        run("G1 X1\nF#<_hal[plasmac.cut-feed-rate]>")
    assert info.value.line == 2
    assert info.value.message == (
        "Named parameter #<_hal[plasmac.cut-feed-rate]> not defined: give it in the machine "
        "file's [parameters] table (\"_hal[plasmac.cut-feed-rate]\" = VALUE) or with --param "
        "'_hal[plasmac.cut-feed-rate]=VALUE'")


@pytest.mark.parametrize("name", ["_ini[vars]x", "_hal[a.b]"])
def test_hal_and_ini_names_are_read_only(name):
    params = Parameters()
    params.provide({name: 1.0})
    with pytest.raises(GCodeError) as info:
        run(f"#<{name}> = 3.1415", params=params)
    assert info.value.message == f"Cannot assign to read-only parameter #<{name}>"


def test_machine_parameters_reach_the_interpreter():
    from cncinterp.machine.config import machine_from_dict

    machine = machine_from_dict({"servo_period": 1e-3, "parameters": {"_hal[x.pos]": 4.0},
                                 "axes": {a: {"vmax": 1.0, "amax": 1.0} for a in "xy"}})
    segs = [s for s in Interpreter(machine).run(lines_of("G0 X#<_hal[x.pos]>"))
            if not isinstance(s, Stop)]
    assert segs[0].end.tolist() == [4.0, 0.0]
