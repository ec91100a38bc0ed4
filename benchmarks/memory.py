"""Peak memory of `cncinterp plan` on long, slow moves against samples/hsm_pocket.nc's, in
every mode: one process and two (--processes 1|2), --time-only, Parquet output, and the CSV
text's own thread (output.rows.RowStream).

    python benchmarks/memory.py            # the table below; --all adds the big arc's full plans
    python benchmarks/memory.py --quick    # G1 X100 F1 and the quarter circle only
    python benchmarks/memory.py --signals  # seconds from SIGTERM / SIGINT to the exit
    python benchmarks/memory.py --dwell    # G4 P10, P1000, P100000 between two moves

Each run is a fresh subprocess with the kernels compiled (CNCINTERP_KERNELS=compiled, after a
warm-up that fills numba's cache), under an address-space limit (4 GB) and a timeout, so that
a regression fails instead of swapping the machine; its peak RSS comes from os.wait4 (the
process and the front's forked child, whichever is larger). The CLI runs every mode but the
thread's, which the CLI turns off on a busy machine: that one calls planner.plan_program
with text_thread=True. The long moves run on the router1k preset (1 kHz, F in mm/min);
hsm_pocket runs on router1k too, the reference of each mode. Trajectories go to a temporary
folder (the big arc's to /dev/null: 188 M rows, some 20 GB of CSV).

``--dwell`` plans a dwell of P s between two short moves (``DWELL``, P ticks per ms on
router1k), before the first move and at the end, for P in ``DWELL_P``: peak RSS and wall time
of the CSV written to /dev/null (P100000 is 1e8 rows) and of ``--time-only``, one process,
after hsm_pocket's in the same modes (the bound's reference). Memory must stay flat and the
time grow linearly with P: wall s per million rows at rest.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRESET = "router1k"
LIMIT_BYTES = 4_000_000_000
TIMEOUT_S = 1800
BOUND = 1.3

#: name -> program text (None: the sample file)
PROGRAMS = {
    "hsm_pocket": None,
    "G1 X100 F1": "G1 X100 F1\nM2\n",
    "G2 X50 Y50 I50 J0 F1": "G2 X50 Y50 I50 J0 F1\nM2\n",
    "G1 X600 F1": "G1 X600 F1\nM2\n",
    "big arc": "g21\nf1\ng0x0y0z0\ng2 x2000 i[0.9995 * 1000]\nm2\n",
}
MODES = ("1 process", "2 processes", "time-only", "parquet", "CSV thread")
#: Where the dwell sits -> program text, P s in {p}
DWELL = {"between moves": "G1 X1 F600\nG4 P{p}\nG1 X2\nM2\n",
         "before the first": "G4 P{p}\nG1 X1 F600\nM2\n",
         "at the end": "G1 X1 F600\nG4 P{p}\nM2\n"}
DWELL_P = (10, 1000, 100000)

THREAD = r"""
import sys
from cncinterp.machine.config import preset
from cncinterp.program.interpreter import read_lines
from cncinterp.pipeline.planner import plan_program
program, name, out = sys.argv[1:4]
with open(program, "rb") as f, open(out, "wb") as o:
    plan_program(read_lines(f, program), preset(name), o, processes=1, text_thread=True)
"""


def _command(program, mode, out):
    """The argv of one run."""
    if mode == "CSV thread":
        return [sys.executable, "-c", THREAD, program, PRESET, out]
    cli = [sys.executable, "-m", "cncinterp.cli", "plan", program, "--preset", PRESET, "-q"]
    if mode == "time-only":
        return cli + ["--time-only", "--processes", "1"]
    if mode == "parquet":
        return cli + ["-o", out + ".parquet", "--processes", "1"]
    return cli + ["-o", out, "--processes", "2" if mode == "2 processes" else "1"]


def _env() -> dict:
    """The runs' environment: the kernels compiled, this checkout's cncinterp."""
    return dict(os.environ, CNCINTERP_KERNELS="compiled",
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def peak_rss(program, mode, out) -> tuple:
    """(peak RSS MB, wall s, exit code or "timeout") of one run."""
    env = _env()
    t0 = time.perf_counter()
    proc = subprocess.Popen(_command(program, mode, out), env=env, preexec_fn=_limit,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    timer = threading.Timer(TIMEOUT_S, proc.kill)
    timer.start()
    try:
        _, status, usage = os.wait4(proc.pid, 0)     # the child's and its children's peak
    finally:
        timer.cancel()
    proc.returncode = code = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    return usage.ru_maxrss / 1024.0, wall, "timeout" if code == -9 else code


def signal_delay(program, mode, sig, after_s=2.0, out=None) -> tuple:
    """(seconds from sending ``sig`` ``after_s`` s into the run to its exit, exit code,
    whether the previous output file is intact and no temporary file is left)."""
    folder = os.path.dirname(out)
    written = out + ".parquet" if mode == "parquet" else out      # as _command names it
    Path(written).write_bytes(b"previous\n")
    env = _env()

    def child():
        _limit()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    proc = subprocess.Popen(_command(program, mode, out), env=env, preexec_fn=child,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(after_s)
    sent = time.perf_counter()
    proc.send_signal(sig)
    code = proc.wait(timeout=TIMEOUT_S)
    delay = time.perf_counter() - sent
    clean = Path(written).read_bytes() == b"previous\n" and not any(
        name.endswith(".tmp") for name in os.listdir(folder))
    return delay, code, clean


def signals_table():
    """Print signal_delay for G1 X100 F1 in each mode but the thread's."""
    with tempfile.TemporaryDirectory() as tmp:
        program = os.path.join(tmp, "slow.nc")
        Path(program).write_text(PROGRAMS["G1 X100 F1"])
        out = os.path.join(tmp, "out.csv")
        peak_rss(program, "time-only", out)             # warm-up: numba's cache
        print("seconds from the signal (sent 2 s into `cncinterp plan` of G1 X100 F1, "
              f"--preset {PRESET}) to the exit; exit code; previous output intact, no temp file")
        for mode in MODES[:4]:
            cells = []
            for sig in (signal.SIGTERM, signal.SIGINT):
                delay, code, clean = signal_delay(program, mode, sig, out=out)
                cells.append(f"{sig.name} {delay:.2f} s exit {code} {'ok' if clean else 'LEFT'}")
            print(f"{mode:14s}" + "   ".join(cells), flush=True)


def dwell_table():
    """Print peak RSS and wall time of each DWELL program for each P of DWELL_P, the CSV
    written to /dev/null and --time-only, one process."""
    with tempfile.TemporaryDirectory() as tmp:
        program = os.path.join(tmp, "dwell.nc")
        Path(program).write_text(DWELL["between moves"].format(p=1))
        peak_rss(program, "1 process", os.devnull)         # warm-up: numba's cache
        print(f"peak RSS (MB) and wall s of `cncinterp plan --preset {PRESET} --processes 1` "
              "with a dwell of P s (P/1000 M rows at rest); in brackets, wall s per M rows "
              f"more than P{DWELL_P[0]}'s")
        print(f"{'dwell':18s}{'P':>8s}{'CSV to /dev/null':>30s}{'--time-only':>22s}")
        ref = [peak_rss(str(ROOT / "samples" / "hsm_pocket.nc"), mode, os.devnull)
               for mode in ("1 process", "time-only")]
        print(f"{'hsm_pocket (ref.)':18s}{'':8s}" + "".join(
            f"{f'{rss:.0f} MB {wall:.1f} s':>{w}s}" for (rss, wall, _), w in zip(ref, (30, 22))))
        for where, text in DWELL.items():
            first = {}
            for p in DWELL_P:
                Path(program).write_text(text.format(p=p))
                cells = []
                for mode in ("1 process", "time-only"):
                    rss, wall, code = peak_rss(program, mode, os.devnull)
                    first.setdefault(mode, (p, wall))
                    p0, wall0 = first[mode]
                    per = f" ({(wall - wall0) / ((p - p0) / 1000.0):.3f})" if p > p0 else ""
                    cells.append(f"{rss:.0f} MB {wall:.1f} s{per}" if code == 0 else
                                 f"exit {code} ({wall:.0f} s)")
                print(f"{where:18s}{p:>8d}{cells[0]:>30s}{cells[1]:>22s}", flush=True)


def main(argv):
    if "--signals" in argv:
        return signals_table()
    if "--dwell" in argv:
        return dwell_table()
    quick, full = "--quick" in argv, "--all" in argv
    names = ["hsm_pocket", "G1 X100 F1", "G2 X50 Y50 I50 J0 F1"]
    if not quick:
        names += ["G1 X600 F1", "big arc"]
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for name in names:
            text = PROGRAMS[name]
            if text is None:
                paths[name] = str(ROOT / "samples" / "hsm_pocket.nc")
            else:
                paths[name] = os.path.join(tmp, name.replace(" ", "_") + ".nc")
                Path(paths[name]).write_text(text)
        out = os.path.join(tmp, "out.csv")
        peak_rss(paths["hsm_pocket"], "1 process", out)      # warm-up: numba's cache
        print(f"peak RSS (MB) of `cncinterp plan --preset {PRESET}`, bound {BOUND}x "
              f"hsm_pocket's in the same mode; wall s in brackets")
        print(f"{'program':24s}" + "".join(f"{m:>22s}" for m in MODES))
        ref = {}
        for name in names:
            row = f"{name:24s}"
            for mode in MODES:
                target = out
                if name == "big arc":
                    if mode != "time-only" and not full:
                        row += f"{'(--all)':>22s}"
                        continue
                    target = os.devnull
                rss, wall, code = peak_rss(paths[name], mode, target)
                for leftover in (out, out + ".parquet"):
                    if os.path.exists(leftover):
                        os.unlink(leftover)
                ref.setdefault(mode, rss)
                ratio = rss / ref[mode]
                mark = "" if code == 0 and ratio <= BOUND else " !"
                cell = f"{rss:.0f} {ratio:.2f}x ({wall:.0f}){mark}" if code == 0 else \
                    f"exit {code}{mark}"
                row += f"{cell:>22s}"
            print(row, flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
