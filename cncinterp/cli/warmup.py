"""Start the background warm-up of numba's cache (``python -m cncinterp.warm``, warm.py) by
name, detached: the CLI does not import warm.py, which runs the CLI's commands."""

from __future__ import annotations

import os
import subprocess
import sys

#: The environment variable that turns the background warm-up off ("0").
SWITCH = "CNCINTERP_WARM"


def enabled() -> bool:
    """Whether spawn() may start a warm-up (``CNCINTERP_WARM`` is not "0", kernels not
    pinned to Python)."""
    return os.environ.get(SWITCH, "1") != "0" and \
        os.environ.get("CNCINTERP_KERNELS", "") != "python"


def spawn():
    """Start ``python -m cncinterp.warm`` detached (its own session, no stdin, stdout or
    stderr of ours), unless turned off; returns at once."""
    if not enabled():
        return
    env = {**os.environ, "CNCINTERP_KERNELS": "compiled", SWITCH: "0"}
    try:
        subprocess.Popen([sys.executable, "-m", "cncinterp.warm"], env=env,
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        pass                                 # no warm-up: the next command compiles
