"""Parse speed: source lines per second through the block reader (cncinterp.program.words.read_block:
pygcode's tokenizer and LinuxCNC's checks), the macro layer (cncinterp.program.oword.expand) and the
G-code interpreter, with and without the macro stage, for plain CAM programs and macro-heavy
ones; and the macro layer's cost, and that of the macro layer and the interpreter together,
as shares of `plan`'s wall time.

    python benchmarks/parse_speed.py            # everything (about a minute)
    python benchmarks/parse_speed.py --quick    # fewer repeats, a 100 000-iteration loop
    python benchmarks/parse_speed.py --pathological   # only the lines that must not be slow

Plain programs: samples/hsm_pocket.nc and ../shared/gcode/grbl_HSM_test.nc (1758 lines each;
expanded 50 times over for the lines/s figure, best of 5; the macro cost is that time less a
bare iteration of the same lines; the interpreter's share is its time with the macro stage,
which includes the block reader, as a share of plan's wall time and, steadier on a loaded
machine, of its CPU time). Macro-heavy: the shared pete-restall_Enclosure.nc (O-word
subroutines), a generated spiral (a subroutine of SIN/COS expressions called in a while loop),
20 000 distinct expression lines (each compiled once: they share one shape), and a while loop
of a million iterations (two lines each: a G1 with an expression and a parameter assignment),
whose peak memory is taken from getrusage before and after.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "gcode"
PLAIN = [ROOT / "samples" / "hsm_pocket.nc", SHARED / "grbl_HSM_test.nc"]
SUBS = SHARED / "pete-restall_Enclosure.nc"     # a CAM program with O-word subroutines

SPIRAL = """G21 G90 G17 F1200
#<turns> = {turns}
#<pitch> = 0.5
o<point> sub
  #<r> = [#1 * #<_pitch> / 360]
  G1 X[#<r> * COS[#1]] Y[#<r> * SIN[#1]]
o<point> endsub
#<_pitch> = #<pitch>
#<a> = 0
o10 while [#<a> LT [#<turns> * 360]]
  o<point> call [#<a>]
  #<a> = [#<a> + 3]
o10 endwhile
M2
"""

LOOP = "#1=0\no1 while [#1 LT {n}]\nG1 X[#1 MOD 100] F600\n#1=[#1+1]\no1 endwhile\nM2\n"


def _lines(text):
    return list(enumerate(text.splitlines(), start=1))


def _best(fn, repeats, cpu=False):
    """Best wall time of ``repeats`` runs (s); with ``cpu``, (best wall, best CPU time)."""
    wall = proc = float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        proc = min(proc, time.process_time() - c0)
    return (wall, proc) if cpu else wall


def _drain(items):
    n = 0
    for _ in items:
        n += 1
    return n


def plain_table(machine, repeats):
    """Lines/s of reading, macro expansion and interpretation for plain CAM programs."""
    from cncinterp.program.interpreter import Interpreter
    from cncinterp.program.oword import expand
    from cncinterp.program.parameters import Parameters
    from cncinterp.pipeline.planner import plan_program
    from cncinterp.stream.errors import GCodeError
    from cncinterp.program.words import read_block

    print("plain programs (expand: the program 50 times over, best of 5; plan: best of 2, "
          "no CSV; share: of plan's wall time, and of its CPU time)")
    print(f"{'program':26s} {'lines':>5s} {'read l/s':>9s} {'expand l/s':>10s} "
          f"{'interp l/s':>10s} {'+macro l/s':>10s} {'plan s':>6s} {'macro s':>8s} "
          f"{'macro':>6s} {'+interp':>7s} {'cpu':>6s}")
    for path in PLAIN:
        if not path.exists():
            continue
        lines = _lines(path.read_text(errors="replace"))
        many = lines * 50
        try:
            t_interp = _best(lambda: _drain(Interpreter(machine).run(lines, expanded=True)),
                             repeats)
        except GCodeError as exc:
            print(f"{path.name:28s} refused by the interpreter: {exc.line}: {exc.message}")
            continue
        t_read = _best(lambda: _drain(read_block(n, t) for n, t in lines), repeats)
        t_expand = _best(lambda: _drain(expand(many, Parameters())), 5)
        t_base = _best(lambda: _drain(iter(many)), 5)
        t_both, c_both = _best(lambda: _drain(Interpreter(machine).run(
            expand(lines, Parameters()), expanded=True)), repeats, cpu=True)
        # plan: best of 2, the first a warm-up
        t_plan, c_plan = _best(lambda: plan_program(lines, machine, None), 2, cpu=True)
        macro_s = (t_expand - t_base) / 50
        n = len(lines)
        print(f"{path.name:26s} {n:5d} {n / t_read:9.0f} {50 * n / t_expand:10.0f} "
              f"{n / t_interp:10.0f} {n / t_both:10.0f} {t_plan:6.3f} {macro_s:8.5f} "
              f"{100 * macro_s / t_plan:5.2f}% {100 * t_both / t_plan:6.2f}% "
              f"{100 * c_both / c_plan:5.2f}%")


def macro_table(machine, repeats, loop_n):
    """Lines/s for macro-heavy programs; time and peak memory of a long while loop."""
    from cncinterp.program.interpreter import Interpreter
    from cncinterp.program.oword import expand
    from cncinterp.program.parameters import Parameters

    print("\nmacro-heavy programs")
    def rates(lines):
        """Lines out, best expansion time and best time through the interpreter (s); the
        interpreter takes the expanded lines as they are (expanded=True), not a second pass."""
        n_out = _drain(expand(lines, Parameters()))
        t_expand = _best(lambda: _drain(expand(lines, Parameters())), repeats)
        t_both = _best(lambda: _drain(Interpreter(machine).run(expand(lines, Parameters()),
                                                               expanded=True)), repeats)
        return n_out, t_expand, t_both

    if SUBS.exists():
        lines = _lines(SUBS.read_text(errors="replace"))
        n_out, t_expand, t_both = rates(lines)
        print(f"{SUBS.name} ({len(lines)} lines, {n_out} out): expand {len(lines) / t_expand:.0f}"
              f" lines/s, through the interpreter {len(lines) / t_both:.0f} lines/s")
    n_out, t_expand, t_both = rates(_lines(SPIRAL.format(turns=40)))
    print(f"spiral sub in a while loop: {n_out} lines out, expand {n_out / t_expand:.0f} "
          f"lines/s, through the interpreter {n_out / t_both:.0f} lines/s")
    distinct = [(i + 1, f"G1 X[#1 + {i * 0.001:.3f}] Y[#2 * 2.5 + {i}] F#<_f>")
                for i in range(20000)]
    params = Parameters()
    params["_f"] = 600.0
    t_distinct = _best(lambda: _drain(expand(distinct, params)), repeats)
    print(f"20000 distinct lines G1 X[#1 + i/1000] Y[#2 * 2.5 + i]: expand "
          f"{len(distinct) / t_distinct:.0f} lines/s")
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    first = None
    count = 0
    for _ in expand(_lines(LOOP.format(n=loop_n)), Parameters()):
        if first is None:
            first = time.perf_counter() - t0
        count += 1
    t_loop = time.perf_counter() - t0
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    executed = 2 * loop_n + 2 * (loop_n + 1)       # G1 + assignment, while + endwhile
    print(f"while loop of {loop_n} iterations: {t_loop:.2f} s ({executed / t_loop:.0f} "
          f"source lines/s executed, {count / t_loop:.0f} lines/s out), first line after "
          f"{1000 * first:.2f} ms, peak RSS grew {(rss1 - rss0) / 1024:.1f} MB")


def pathological_table(machine):
    """Lines that a quadratic reader would take seconds over: each is refused or read in
    time linear in its length (the tests check what is refused, this prints how fast)."""
    from cncinterp.program import words
    from cncinterp.program.interpreter import Interpreter
    from cncinterp.stream.errors import GCodeError

    def refuse_program(text):
        try:
            list(Interpreter(machine).run([(1, text)]))
        except GCodeError as e:
            return e.message
        return "accepted"

    def refuse_block(text):
        try:
            return f"{len(words.read_block(1, text).g)} G codes"
        except GCodeError as e:
            return e.message[:40]

    codes = "".join(f"G{n}" for n in range(100, 1000))[:words.MAX_BLOCK]
    cases = [("a 6 MB line", refuse_program, "G1" + " X1" * 2_000_000, 2.0),
             ("a 4000-digit malformed number", refuse_block, "G1X" + "9" * 4000 + "..", 0.25),
             ("a 4000-digit malformed fraction", refuse_block, "G1X-." + "1" * 4000 + ".", 0.25),
             ("a full-length line of G codes", refuse_block, codes, 0.5)]
    for name, fn, text, budget in cases:
        t = _best(lambda: fn(text), 3)
        print(f"{name}: {1000 * t:.1f} ms (budget {1000 * budget:.0f} ms): {fn(text)[:50]}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--pathological", action="store_true",
                    help="only the lines that must be refused or read in linear time")
    args = ap.parse_args()
    from cncinterp.machine.config import load_machine

    machine = load_machine(str(ROOT / "samples" / "mill3.toml"))
    pathological_table(machine)
    if args.pathological:
        return
    repeats = 1 if args.quick else 3
    plain_table(machine, repeats)
    macro_table(machine, repeats, 100_000 if args.quick else 1_000_000)


if __name__ == "__main__":
    sys.exit(main())
