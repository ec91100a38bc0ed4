"""The program side: G-code text in, the stream (cncinterp.stream) out.

words (the block reader), macro (parameters, expressions, O-words), gcode (the interpreter:
modal state, offsets, motion into segments), cycles (G81-G89), offsets (G92, G10, G54-G59.3),
cutter (G41/G42), nurbs (G5.2), polar (@ ^), bounds (sanity bounds on words), tooltable
(LinuxCNC's tool table). Imports only the stream, the machine and portable_math.
"""
