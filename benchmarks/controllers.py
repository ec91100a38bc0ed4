"""Chapter 3's two experiments for every controller: the circle (3.4.2) and the four corners
(3.4.3) on the Table 3.2 table.

    python benchmarks/controllers.py [--figures DIR]

Both programs are planned with Table 3.2's limits (200 mm/s, 5000 mm/s^2) at 100 mm/s, half
the axis speed; the circle's 3.175 mm radius makes that 31.5 rad/s, a quarter of the 126 rad/s
bandwidth. The table is samples/table3.2.toml (1000-line encoders, 4000 counts in quadrature, the
default derivative filter) in three variants: with an ideal sensor (the control laws alone), as given, and with
0.2 N m of Coulomb friction on both motors (9 % of the peak torque; the thesis blames
unmodelled friction for what its feedforward controllers left). Prints, per controller, the maximum contour error, the
steady-state contour error (the largest |error| while the reference has run at the
programmed feed for at least 10 / bandwidth) and the samples in current or voltage saturation;
then the feedforward controllers on a plan that keeps inside the Y motor's acceleration, and
the circle's maximum error against the derivative filter's cut-off. With --figures, writes the overlays of the thesis's figures 3.14, 3.15 and 3.18.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cncinterp.machine.config import load_machine  # noqa: E402
from cncinterp.simulate.controllers import CONTROLLERS, get_controller  # noqa: E402
from cncinterp.program.interpreter import read_lines  # noqa: E402
from cncinterp.output import ErrorsWriter  # noqa: E402
from cncinterp.servo.plant import load_plant  # noqa: E402
from cncinterp.pipeline.planner import plan_program  # noqa: E402
from cncinterp.servo import Simulator  # noqa: E402

FEED = 0.1                      # m/s
FIGURES = {
    "circle": [("fig3_14_circle_feedback.png", ["csc-sf", "csc-pd", "csc-pid", "ccc-sf",
                                               "lccc-sf", "tc-pd", "tc-pid"]),
               ("fig3_15_circle_feedforward.png", ["zpetc-csc-sf", "zpetc-csc-pd",
                                                  "zpetc-csc-pid", "tff-csc-pid",
                                                  "tff-tc-pid"])],
    "corners": [("fig3_18_corners.png", ["lccc-sf", "tff-csc-pid", "tff-tc-pid"])],
}


class Keep:
    """Writer that keeps t, the reference and the contour error (SI)."""

    def __init__(self, inner):
        self.inner = inner
        self.parts = []

    def write(self, cols):
        self.inner.write(cols)
        self.parts.append((cols["t"], cols["ref"], cols["e_contour"]))

    def arrays(self):
        return [np.concatenate([p[i] for p in self.parts]) for i in range(3)]


def reference(program, machine):
    chunks = []
    with open(program, "rb") as f:
        plan_program(read_lines(f, str(program)), machine, None, sink=chunks.append)
    return np.concatenate(chunks)


def steady_mask(t, ref, period, settle):
    speed = np.r_[0.0, np.hypot(*np.diff(ref, axis=0).T)] / period
    at_feed = speed > 0.999 * FEED
    # at feed for at least `settle` seconds: a running count of consecutive ticks
    run = np.zeros(len(t), int)
    count = 0
    for i, f in enumerate(at_feed):
        count = count + 1 if f else 0
        run[i] = count
    return run * period >= settle


def run(case, program, machine, plant, names, csv_dir=None):
    ref = reference(program, machine)
    rows = []
    for name in names:
        out = None
        if csv_dir is not None:
            out = open(Path(csv_dir) / f"{case}-{name}.csv", "wb")
        keep = Keep(ErrorsWriter(out, machine.servo_period))
        sim = Simulator(plant, get_controller(name), keep)
        sim.push(ref)
        s = sim.finish()
        if out is not None:
            out.close()
        t, r, e = keep.arrays()
        steady = steady_mask(t, r, machine.servo_period, 10.0 / plant.bandwidth)
        rows.append((name, 1e3 * s["max_contour_error_mm"],
                     1e6 * float(np.max(np.abs(e[steady]))) if steady.any() else float("nan"),
                     1e3 * s["rms_contour_error_mm"], s["saturated_samples"]))
    return rows


#: name -> [plant] overrides on top of samples/table3.2.toml
VARIANTS = {
    "ideal sensor": {"encoder_counts": 0},
    "Table 3.2": {},
    "+ 0.2 N m friction": {"coulomb": 0.2},
}


def plant_variant(machine, overrides):
    table = dict(machine.plant)
    for axis in ("x", "y"):
        keep = {k: v for k, v in table.get(axis, {}).items()
                if not (k.startswith("encoder_") and any(o.startswith("encoder_")
                                                        for o in overrides))}
        table[axis] = {**keep, **overrides}
    return load_plant(dataclasses.replace(machine, plant=table))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figures", type=Path, help="directory for the overlay PNGs")
    args = ap.parse_args()
    machine = load_machine(ROOT / "samples" / "table3.2.toml")
    names = list(CONTROLLERS)
    cases = {"circle": ROOT / "samples" / "thesis_circle.nc",
             "corners": ROOT / "samples" / "thesis_corners.nc"}
    with tempfile.TemporaryDirectory() as tmp:
        res = {}
        for variant, overrides in VARIANTS.items():
            plant = plant_variant(machine, overrides)
            for case, program in cases.items():
                csv_dir = tmp if (args.figures and variant == "Table 3.2") else None
                res[variant, case] = run(case, program, machine, plant, names, csv_dir)
        head = " | ".join(f"{v}: max / steady (saturated)" for v in VARIANTS)
        print(f"\nCircle, contour error in µm\n\n| controller | {head} |")
        print("| --- |" + " --- |" * len(VARIANTS))
        for i, name in enumerate(names):
            cells = " | ".join("{1:.1f} / {2:.1f} ({4})".format(*res[v, "circle"][i])
                               for v in VARIANTS)
            print(f"| {name} | {cells} |")
        head = " | ".join(f"{v}: max (saturated)" for v in VARIANTS)
        print(f"\nCorners, contour error in µm\n\n| controller | {head} |")
        print("| --- |" + " --- |" * len(VARIANTS))
        for i, name in enumerate(names):
            cells = " | ".join("{1:.1f} ({4})".format(*res[v, "corners"][i]) for v in VARIANTS)
            print(f"| {name} | {cells} |")
        # the Y motor reaches only Kt Imax pitch / Jy = 4.90 m/s^2: plan inside it
        slow = dataclasses.replace(machine, amax=np.full(2, 4800.0))
        plant = plant_variant(slow, {})
        ff = ["tff-csc-pid", "tff-tc-pid", "zpetc-csc-pid"]
        print("\nPlanned at 4800 mm/s^2 (inside the Y motor's 4900), Table 3.2 plant\n")
        print("| controller | circle max / steady µm | corners max µm | saturated |")
        print("| --- | --- | --- | --- |")
        c = run("circle", cases["circle"], slow, plant, ff)
        k = run("corners", cases["corners"], slow, plant, ff)
        for a, b in zip(c, k, strict=True):
            print(f"| {a[0]} | {a[1]:.1f} / {a[2]:.1f} | {b[1]:.1f} | {a[4]} / {b[4]} |")
        print("\nDerivative filter cut-off, circle max contour error µm (Table 3.2 plant)\n")
        cutoffs = (0.0, 500.0, 1000.0, 2000.0, 3000.0, 6000.0)
        print("| controller | sensor | " + " | ".join(f"{c:g} rad/s" for c in cutoffs) + " |")
        print("| --- | --- |" + " --- |" * len(cutoffs))
        for name in ("csc-sf", "tff-csc-pid"):
            for sensor, counts in (("ideal", 0), ("4000 counts", 4000), ("1000 counts", 1000)):
                cells = []
                for c in cutoffs:
                    table = {**machine.plant, "derivative_filter": c}
                    plant = plant_variant(dataclasses.replace(machine, plant=table),
                                          {"encoder_counts": counts})
                    cells.append(run("circle", cases["circle"], machine, plant, [name])[0][1])
                print(f"| {name} | {sensor} | " + " | ".join(f"{v:.1f}" for v in cells) + " |")
        if args.figures:
            from cncinterp.analysis.plot import plot_files
            args.figures.mkdir(parents=True, exist_ok=True)
            for case, figs in FIGURES.items():
                for fname, group in figs:
                    files = [str(Path(tmp) / f"{case}-{n}.csv") for n in group]
                    plot_files(files, str(args.figures / fname), machine, group)
                    print(f"wrote {args.figures / fname}")


if __name__ == "__main__":
    main()
