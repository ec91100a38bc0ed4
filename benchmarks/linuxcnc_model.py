"""The LinuxCNC planner model, now cncinterp.analysis.peers.linuxcnc (kept here for the benchmarks)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cncinterp.analysis.peers.linuxcnc import *  # noqa: E402,F401,F403
from cncinterp.analysis.peers.linuxcnc import linuxcnc_cycle_time  # noqa: E402,F401
