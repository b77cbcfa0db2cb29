#!/usr/bin/env python3
"""Writes demo_scene.obj: a 60 x 40 m ground plate with four gable-roofed buildings.

Z up, metres, faces counter-clockwise seen from outside (outward normals). The ground is the
object "ground" (viewtour-surface tags meshes named ground/terrain as ground); every building is
a closed solid with a floor. Deterministic: running it again gives the same bytes.
Usage: datasets/demo/make_demo_scene.py [output.obj]
"""
import math
import os
import sys

GROUND = (60.0, 40.0, 5.0)  # size x, size y, grid step (m)
# (centre x, centre y, width along the ridge, depth, wall height, ridge height, rotation deg)
BUILDINGS = [
    (14.3, 12.1, 14.0, 9.0, 6.0, 9.5, 0.0),
    (41.7, 13.4, 11.0, 8.0, 4.5, 7.5, 90.0),
    (16.2, 31.6, 10.0, 7.0, 9.0, 12.0, 30.0),
    (44.1, 32.3, 16.0, 10.0, 7.5, 10.5, -15.0),
]


class Obj:
    def __init__(self):
        self.lines = []
        self.count = 0

    def obj(self, name):
        self.lines.append(f"o {name}")

    def vertex(self, p):
        self.lines.append("v {:.4f} {:.4f} {:.4f}".format(*p))
        self.count += 1
        return self.count  # OBJ indices are 1-based

    def face(self, *idx):  # a convex polygon, counter-clockwise seen from outside
        for i in range(1, len(idx) - 1):
            self.lines.append(f"f {idx[0]} {idx[i]} {idx[i + 1]}")


def ground(out):
    sx, sy, step = GROUND
    nx, ny = int(sx / step), int(sy / step)
    out.obj("ground")
    ids = [[out.vertex((i * step, j * step, 0.0)) for i in range(nx + 1)] for j in range(ny + 1)]
    for j in range(ny):
        for i in range(nx):
            out.face(ids[j][i], ids[j][i + 1], ids[j + 1][i + 1])
            out.face(ids[j][i], ids[j + 1][i + 1], ids[j + 1][i])


def building(out, n, cx, cy, w, d, h, hr, rot_deg):
    c, s = math.cos(math.radians(rot_deg)), math.sin(math.radians(rot_deg))

    def v(x, y, z):  # local (ridge along x, centred) -> world; a rotation keeps the winding
        return out.vertex((cx + c * x - s * y, cy + s * x + c * y, z))

    x0, x1, y0, y1 = -w / 2, w / 2, -d / 2, d / 2
    out.obj(f"building_{n}")
    a, b, cc, dd = v(x0, y0, 0), v(x1, y0, 0), v(x1, y1, 0), v(x0, y1, 0)
    a2, b2, c2, d2 = v(x0, y0, h), v(x1, y0, h), v(x1, y1, h), v(x0, y1, h)
    r0, r1 = v(x0, 0, hr), v(x1, 0, hr)
    out.face(a, dd, cc, b)          # floor (faces down)
    out.face(a, b, b2, a2)          # wall -y
    out.face(b, cc, c2, r1, b2)     # gable +x
    out.face(cc, dd, d2, c2)        # wall +y
    out.face(dd, a, a2, r0, d2)     # gable -x
    out.face(a2, b2, r1, r0)        # roof slope -y
    out.face(c2, d2, r0, r1)        # roof slope +y


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__),
                                                               "demo_scene.obj")
    out = Obj()
    out.lines.append("# viewtour demo scene (datasets/demo/make_demo_scene.py): Z up, metres")
    ground(out)
    for n, b in enumerate(BUILDINGS, 1):
        building(out, n, *b)
    with open(path, "w", newline="\n") as f:
        f.write("\n".join(out.lines) + "\n")


if __name__ == "__main__":
    main()
