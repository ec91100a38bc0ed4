(Thesis 3.4.2 circle on Table 3.2: feed 100 mm/s, half the 200 mm/s axis speed.)
(r = 3.175 mm, so 100 mm/s is 31.5 rad/s, a quarter of the 126 rad/s bandwidth.)
(Two turns counter-clockwise, starting and ending at rest at the origin.)
G21 G90 G17 G94
G3 X0 Y0 I-3.175 J0 P2 F6000
M2
