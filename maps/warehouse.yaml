image: warehouse.pgm
mode: trinary
resolution: 0.03
origin: [-15.1, -25, 0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.1
