"""The timing stages: the path made into increments and times (thesis chapter 4).

records (typed arrays between the stages), kinds (window kinds of a knot), constraints
(per-axis and path limits as classes with their kernels' parameters), knots (long segments
in pieces), interpolate (stage 1: nominal increments), feedrate (stage 2: the feedrate
modulation), resample (the time law and the servo resampler), scurve and jerk (the jerk
limits), timeloss (the time split). Imports the stream and the path, never the program.
"""
