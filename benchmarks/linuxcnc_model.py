"""The LinuxCNC planner model (cncinterp.analysis.peers.linuxcnc, re-exported here for the
benchmarks), and, run as a script, its times beside LinuxCNC's measured ones (../shared/peers).

    python benchmarks/linuxcnc_model.py            # model vs LinuxCNC, every case
    python benchmarks/linuxcnc_model.py --ablate   # and with each planner rule switched off

Machine as ../shared/peers/MANIFEST.md gives it: X and Y 120 mm/s, 5000 mm/s^2, 40 us servo
period; "exact" is G61 (the model's tolerance 0), the others G64 P (Q = P). Times in s.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cncinterp.analysis.peers import linuxcnc as _model  # noqa: E402
from cncinterp.analysis.peers.linuxcnc import *  # noqa: E402,F401,F403
from cncinterp.analysis.peers.linuxcnc import linuxcnc_cycle_time  # noqa: E402,F401

PEERS = ROOT.parent / "shared" / "peers"
#: Rules of the model switched off one at a time (module constant, value that disables it).
ABLATIONS = {"no G61 kink mark": ("KINK_RATIO", 0.0),
             "no ramps": ("RAMP_FREQ", 1e12),
             "no G64 parabolic finalising": ("PARABOLIC_SHARE", 1.0)}


def cases(peers: Path):
    """(case, key, measured s, program lines) of linuxcnc.json."""
    times = json.loads((peers / "linuxcnc.json").read_text())["times"]
    for case, by in times.items():
        text = (peers / "programs" / f"{case}.nc").read_text()
        lines = list(enumerate(text.splitlines(), start=1))
        for key, want in by.items():
            yield case, key, want, ([(0, "G61")] if key == "exact" else []) + lines


def model_time(lines, key, machine):
    return linuxcnc_cycle_time(lines, machine, 0.0 if key == "exact" else float(key))


def ablated_time(lines, key, machine, name, value):
    """The model's time with the module constant ``name`` set to ``value``."""
    saved = getattr(_model, name)
    setattr(_model, name, value)
    try:
        return model_time(lines, key, machine)
    finally:
        setattr(_model, name, saved)


def main(argv=None):
    from cncinterp.machine.config import machine_from_dict

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ablate", action="store_true", help="also each rule switched off")
    parser.add_argument("--peers", type=Path, default=PEERS, help="folder of linuxcnc.json")
    args = parser.parse_args(argv)
    limits = {"vmax": 120.0, "amax": 5000.0}
    machine = machine_from_dict({"servo_period": 4e-5, "axes": {"x": limits, "y": limits}})
    extra = list(ABLATIONS) if args.ablate else []
    print("| case | setting | LinuxCNC s | model s | model/LinuxCNC - 1 |"
          + "".join(f" {name} |" for name in extra))
    print("| --- " * (5 + len(extra)) + "|")
    worst = 0.0
    for case, key, want, lines in cases(args.peers):
        got = model_time(lines, key, machine)
        worst = max(worst, abs(got / want - 1))
        row = f"| {case} | {key} | {want:.5f} | {got:.5f} | {100 * (got / want - 1):+.2f} % |"
        for name in extra:
            t = ablated_time(lines, key, machine, *ABLATIONS[name])
            row += f" {100 * (t / want - 1):+.2f} % |"
        print(row)
    print(f"worst |model/LinuxCNC - 1|: {100 * worst:.2f} %")


if __name__ == "__main__":
    main()
