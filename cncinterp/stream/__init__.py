"""The seam between the program and the planner: the one stream of items the interpreter
emits and the planning packages consume (docs/pipeline.md).

In program order, each item is one of (``items.Item``):

    segments.Line, segments.Arc, segments.Bezier   motion along a path (mm), at ``feed``
                                                   (mm/s; ``rapid`` for G0), from source
                                                   ``line``, with the tolerance in force
                                                   (``blend``, ``merge``: mm, or None),
                                                   whether jmax applies (``jerk``) and, on a
                                                   machine with axes beyond X Y Z, its axis
                                                   letters (``machine_axes``)
    items.Stop(line, hold, reason)                 come to rest, then dwell ``hold`` s
    items.Event(line, word)                        a non-motion word (tool, spindle)
    items.LeadHold(hold)                           rest before the first motion (s)

``errors.GCodeError(line, message)`` is the error of a line, raised by whichever stage
finds it; ``axes.AxisLayout`` says which coordinates a segment's vectors hold. Nothing here
imports from program/, path/, timing/ or pipeline/; they import this. Like LinuxCNC's
canonical interface (STRAIGHT_FEED, ARC_FEED, SET_MOTION_CONTROL_MODE), a segment carries
everything the planner needs to know about its line, so the planner never reads the
interpreter's state.
"""
