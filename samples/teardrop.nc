(Teardrop of two G5 cubic splines: tip on the right, X reversal on the left)
(Table 4.1 limits: cncinterp plan samples/teardrop.nc --preset table4.1)
G21 G90 G17
G0 X20 Y0
G5 X0 Y0 I-10 J8 P0 Q8 F7200
G5 X20 Y0 P-10 Q-8
M2
