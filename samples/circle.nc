(Full circle, radius 2 mm, at 0.12 m/s: the axis accelerations limit the speed)
G21 G90 G17
G0 X2 Y0
G3 X2 Y0 I-2 J0 F7200
M2
