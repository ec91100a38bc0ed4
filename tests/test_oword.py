"""The O-word executor and macro layer (oword.py): control flow, subroutines (O-word, M98/M99,
name.ngc files), errors with their line, streaming in bounded memory, and programs through the
interpreter, the planner and the CLI against LinuxCNC's behaviour (its interp tests where they
are present)."""

import re
import tracemalloc

import pytest

from cncinterp.program import line_compiler, oword
from cncinterp.timing.interpolate import Stop
from cncinterp.program.interpreter import Interpreter
from cncinterp.program.oword import expand
from cncinterp.program.parameters import Parameters
from cncinterp.stream.errors import GCodeError

from .conftest import SHARED, lines_of
from .expanding import error, run, texts

INTERP = SHARED / "linuxcnc-interp"


# -- control flow ----------------------------------------------------------------------------------

def test_while_if_elseif_else():
    prog = """#1=0
o1 while [#1 LT 4]
  o2 if [#1 EQ 0]
    G1 X10
  o2 elseif [#1 EQ 1]
    G1 X11
  o2 elseif [#1 EQ 2]
    G1 X12
  o2 else
    G1 X13
  o2 endif
  #1=[#1+1]
o1 endwhile
G1 Y1"""
    out = run(prog)
    assert [t.strip() for _, t in out] == ["G1 X10", "G1 X11", "G1 X12", "G1 X13", "G1 Y1"]
    assert [n for n, _ in out] == [4, 6, 8, 10, 14]


def test_do_while_runs_once_and_repeat_counts():
    assert texts("o1 do\nG1 X1\no1 while [0]") == ["G1 X1"]
    assert texts("o<r> repeat [3]\nG1 X1\no<r> endrepeat") == ["G1 X1"] * 3
    assert texts("o<r> repeat [0]\nG1 X1\no<r> endrepeat\nG1 Y2") == ["G1 Y2"]


def test_break_and_continue_in_each_loop():
    body = "#1=[#1+1]\no9 if [#1 EQ 2]\no1 {kw}\no9 endif\nG1 X#1\n"
    loops = {"while": ("o1 while [#1 LT 4]\n", "o1 endwhile"),
             "do": ("o1 do\n", "o1 while [#1 LT 4]"),
             "repeat": ("o1 repeat [4]\n", "o1 endrepeat")}
    for kind, (head, tail) in loops.items():
        brk = texts("#1=0\n" + head + body.format(kw="break") + tail + "\nG1 Y1")
        assert brk == ["g1 x1.0", "G1 Y1"], kind
        cont = texts("#1=0\n" + head + body.format(kw="continue") + tail + "\nG1 Y1")
        assert cont == ["g1 x1.0", "g1 x3.0", "g1 x4.0", "G1 Y1"], kind


def test_nested_do_while_break_as_linuxcnc():
    """LinuxCNC's do-while-break test: break leaves only its own loop."""
    prog = """#<a>=0
o100 do
  #<a>=[#<a>+1]
  #<b>=0
  o200 do
    #<b>=[#<b>+1]
    G1 X#<a> Y#<b>
    o200 break
    G1 Z9
  o200 while [#<b> LT 3]
o100 while [#<a> LT 3]"""
    assert texts(prog) == ["g1 x1.0 y1.0", "g1 x2.0 y1.0", "g1 x3.0 y1.0"]


def test_sub_call_arguments_locals_and_return_values():
    prog = """o10 sub
  #<local> = [#1 * 2]
  #31 = 7
  G1 X#<local> Y#2 Z#3
  o11 if [#1 GT 5]
    o11 return [#1 * 10]
  o11 endif
o10 endsub [-1]
#1=100
o10 call [2] [3]
G1 X#1 Y#<_value> Z#31
o10 call [6]
G1 X#<_value> Y#<_value_returned>"""
    assert texts(prog) == ["g1 x4.0 y3.0 z0.0", "g1 x100.0 y-1.0 z7.0",
                           "g1 x12.0 y0.0 z0.0", "g1 x60.0 y1.0"]
    assert error("o1 sub\n#<x>=1\no1 endsub\no1 call\nG1 X#<x>").line == 5   # locals gone


def test_plain_return_clears_value():
    prog = "o1 sub\no1 endsub [5]\no2 sub\no2 endsub\no1 call\nG1 X#<_value>\no2 call\n" \
           "G1 X#<_value> Y#<_value_returned>"
    assert texts(prog) == ["g1 x5.0", "g1 x0.0 y0.0"]


def test_named_and_computed_labels_and_subs_after_main():
    prog = "#<n>=2\no#<n> call\no<Named Sub> call\nM2\no2 sub\nG1 X2\no2 endsub\n" \
           "o<named sub> sub\nG1 Y3\no<named sub> endsub"
    out = run(prog)
    assert out == [(6, "G1 X2"), (9, "G1 Y3"), (4, "M2")]


def test_sub_from_file_in_program_dir_and_search_path(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (tmp_path / "here.ngc").write_text("o<here> sub\nG1 X#1\no<there> call\no<here> endsub\n")
    (lib / "there.ngc").write_text("(lib)\no<there> sub\nG1 Y5\n#1=[1/0]\no<there> endsub\nM2\n")
    err = error("G0 X0\no<here> call [4]", program_dir=str(tmp_path), search_path=[str(lib)])
    assert err.line == 2 and err.message == "there.ngc:4: Attempt to divide by zero"
    out = []
    with pytest.raises(GCodeError):
        for item in expand(lines_of("G0 X0\no<here> call [4]"), Parameters(),
                           program_dir=str(tmp_path), search_path=[str(lib)]):
            out.append(item)
    assert out == [(1, "G0 X0"), (2, "g1 x4.0"), (2, "G1 Y5")]   # call line for file lines


def test_m98_m99_fanuc_subprograms():
    prog = "#1=0\nM98 P1 L3\nG1 X#1\nM98 P1 L0\nM30\nO1\n#1=[#1+1]\nG1 Y#1\nM99"
    assert texts(prog) == ["g1 y1.0", "g1 y2.0", "g1 y3.0", "g1 x3.0", "M30"]
    assert texts("M98 P[5*2]\nM30\nO10\nG1 X1\nM99") == ["G1 X1", "M30"]
    assert texts("O1 (main program title)\nG1 X1\nM99\nG1 X2") == ["G1 X1"]  # M99 ends main


def test_block_delete_and_percent():
    assert texts("/G1 X1\nG1 Y1") == ["G1 X1", "G1 Y1"]
    assert texts("/G1 X1\nG1 Y1", block_delete=True) == ["G1 Y1"]
    assert texts("%\nG1 X1\n%\nG1 X2") == ["G1 X1"]


def test_plain_lines_pass_unchanged():
    prog = "G21 G90\n(a comment with O and #)\nG1 X1.5 Y-2 F600 ; note\nM9\nG2 X0 Y0 I1 J0"
    assert run(prog) == [(i, t) for i, t in lines_of(prog)]


# -- errors ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("prog, line, message", [
    ("G0 X0\nG1 X[1/0]", 2, "Attempt to divide by zero"),
    ("G1 X[1 MOD 0]", 1, "Attempt to divide by zero"),
    ("G0 X0\n#1=SQRT[-1]", 2, "Negative argument to sqrt"),
    ("G1 X LN[0]", 1, "Zero or negative argument to ln"),
    ("G1 X ACOS[2]", 1, "Argument to acos out of range"),
    ("G1 X[-8**0.5]", 1, "Attempt to raise negative to non integer power"),
    ("G0 X0\no5 call", 2, "Unknown subroutine O5"),
    ("o<nowhere> call", 1, "Unknown subroutine O<nowhere>"),
    ("G0\no1 sub\nG1 X1", 2, "missing endsub of O1"),
    ("G0\no1 return", 2, "O1 return outside a subroutine"),
    ("o1 endsub", 1, "O1 endsub outside a subroutine"),
    ("o1 sub\no1 call\no1 endsub\no1 call", 2, "Too many nested subroutine calls"),
    ("G1 X[1+]", 1, "Bad number format"),
    ("G1 X[1+2", 1, "Unclosed expression"),
    ("G1 X[1 FOO 2]", 1, "Unknown operation starting with f"),
    ("#1 = SQRT 4", 1, "Left bracket missing after unary operation name"),
    ("#1 2", 1, "Equal sign missing in parameter setting"),
    ("G0 X EXISTS[1]", 1, "Expected # reading parameter"),
    ("G0 X EXISTS[#<foo]", 1, "Named parameter not terminated"),
    ("G1 (open", 1, "Unclosed comment found"),
    ("o1 while [1]\nG1 X1", 1, "missing O1 endwhile"),
    ("o1 if [0]\nG1 X1", 1, "missing O1 elseif or else or endif"),
    ("o1 if [1]\nG1 X1", 1, "missing O1 endif"),
    ("o1 endwhile", 1, "O1 endwhile without a matching O1 while"),
    ("o1 break", 1, "O1 break outside an O1 loop"),
    ("o1 sub\no2 sub\no2 endsub\no1 endsub", 2, "Nested subroutine definition"),
    ("M98", 1, "Found 'm98' code with no P-word"),
    ("O1 call\nM30\nO1\nM99", 1, "Fanuc 'O....' subroutine must be called with 'M98'"),
    ("M98 P1\nM30\nO1 sub\nO1 endsub", 1, "RS274NGC 'O... sub' subroutine must be called"),
])
def test_errors_name_their_line(prog, line, message):
    err = error(prog)
    assert (err.line, err.message[:len(message)]) == (line, message)


def test_endless_loop_without_motion_is_stopped(monkeypatch):
    monkeypatch.setattr(oword, "MAX_IDLE_BLOCKS", 1000)
    err = error("#1=0\no1 while [1]\n#1=[#1+1]\no1 endwhile")
    assert err.line in (2, 3, 4) and "endless loop" in err.message
    moving = "#1=0\no1 while [#1 LT 3000]\n#1=[#1+1]\nG1 X#1\no1 endwhile"
    assert len(texts(moving)) == 3000          # axis words reset the count


# -- streaming -------------------------------------------------------------------------------------

def test_lazy_first_lines_before_a_failing_source():
    def source():
        yield 1, "G1 X1"
        yield 2, "o1 repeat [2]"
        yield 3, "G1 Y#1"
        raise RuntimeError("source failed")
    out = []
    with pytest.raises(RuntimeError):
        for item in expand(source(), Parameters()):
            out.append(item)
    assert out == [(1, "G1 X1"), (3, "g1 y0.0")]


def _loop(iterations):
    return f"#1=0\no1 while [#1 LT {iterations}]\nG1 X[#1 MOD 7] F600\n#1=[#1+1]\n" \
           "o1 endwhile\nM2"


def test_long_loop_runs_in_bounded_memory():
    def peak(n):
        tracemalloc.start()
        count = sum(1 for _ in expand(lines_of(_loop(n)), Parameters()))
        peak_b = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert count == n + 1            # the loop's G1 lines and M2
        return peak_b
    small, large = peak(2_000), peak(40_000)
    assert large < small + 200_000, (small, large)   # no growth with the iteration count


def test_while_loop_first_line_before_the_body_is_read():
    def source():
        yield 1, "o1 while [1]"
        yield 2, "G1 X1"
        raise RuntimeError("not read yet")
    gen = expand(source(), Parameters())
    assert next(gen) == (2, "G1 X1")


# -- through the interpreter -----------------------------------------------------------------------

def test_macro_program_gives_the_plain_program_segments(xy):
    macro_prog = """G21 G90 F#<_feed>
#<side> = 10
#<n> = 4
o<square> sub
  G1 X[#1] Y[#2]
  G1 X[#1 + #<_side>] Y[#2]
  G1 X[#1 + #<_side>] Y[#2 + #<_side>]
  G2 X[#1] Y[#2 + #<_side>] R[#<_side> / 2]
o<square> endsub
#<_side> = #<side>
#1 = 0
o1 while [#1 LT #<n>]
  o<square> call [#1 * 12] [SIN[30] * 2]
  #1 = [#1 + 1]
o1 endwhile
M2"""
    plain = ["G21 G90 F600"]
    for i in range(4):
        x, y = i * 12, 1
        plain += [f"G1 X{x} Y{y}", f"G1 X{x + 10} Y{y}", f"G1 X{x + 10} Y{y + 10}",
                  f"G2 X{x} Y{y + 10} R5"]
    plain.append("M2")
    p = Parameters()
    p["_feed"] = 600
    got = list(Interpreter(xy).run(expand(lines_of(macro_prog), p)))
    want = list(Interpreter(xy).run(lines_of("\n".join(plain))))
    assert len(got) == len(want) == 18
    for a, b in zip(got, want):
        assert type(a) is type(b)
        if not isinstance(a, Stop):
            assert a.end == pytest.approx(b.end, abs=1e-9)


# -- LinuxCNC's conformance programs (skipped when absent) -----------------------------------------

_TRAVERSE = re.compile(r"STRAIGHT_(?:TRAVERSE|FEED)\(([^)]*)\)")


def _expected_points(case):
    text = (INTERP / case / "expected").read_text()
    return [[float(v) for v in m.group(1).split(",")[:3]] for m in _TRAVERSE.finditer(text)]


def _expanded_points(case):
    """End points of the G0/G1 lines the expansion writes (modal X Y Z, program units)."""
    program = INTERP / case / "test.ngc"
    pos, points = [0.0, 0.0, 0.0], []
    for _, t in expand(lines_of(program.read_text()), Parameters(), str(program.parent)):
        words = dict(re.findall(r"([a-z])([-+.0-9]+)", t.lower().split("(")[0].split(";")[0]))
        if float(words.get("g", -1)) in (0.0, 1.0):
            pos = [float(words.get(a, pos[i])) for i, a in enumerate("xyz")]
            points.append(list(pos))
    return points


@pytest.mark.skipif(not INTERP.is_dir(), reason="LinuxCNC interp tests not present")
@pytest.mark.parametrize("case", ["exists", "namedparam-bug424", "oword-bug315-p2"])
def test_linuxcnc_moves(case):
    assert _expanded_points(case) == _expected_points(case)


@pytest.mark.skipif(not INTERP.is_dir(), reason="LinuxCNC interp tests not present")
@pytest.mark.parametrize("name", ["exists-1", "exists-2", "exists-3", "exists-4", "exists-5",
                                  "exists-6", "exists-7", "nested"])
def test_linuxcnc_bad_programs_refused_with_their_message(name):
    text = (INTERP / "bad" / f"{name}.ngc").read_text()
    first = text.splitlines()[0]
    expected = first.lstrip(";").strip().strip("()")
    with pytest.raises(GCodeError) as info:
        run(text)
    assert info.value.message.lower().startswith(expected.lower()[:20])


def test_cli_plans_a_macro_program_with_a_subroutine_folder(tmp_path):
    from click.testing import CliRunner

    from cncinterp.cli import main

    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "side.ngc").write_text("o<side> sub\nG1 X[#1] F600\no<side> endsub\n")
    prog = tmp_path / "part.ngc"
    prog.write_text("G21 G90\no1 repeat [2]\no<side> call [5]\nG1 X0\no1 endrepeat\nM2\n")
    args = ["plan", str(prog), "--preset", "table5.1", "-o", str(tmp_path / "t.csv"), "-q",
            "--summary", str(tmp_path / "s.json")]
    refused = CliRunner().invoke(main, args)
    assert refused.exit_code == 2 and "part.ngc:3: Unknown subroutine O<side>" in refused.output
    ok = CliRunner().invoke(main, args + ["--subroutine-path", str(lib)])
    assert ok.exit_code == 0, ok.output
    import json
    assert json.loads((tmp_path / "s.json").read_text())["path_length_mm"] == \
        pytest.approx(20.0, abs=0.01)      # 4 strokes of 5 mm


def test_nine_nested_calls_allowed_the_tenth_refused():
    def prog(depth):
        return f"o1 sub\no2 if [#1 LT {depth}]\no1 call [#1 + 1]\no2 endif\nG1 X#1\n" \
               "o1 endsub\no1 call [1]"
    assert texts(prog(9))[0] == "g1 x9.0"
    err = error(prog(10))
    assert err.line == 3 and err.message.startswith("Too many nested subroutine calls")


_SAID = re.compile(r"\(\s*(debug|print)\s*,([^)]*)\)", re.IGNORECASE)


def _said(case, program="test.ngc"):
    """What the expansion's (DEBUG,...) and (PRINT,...) comments say, as rs274 | awk prints
    them: a DEBUG text whole, a PRINT text without its first word (awk drops a field)."""
    folder = INTERP / case
    subs = [str(folder / "subs")] if (folder / "subs").is_dir() else []
    said = []
    for _, t in run((folder / program).read_text(), program_dir=str(folder), search_path=subs):
        for kind, text in _SAID.findall(t):
            words = text.split()
            said.append(" ".join(words if kind.lower() == "debug" else words[1:]))
    return said


def _expected_said(case):
    said = []
    for row in (INTERP / case / "expected").read_text().splitlines():
        m = re.search(r'MESSAGE\("(.*)"\)', row)
        if m:
            said.append(" ".join(m.group(1).split()))
        elif row.strip() and "N....." not in row:
            said.append(" ".join(row.split()))
    return said


@pytest.mark.skipif(not INTERP.is_dir(), reason="LinuxCNC interp tests not present")
@pytest.mark.parametrize("case", [
    "do-while-break", "oword-bug315", "return-value", "sub-call-from-sub", "subs-follow-main",
    "m98m99/02-variables", "m98m99/05-M98-loops", "m98m99/07-nested-subs",
    "m98m99/08-sub-follows-main", "m98m99/10-M98-P001"])
def test_linuxcnc_messages(case):
    """The order and values of LinuxCNC's DEBUG/PRINT output: control flow, call scopes,
    return values and M98 loops, checked through what the program prints."""
    assert _said(case) == _expected_said(case)


def test_million_iteration_loop_plans_its_first_rows_at_once_in_bounded_memory(xy):
    """Issue 11 item 6 through the planner: the rows of a 10^6-iteration while loop (minutes
    to expand whole) reach the sink at once, and traced memory after 120 000 rows is no more
    than after 30 000."""
    from cncinterp.pipeline.planner import plan_program

    prog = "G21 G90 F600\n#1=0\no1 while [#1 LT 1000000]\nG1 X[[#1 MOD 2] * 0.5] Y0\n" \
           "#1=[#1+1]\no1 endwhile\nM2"

    class Enough(Exception):
        pass

    def peak(rows_wanted):
        rows = [0]

        def sink(chunk):
            rows[0] += len(chunk)
            if rows[0] >= rows_wanted:
                raise Enough
        tracemalloc.start()
        with pytest.raises(Enough):
            plan_program(lines_of(prog), xy, None, sink=sink)
        peak_b = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return peak_b
    peak(1000)                                   # warm caches (numba, compiled lines)
    small, large = peak(30_000), peak(120_000)
    assert large < 1.2 * small + 1_000_000, (small, large)


def test_plain_cam_lines_take_the_fast_path(monkeypatch):
    """No compilation for a plain program's lines (the macro layer's cost on plain CAM
    output is one substring test per line)."""
    def refuse(text):
        raise AssertionError(f"compiled {text!r}")
    monkeypatch.setattr(oword, "compile_line", refuse)
    monkeypatch.setattr(line_compiler, "compile_line", refuse)
    prog = "G21 G90 G17\nG0 X0 Y0 Z5\nG1 Z-1 F300\nG2 X10 Y0 I5 J0\nM9\nM3 S1000\nG1 X1.5 Y-2\nM2"
    assert run(prog) == lines_of(prog)
