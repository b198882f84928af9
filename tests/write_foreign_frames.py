#!/usr/bin/python3
"""Writes particle frames as other programs do, for tests/test_particle_reader.cpp.

The flow is analytic, so the test can check every particle: a 4 x 4 stream of particles
(spacing H) moving at constant velocity VEL (metres per second, Spillway's Z-up axes), one new
row entering at x = 0 each frame, every particle kept until it is AGES frames old. Row r enters
at frame r; at frame f its particle (j, k) is at
    (0, j*H, Z0 + k*H) + VEL * (f - r) / FPS,        id = (r + ROW0) * 16 + j * 4 + k.
The same numbers are in the test (kH, kVel...); change both together.

Styles (each writes files numbered FIRST..LAST; the flow's frame f is file FIRST + f):
  splishsplash  binary little-endian, Y-up, metres, float x y z, int id, float velocity_x..z,
                plus density and pressure (ignored); named ParticleData_Fluid_<n>.ply (no padding),
                as SPlisHSPlasH's partio attributes (position, id, velocity) flattened to PLY.
  houdini       ASCII, Y-up, centimetres, another property order: uchar red green blue,
                double z x y, float vz vx vy, uint id; named fluid.<nnnn>.ply.
  bigendian     binary big-endian, Z-up, metres, double x y z, float vx vy vz, ushort/uint
                ids under `particle_id`, and an unrelated `face` element after the vertices;
                named be_<nnnn>.ply.
  noids         another flow: a rigid 4 x 4 x 4 block (spacing H, lower corner at the origin at frame
                0) moving at VEL, always in the same order; binary little-endian, Z-up, only
                x y z (float), no ids; named noid.<nnnn>.ply.
Usage: write_foreign_frames.py OUT_DIR STYLE FIRST LAST
"""
import os
import sys

import numpy as np

H = 0.02
FPS = 25.0
VEL = np.array([0.5, -0.05, 0.1])
Z0 = 0.2
AGES = 50  # a particle lives frames 0..AGES after it enters
ROW0 = 1000


def flow(f):
    """Frame f of the flow: ids (uint64), positions and velocities (N x 3, Z-up metres)."""
    rows = np.arange(f - AGES, f + 1)
    j, k = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    j, k = j.ravel(), k.ravel()
    r = np.repeat(rows, 16)
    jj, kk = np.tile(j, len(rows)), np.tile(k, len(rows))
    ids = ((r + ROW0) * 16 + jj * 4 + kk).astype(np.uint64)
    age = (f - r) / FPS
    pos = np.stack([np.zeros_like(age), jj * H, Z0 + kk * H], axis=1) + age[:, None] * VEL[None, :]
    vel = np.tile(VEL, (len(ids), 1))
    return ids, pos, vel


def y_up(v):
    """Z-up (x, y, z) to the Y-up axes of Houdini, Maya and SPlisHSPlasH: (x, z, -y)."""
    return np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)


def binary(path, endian, props, columns, trailer=b""):
    """A binary PLY: props [(type, name)], columns the matching arrays (one per property)."""
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    n = len(columns[0])
    header = "ply\nformat %s 1.0\ncomment written by write_foreign_frames.py\nelement vertex %d\n" % (fmt, n)
    header += "".join("property %s %s\n" % p for p in props)
    codes = {"float": "f4", "double": "f8", "int": "i4", "uint": "u4", "ushort": "u2", "uchar": "u1"}
    dtype = np.dtype([(name, endian + codes[t]) for t, name in props])
    if trailer:
        header += "element face 1\nproperty list uchar int vertex_indices\n"
    header += "end_header\n"
    record = np.zeros(n, dtype=dtype)
    for (_, name), c in zip(props, columns):
        record[name] = c
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(record.tobytes())
        out.write(trailer)


def splishsplash(path, ids, pos, vel):
    p, v = y_up(pos), y_up(vel)
    props = [("float", "x"), ("float", "y"), ("float", "z"), ("int", "id"), ("float", "velocity_x"),
             ("float", "velocity_y"), ("float", "velocity_z"), ("float", "density"), ("float", "pressure")]
    cols = [p[:, 0], p[:, 1], p[:, 2], ids, v[:, 0], v[:, 1], v[:, 2], np.full(len(ids), 1000.0), np.zeros(len(ids))]
    binary(path, "<", props, cols)


def houdini(path, ids, pos, vel):
    p, v = y_up(pos) * 100.0, y_up(vel) * 100.0  # centimetres
    lines = ["ply", "format ascii 1.0", "comment Houdini-style export", "element vertex %d" % len(ids),
             "property uchar red", "property uchar green", "property uchar blue",
             "property double z", "property double x", "property double y",
             "property float vz", "property float vx", "property float vy", "property uint id", "end_header"]
    for i in range(len(ids)):
        lines.append("30 60 200 %.17g %.17g %.17g %.9g %.9g %.9g %d" %
                     (p[i, 2], p[i, 0], p[i, 1], v[i, 2], v[i, 0], v[i, 1], ids[i]))
    with open(path, "w") as out:
        out.write("\r\n".join(lines[:3]) + "\r\n" + "\n".join(lines[3:]) + "\n")


def bigendian(path, ids, pos, vel):
    props = [("double", "x"), ("double", "y"), ("double", "z"), ("float", "vx"), ("float", "vy"), ("float", "vz"),
             ("uint", "particle_id")]
    trailer = bytes([3]) + np.array([0, 1, 2], dtype=">i4").tobytes()
    binary(path, ">", props, [pos[:, 0], pos[:, 1], pos[:, 2], vel[:, 0], vel[:, 1], vel[:, 2], ids], trailer)


def block(f):
    """Frame f of the rigid block: particle i = (a, b, c) with i = 16 a + 4 b + c."""
    a, b, c = np.meshgrid(np.arange(4), np.arange(4), np.arange(4), indexing="ij")
    grid = np.stack([a.ravel(), b.ravel(), c.ravel()], axis=1) * H
    return grid + VEL[None, :] * f / FPS


def noids(path, f):
    pos = block(f)
    binary(path, "<", [("float", "x"), ("float", "y"), ("float", "z")], [pos[:, 0], pos[:, 1], pos[:, 2]])


STYLES = {"splishsplash": (splishsplash, "ParticleData_Fluid_%d.ply"), "houdini": (houdini, "fluid.%04d.ply"),
          "bigendian": (bigendian, "be_%04d.ply"), "noids": (noids, "noid.%04d.ply")}


def main():
    out_dir, style, first, last = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    write, name = STYLES[style]
    os.makedirs(out_dir, exist_ok=True)
    for n in range(first, last + 1):
        if style == "noids":
            write(os.path.join(out_dir, name % n), n - first)
        else:
            write(os.path.join(out_dir, name % n), *flow(n - first))


if __name__ == "__main__":
    main()
