#!/usr/bin/env python3
"""Draws examples/data/warehouse.pgm, a small map_server map of a warehouse (no randomness).

40 m x 24 m at 0.1 m per pixel: unknown space (grey 205) around the building, 0.2 m outer
walls, seven rows of 1 m racks with 3 m aisles and a 3 m cross aisle, and an office with a
door on the right. Run from this folder: python3 warehouse.py
"""

W, H, RES = 400, 240, 0.1
FREE, WALL, UNKNOWN = 254, 0, 205


def px(m):
    return int(round(m / RES))


# Image row 0 is the top (y = 24 m); `put` takes map metres with y up.
img = [[UNKNOWN] * W for _ in range(H)]


def put(x0, y0, x1, y1, v):
    for y in range(px(y0), px(y1)):
        for x in range(px(x0), px(x1)):
            img[H - 1 - y][x] = v


put(1.0, 1.0, 39.0, 23.0, WALL)
put(1.2, 1.2, 38.8, 22.8, FREE)
for x in (6, 10, 14, 18, 22, 26):
    put(x, 5.0, x + 1, 11.0, WALL)
    put(x, 14.0, x + 1, 20.0, WALL)
# The office: a wall at x = 31 from y = 12 up, its door at y 15..18.
put(31.0, 12.0, 31.2, 22.8, WALL)
put(31.0, 15.0, 31.2, 18.0, FREE)
put(31.2, 12.0, 38.8, 12.2, WALL)

with open("warehouse.pgm", "wb") as f:
    f.write(b"P5\n# stl-zero example warehouse (examples/data/warehouse.py)\n%d %d\n255\n" % (W, H))
    f.write(bytes(v for row in img for v in row))
