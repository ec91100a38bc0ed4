(Five-pointed star {5/2}, circumradius 10 mm: five sharp 36 degree tips)
G21 G90 G17
G0 X0.0000 Y10.0000
G1 X-5.8779 Y-8.0902 F7200
X9.5106 Y3.0902
X-9.5106 Y3.0902
X5.8779 Y-8.0902
X0.0000 Y10.0000
M2
