"""Fill numba's cache in the background after a command found it cold.

    python -m cncinterp.warm        # what cli.warmup.spawn() starts: compile every kernel

A command that ran its kernels as Python because numba's cache lacked them (jit.py's cold
budget) starts this module by name as it ends (``cli.warmup.spawn``): a detached process at
the lowest priority (nice 19), with no terminal and none of the command's pipes, plans and
simulates small built-in programs with the kernels compiled, as plan, simulate and report
call them (short and long programs, a corner tolerance, a CSV, the summary alone, one
controller of each frame), so that numba compiles each kernel into its cache once. Later
commands then start warm. It takes 15-45 s of CPU, once; a second one started meanwhile
exits at once (a lock file), and ``CNCINTERP_WARM=0`` turns it off. The output of any
command is the same either way: only where the kernels run changes.
"""

from __future__ import annotations

import hashlib
import os
import tempfile

def lock_path() -> str:
    """One lock per numba cache (NUMBA_CACHE_DIR, else this package's folder) and user."""
    where = os.environ.get("NUMBA_CACHE_DIR") or os.path.dirname(os.path.abspath(__file__))
    tag = hashlib.sha1(where.encode()).hexdigest()[:16]
    return os.path.join(tempfile.gettempdir(), f"cncinterp-warm-{os.getuid()}-{tag}.lock")


def programs() -> dict:
    """Built-in programs: a short one in XY (lines, arcs, a dwell; for the table of
    simulate too) and a CAM-like one over 4 KB in XYZ (planned in two processes) with a
    corner tolerance, a helix and an arc in XZ."""
    short = ("G21 G90 G17\nG0 X0 Y0\nG1 X2 F1200\nG3 X2 Y2 I0 J1\nG2 X0 Y2 R1.2\n"
             "G4 P0.01\nG1 X0 Y0\nM2\n")
    rows = ["G21 G90 G17 G64 P0.02", "G0 X0 Y0 Z1", "G1 Z0 F600", "F1500"]
    for i in range(400):
        x, y = (i % 40) * 0.25, (i // 40) * 0.5
        rows.append(f"G1 X{x:.3f} Y{y + 0.013 * (i % 3):.3f}")
        if i % 40 == 39:
            rows.append(f"G3 X{x:.3f} Y{y + 0.5:.3f} Z-0.1 I0 J0.25")
    rows += ["G18 G2 X0 Z0 I-4.875 K0.05", "G17"]
    return {"short.nc": short, "cam.nc": "\n".join(rows + ["M2"]) + "\n"}


def commands(tmp: str) -> list:
    """The CLI commands of the warm-up, with their files in ``tmp``."""
    def path(name):
        return os.path.join(tmp, name)

    null = os.devnull
    out = [["plan", path("short.nc"), "-o", path("short.csv"), "--summary", null],
           ["plan", path("cam.nc"), "-o", null],
           ["plan", path("cam.nc"), "--tolerance", "0.02", "--processes", "1", "-o", null],
           ["plan", path("cam.nc"), "--time-only"],
           ["simulate", path("short.csv"), "--preset", "table3.2", "--controller",
            "tff-csc-pid", "-o", null]]
    for controller in ("lccc-sf", "ccc-sf", "tc-pid", "zpetc-csc-pid"):
        out.append(["simulate", path("short.nc"), "--preset", "table3.2", "--controller",
                    controller, "-o", null])
    return [args + ["-q"] for args in out]


def main():
    """Compile every kernel into numba's cache, once per cache at a time (see the module
    docstring)."""
    import fcntl

    os.environ["CNCINTERP_KERNELS"] = "compiled"      # read when jit.py is imported, below
    os.nice(19)
    with open(lock_path(), "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return                           # another warm-up is at it
        from .cli import main as cli

        with tempfile.TemporaryDirectory() as tmp:
            for name, text in programs().items():
                with open(os.path.join(tmp, name), "w") as f:
                    f.write(text)
            for args in commands(tmp):
                try:
                    cli(args, standalone_mode=False)
                except Exception:            # noqa: BLE001  (a warm-up never reports)
                    continue


if __name__ == "__main__":
    main()
