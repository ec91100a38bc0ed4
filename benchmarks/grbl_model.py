"""The grbl 1.1 planner model, now cncinterp.analysis.peers.grbl (kept here for the benchmarks).

    python benchmarks/grbl_model.py        # the router machine's closed-form checks
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cncinterp.analysis.peers.grbl import *  # noqa: E402,F401,F403
from cncinterp.analysis.peers.grbl import ARC_TOLERANCE_D, Unsupported, grbl_cycle_time  # noqa: E402,F401


def router():
    """The 1 kHz router of issue 10: x/y 100 mm/s, 1000 mm/s^2; z 50 mm/s, 500 mm/s^2."""
    from cncinterp.machine.config import preset
    return preset("router1k")


if __name__ == "__main__":
    import pytest
    sys.exit(pytest.main(["-q", str(Path(__file__).resolve().parents[1] / "tests"
                                    / "test_peers.py")]))
