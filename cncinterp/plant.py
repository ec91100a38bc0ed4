"""Moved to :mod:`cncinterp.simulate.plant`; this name stays for existing imports."""

from .simulate.plant import *  # noqa: F401,F403
from .simulate.plant import AxisPlant, Plant, load_plant, plant_from_dict  # noqa: F401
