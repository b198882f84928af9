#!/usr/bin/python3
"""Writes the input frames of graphs/import_frames.yaml: a simulation "from outside".

Stands in for a cache exported from Houdini (or Blender, Maya): binary little-endian PLY,
Y-up, metres, frames numbered from 1 as Houdini's $F is, one file per frame with the point
attributes x y z, v (as vx vy vz) and id. The flow is analytic, not simulated: a sheet of
water 0.3 m wide and 3 particles deep runs along a flat channel at 0.6 m/s and falls off
its end (x = 0) under gravity; particles are gone once they fall below y = -0.5. Each
particle sways a little across the channel, so that no two groups the database captures
are exactly alike. 150 frames at 30 fps, about 1,700 particles per frame.

Usage (from the repository root):
    /usr/bin/python3 tools/make_import_example.py     # writes graphs/out/import_frames/source/
    build/bin/spillway run graphs/import_frames.yaml  # reads them; endless frames in graphs/out/import_frames/
"""
import os
import sys

import numpy as np

FPS = 30.0
FRAMES = 150          # files 1..150
H = 0.02              # particle spacing (m)
SPEED = 0.6           # along the channel (m/s): one row of particles enters per frame
CHANNEL = 1.0         # the channel runs from x = -CHANNEL to the edge at x = 0
ACROSS, DEEP = 15, 3  # particles across the channel (0.3 m) and in depth
G = 9.81
BOTTOM = -0.5         # particles below this height (Y-up) are gone
SWAY = 0.004          # amplitude of the sideways sway (m)


def frame(f):
    """Ids, positions and velocities at frame f (0-based), in Y-up axes: x along, y up, z across."""
    t = f / FPS
    fall_time = np.sqrt(2.0 * (-BOTTOM) / G)
    oldest = int(np.ceil((CHANNEL / SPEED + fall_time) * FPS))
    rows = np.arange(f - oldest, f + 1)
    r, a, d = np.meshgrid(rows, np.arange(ACROSS), np.arange(DEEP), indexing="ij")
    r, a, d = r.ravel(), a.ravel(), d.ravel()
    ids = ((r + 100000) * ACROSS * DEEP + a * DEEP + d).astype(np.uint32)
    age = t - r / FPS
    fall = np.maximum(age - CHANNEL / SPEED, 0.0)     # time since leaving the edge
    x = -CHANNEL + SPEED * age
    y = d * H + 0.01 - 0.5 * G * fall ** 2
    phase = 2.0 * np.pi * (0.7 * age + a / ACROSS)
    z = a * H - 0.5 * (ACROSS - 1) * H + SWAY * np.sin(phase)
    vel = np.stack([np.full_like(age, SPEED), -G * fall, SWAY * 2.0 * np.pi * 0.7 * np.cos(phase)], axis=1)
    keep = y >= BOTTOM
    return ids[keep], np.stack([x, y, z], axis=1)[keep], vel[keep]


def write_ply(path, ids, pos, vel):
    header = ("ply\nformat binary_little_endian 1.0\ncomment made by tools/make_import_example.py (Y-up, metres)\n"
              "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
              "property float vx\nproperty float vy\nproperty float vz\nproperty int id\nend_header\n" % len(ids))
    record = np.zeros(len(ids), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("vx", "<f4"), ("vy", "<f4"),
                                       ("vz", "<f4"), ("id", "<i4")])
    for k, name in enumerate("xyz"):
        record[name] = pos[:, k]
        record["v" + name] = vel[:, k]
    record["id"] = ids
    tmp = path + ".tmp"
    with open(tmp, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(record.tobytes())
    os.replace(tmp, path)


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "graphs", "out", "import_frames", "source")
    os.makedirs(out_dir, exist_ok=True)
    for n in range(1, FRAMES + 1):
        write_ply(os.path.join(out_dir, "fluid.%04d.ply" % n), *frame(n - 1))
    print("wrote %d frames to %s" % (FRAMES, out_dir))


if __name__ == "__main__":
    main()
