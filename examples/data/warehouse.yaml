# A map_server map of a small warehouse (drawn by warehouse.py).
image: warehouse.pgm
mode: trinary
resolution: 0.1
origin: [-5.0, -3.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.25
