(Thesis 5.6 corner: two orthogonal 2.5 mm legs at 0.12 m/s)
G21 G90 G17
G0 X0 Y0
G1 X2.5 F7200
G1 Y2.5
M2
