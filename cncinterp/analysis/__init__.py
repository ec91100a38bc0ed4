"""What reads plans: the report, plots, and the models of peers' planners (grbl, LinuxCNC,
Klipper) for ``cncinterp estimate --like``.
"""
