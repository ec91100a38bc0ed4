(Thesis 3.4.3 corner tracking on Table 3.2: a 10 mm square, four corners, feed 100 mm/s.)
(Starts and ends at rest at the origin, the middle of the bottom side. Exact path: G61.)
G21 G90 G17 G94 G61
G1 X5 Y0 F6000
G1 X5 Y10
G1 X-5 Y10
G1 X-5 Y0
G1 X0 Y0
M2
