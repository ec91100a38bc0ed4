"""Wall time of README's quick-start commands on a fresh install (numba's cache empty) and
warm, against the 3 s target of issue 19 §6.

    python benchmarks/cold_start.py              # cold and warm, 3 runs of each
    python benchmarks/cold_start.py --repeat 5
    python benchmarks/cold_start.py --cold-only
    python benchmarks/cold_start.py --warmed     # also after the background warm-up

Each command runs as README gives it, through the shell, in a temporary folder holding a link
to samples/ (so its outputs land there); cncinterp is the package this script belongs to
(``python -m cncinterp.cli``, with PYTHONPATH pointing at it). Cold: every run of every
command gets its own empty ``NUMBA_CACHE_DIR``, which numba then uses instead of the
``__pycache__`` folders beside the sources, as after ``pip install``; a command later in the
list does not profit from an earlier one. Warm: one cache, filled by a first unmeasured run of
each command. Warmed (``--warmed``): one cache filled by ``python -m cncinterp.warm``, the
warm-up a cold command starts in the background (its time is printed), so that the commands'
times there show whether it compiled what they need. No measured command starts that
warm-up (``CNCINTERP_WARM=0``). ``cat part.nc | cncinterp plan -`` is left out (README names
no such file).
Figures are ranges (min-max) over the runs, wall time and CPU time (user + system of all the
command's processes: what an idle machine's wall time approaches); the machine's load is
printed before and after.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Wall-time target (s) of each command on a fresh install.
TARGET_S = 3.0
CNC = f"{sys.executable} -m cncinterp.cli"

#: (label, shell command with ``cncinterp``), in README's order: later ones read earlier
#: ones' outputs (plot reads lccc.csv and tff.csv).
COMMANDS = [
    ("plan corner", "cncinterp plan samples/corner.nc -o corner.csv --summary corner.json"),
    ("plan teardrop", "cncinterp plan samples/teardrop.nc --preset table4.1 -o teardrop.csv"),
    ("plan hsm_pocket 0.02", ("cncinterp plan samples/hsm_pocket.nc --machine "
                              "samples/mill3.toml --tolerance 0.02 -o pocket.csv")),
    ("simulate circle", ("cncinterp simulate samples/thesis_circle.nc --machine "
                         "samples/table3.2.toml --controller tff-csc-pid -o circle_errors.csv "
                         "--summary circle_errors.json")),
    ("plan | simulate lccc", ("cncinterp plan samples/thesis_corners.nc --machine "
                              "samples/table3.2.toml -q | cncinterp simulate - --machine "
                              "samples/table3.2.toml --controller lccc-sf > lccc.csv")),
    ("simulate corners", ("cncinterp simulate samples/thesis_corners.nc --machine "
                          "samples/table3.2.toml --controller tff-csc-pid -q -o tff.csv")),
    ("plot", "cncinterp plot lccc.csv tff.csv -o corners.png"),
    ("report hsm_pocket", "cncinterp report samples/hsm_pocket.nc -o report.html"),
]


def run(command: str, cwd: Path, cache: Path) -> tuple[float, float]:
    """Wall time and CPU time (user + system, all its processes) in s of ``command`` in
    ``cwd`` with numba's cache in ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join([str(ROOT)] + [p for p in os.environ.get(
               "PYTHONPATH", "").split(os.pathsep) if p])}
    env.pop("CNCINTERP_KERNELS", None)
    env["CNCINTERP_WARM"] = "0"          # no background warm-up between the measurements
    shell = command.replace("cncinterp ", CNC + " ")
    if shell.startswith("python "):
        shell = sys.executable + shell[len("python"):]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    r = subprocess.run(["bash", "-o", "pipefail", "-c", shell], cwd=cwd, env=env, check=False,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode:
        sys.exit(f"{command}: exit code {r.returncode}\n{r.stderr}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def measure(cwd: Path, tmp: Path, repeat: int, mode: str) -> list[list[tuple]]:
    """(wall, CPU) times (s) of each command over ``repeat`` rounds of the whole list, with
    numba's cache (mode) "cold": empty for each run; "warm": filled by a first run of each
    command; "warmed": filled by ``python -m cncinterp.warm`` (the background warm-up a cold
    command starts), whose own times are printed."""
    shared = tmp / f"numba-{mode}"
    if mode == "warm":
        for _, command in COMMANDS:
            run(command, cwd, shared)
    elif mode == "warmed":
        wall, cpu = run("python -m cncinterp.warm", cwd, shared)
        print(f"python -m cncinterp.warm (nice 19) into an empty cache: {wall:.1f} s wall, "
              f"{cpu:.1f} s CPU")
    times = [[] for _ in COMMANDS]
    for r in range(repeat):
        for i, (_, command) in enumerate(COMMANDS):
            cache = tmp / f"numba-cold-{r}-{i}" if mode == "cold" else shared
            times[i].append(run(command, cwd, cache))
    return times


def load() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def span(values) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.2f}" if hi - lo < 0.005 else f"{lo:.2f}-{hi:.2f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cold-only", action="store_true")
    parser.add_argument("--warmed", action="store_true",
                        help="also the commands after python -m cncinterp.warm")
    args = parser.parse_args()
    print(f"load average before: {load()}  ({os.cpu_count()} CPUs)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cwd = tmp / "work"
        cwd.mkdir()
        (cwd / "samples").symlink_to(ROOT / "samples")
        cold = measure(cwd, tmp, args.repeat, "cold")
        warm = None if args.cold_only else measure(cwd, tmp, args.repeat, "warm")
        warmed = measure(cwd, tmp, args.repeat, "warmed") if args.warmed else None
    print(f"wall time and CPU time (user + system) in s, min-max over {args.repeat} runs; "
          f"target {TARGET_S:g} s of wall time cold")
    print(f"{'command':22s} {'cold wall':>12s} {'':4s} {'cold CPU':>11s} {'warm wall':>11s} "
          f"{'warm CPU':>11s}" + (f" {'warmed wall':>11s} {'warmed CPU':>11s}" if warmed
                                   else ""))
    for i, (label, _) in enumerate(COMMANDS):
        walls, cpus = zip(*cold[i], strict=True)
        verdict = "ok" if max(walls) <= TARGET_S else "OVER"
        row = f"{label:22s} {span(walls):>12s} {verdict:4s} {span(cpus):>11s}"
        for other in (warm, warmed):
            if other:
                o_walls, o_cpus = zip(*other[i], strict=True)
                row += f" {span(o_walls):>11s} {span(o_cpus):>11s}"
        print(row)
    print(f"load average after: {load()}")


if __name__ == "__main__":
    main()
