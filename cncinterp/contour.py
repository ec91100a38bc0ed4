"""Moved to :mod:`cncinterp.simulate.contour`; this name stays for existing imports."""

from .simulate.contour import contour_errors  # noqa: F401
