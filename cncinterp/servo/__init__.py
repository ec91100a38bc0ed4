"""The servo simulation of thesis chapter 3: a reference trajectory through a controller and
the biaxial table, one module per job.

    from cncinterp.servo import Simulator, get_controller, load_plant
    sim = Simulator(load_plant(machine), get_controller("tff-csc-pid"), writer)
    for pos_mm in chunks:                  # reference positions (m, 2+) mm, servo period
        sim.push(pos_mm)
    summary = sim.finish()

- plant.py: the table (Table 3.2), integrated exactly between samples;
- regulators.py: SF, PD, PID and the contour PID (Table 3.1) as state-space blocks;
- frames.py: where errors are measured and regulators act (CSC, TC, CCC, LCCC), and the
  reference's tangent and curvature;
- feedforwards.py: TFF (a function of the reference) and ZPETC (a stateful prefilter);
- controllers.py: the table of named controllers, each a frame, regulators and feedforward;
- loop.py: the compiled closed loop;
- contour.py: the contour error, the signed shortest distance to the reference path;
- simulator.py: streaming the reference through all of it, block by block.
"""

from .contour import contour_errors
from .controllers import CONTROLLERS, Controller, get_controller
from .frames import path_frame
from .plant import Plant, load_plant, plant_from_dict
from .simulator import BLOCK, CONTOUR_HORIZON, Simulator

__all__ = ["BLOCK", "CONTOUR_HORIZON", "CONTROLLERS", "Controller", "Plant", "Simulator",
           "contour_errors", "get_controller", "load_plant", "path_frame", "plant_from_dict"]

