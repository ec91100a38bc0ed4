"""Models of other controllers' planners (grbl 1.1, LinuxCNC, Klipper), for the cycle time
those controllers would take on a program: ``cncinterp estimate --like NAME``
(estimate.py). Each follows its controller's published algorithm; blocks.py has what they
share."""
