"""Command line: ``cncinterp plan part.nc -o traj.csv``.

The only package that knows about paths, '-', stderr and exit codes: data goes to stdout or
the output file, every human message to stderr, and a bad program ends with one line
``FILE:LINE: message`` and exit code 2, leaving no output file behind. Exit codes: 0 done,
2 bad input or an output that cannot be written (one line on stderr), 130 interrupted
(SIGINT), 143 terminated (SIGTERM); an interrupted run leaves no output file behind either.

Its modules: exits (exit codes, signals, the command group ``main``), params (click
parameter types), policy (one process or two, the CSV thread), options (the shared options),
streams (input, output, summary files), summaries (the text on stderr), warmup (the
background warm-up), and the commands: planning (plan, estimate), simulating (simulate),
reporting (report, plot), machines (machine import, presets). Each command imports what it
needs when it runs, so that ``cncinterp --help`` starts without numba.
"""

from __future__ import annotations

import os
import sys

#: One BLAS thread: numpy's (and scipy's) OpenBLAS otherwise starts a thread per core when
#: imported, 40 ms of CPU and more of wall time on 2 cores, for matrices far too small to
#: share out. A value the user sets is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from . import machines, planning, reporting, simulating  # noqa: E402, F401  (the commands)
from .exits import main  # noqa: E402  (after the BLAS setting: numpy is imported by config)

__all__ = ["main", "run"]


def run():
    """The console script: ``main``, then ``os._exit`` with its exit code once stdout and
    stderr are flushed (and, after a command that ran its kernels as Python because numba's
    cache was cold, the background warm-up started: warmup.spawn). Python's own shutdown
    frees numba's and LLVM's tables object by object, some 0.1 s of every command; every file
    cncinterp writes is closed (and put in place) before ``main`` returns, so nothing is lost
    by skipping it."""
    try:
        main()
        code = 0
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
        code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):      # a closed pipe (| head) or a closed stream
            pass
    jit = sys.modules.get("cncinterp.jit")
    if code == 0 and jit is not None and jit.ran_cold():
        from .warmup import spawn
        spawn()                            # numba's cache filled in the background
    os._exit(code)
