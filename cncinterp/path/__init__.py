"""The path stage: the stream's segments made into a path within the tolerance, before any
timing (thesis chapter 5).

budget (the tolerance budget: what each stage may take of the band), parabola (the corner
blend and its kernels), smooth (corner blends within the tolerance), band (the band stage:
short segments merged into a smoother polyline within G64 Q). Imports the stream only.
"""
