"""Moved to :mod:`cncinterp.simulate.controllers`; this name stays for existing imports."""

from .simulate.controllers import CONTROLLERS, Controller, get_controller  # noqa: F401
