#!/usr/bin/env python3
"""Self-test of tools/measure_seams.py on synthetic particle frames (plain asserts; exit 0 = pass).

    /usr/bin/python3 tools/test_measure_seams.py

Writes small particle files in a temporary folder in the Writer's HDF5 layout (docs/formats.md,
Particles::save in core/src/particles.cpp: root attributes `type` = "particles" and `time`;
datasets `origin` f64[3], `ids` u64[N], `positions` f32[N,3] offsets from the origin,
`velocities` f32[N,3], optional `weight` f32[N]) and in its PLY layout (nodes/io/ply.cpp), for a
steady "source": a jittered lattice in a 2 m channel moving along +x at 1 m/s, wrapping round
with new ids, 30 fps. The channel sits at x = 100..102 m with the origin off zero, so a reader
that forgot the origin would find nothing in range. Checks:

 0. PLY (binary and ASCII) and HDF5 give the same frame; frame patterns; a missing and a
    malformed file exit with status 2 and name the file; the CLI writes JSON and the PNG.
 1. an endless set that is an independent realisation of the source: cell ratios near 1,
    no thin frames, count and flux ratios near 1, small KS, classifier near 0.5;
 2. a doubled slab moving downstream: p99 near 2, the cell classifier tells it apart; with
    weight 0.5 on both copies (a cross-fade) the weighted ratio is back near 1 and only the
    unweighted count ratio shows the excess;
 3. a hole slab moving downstream: thin frames;
 4. particles placed inside a sphere: exactly those deeper than r_p/2 are counted.
"""
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import measure_seams as ms  # noqa: E402

import h5py  # noqa: E402

ORIGIN = np.array([100.0, -0.5, 0.25])        # the frames' origin (offsets are stored from it)
X0 = 100.0                                    # the channel's upstream end, absolute x
L, DX, DY, DZ, NX, NY, NZ = 2.0, 0.01, 0.04, 0.04, 200, 10, 3
N = NX * NY * NZ
V, FPS = 1.0, 30.0
FRAMES = 60


class Lattice:
    """A steady flow: base particles on a jittered lattice, advected at V, wrapping in x."""

    def __init__(self, seed):
        rng = np.random.default_rng(seed)
        ix, iy, iz = np.meshgrid(np.arange(NX), np.arange(NY), np.arange(NZ), indexing="ij")
        self.base = np.stack([(ix.ravel() + 0.5) * DX, (iy.ravel() + 0.5) * DY, (iz.ravel() + 0.5) * DZ], axis=1)
        self.base += rng.uniform(-0.4, 0.4, self.base.shape) * np.array([DX, DY, DZ])
        self.seed = seed

    def frame(self, k):
        """Absolute positions, velocities, ids at frame k."""
        rng = np.random.default_rng((self.seed, k))
        u = self.base[:, 0] + V * k / FPS
        wraps = np.floor(u / L)
        pos = self.base.copy()
        pos[:, 0] = u - wraps * L
        pos += rng.normal(0.0, 0.002, pos.shape)
        pos[:, 0] += X0
        vel = np.array([V, 0.0, 0.0]) + rng.normal(0.0, 0.05, pos.shape)
        ids = np.arange(N, dtype=np.uint64) + np.uint64(N) * wraps.astype(np.uint64)
        return pos, vel, ids


def write_h5(path, pos, vel, ids, weight=None, t=0.0):
    """One particle frame as the Writer's .h5 (Particles::save, then the root 'type')."""
    with h5py.File(path, "w") as f:
        f.attrs["type"] = "particles"           # h5py 3 stores a str as variable-length UTF-8, as h5.cpp does
        f.attrs["time"] = np.float64(t)
        f.create_dataset("origin", data=ORIGIN.astype("<f8"))
        f.create_dataset("ids", data=ids.astype("<u8"))
        f.create_dataset("positions", data=(pos - ORIGIN).astype("<f4"))
        f.create_dataset("velocities", data=vel.astype("<f4"))
        if weight is not None:
            f.create_dataset("weight", data=np.asarray(weight).astype("<f4"))


def write_ply(path, pos, vel, ids, weight=None, ascii=False):
    """One particle frame as the Writer's PLY (absolute float xyz, vx vy vz, uint id[, weight])."""
    props = ["x", "y", "z", "vx", "vy", "vz"]
    header = ["ply", "format ascii 1.0" if ascii else "format binary_little_endian 1.0",
              "comment Spillway particles, time 0 s",
              "comment origin %r %r %r (x y z below are absolute: origin already added)" % tuple(ORIGIN),
              f"element vertex {pos.shape[0]}"]
    header += [f"property float {p}" for p in props] + ["property uint id"]
    if weight is not None:
        header.append("property float weight")
    header.append("end_header")
    dt = [(p, "<f4") for p in props] + [("id", "<u4")] + ([("weight", "<f4")] if weight is not None else [])
    rec = np.zeros(pos.shape[0], dtype=dt)
    for j, a in enumerate("xyz"):
        rec[a] = pos[:, j]
    for j, a in enumerate(("vx", "vy", "vz")):
        rec[a] = vel[:, j]
    rec["id"] = ids
    if weight is not None:
        rec["weight"] = weight
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        if ascii:
            for r in rec:
                f.write((" ".join(repr(float(v)) if i != 6 else str(int(v)) for i, v in enumerate(r)) + "\n").encode())
        else:
            f.write(rec.tobytes())


def write_set(folder, name, frames, make, ext="h5"):
    os.makedirs(folder, exist_ok=True)
    for k in frames:
        pos, vel, ids, w = make(k)
        if ext == "h5":
            write_h5(os.path.join(folder, f"{name}.{k:04d}.h5"), pos, vel, ids, w, t=k / FPS)
        else:
            write_ply(os.path.join(folder, f"{name}.{k:04d}.ply"), pos, vel, ids, w)
    return os.path.join(folder, name + ".{frame:04d}." + ext)


def slab_centre(k):
    """A slab moving downstream at V, kept within the channel (x from the upstream end)."""
    return 0.3 + (V * k / FPS) % 1.4


COMMON = ["--axis", "x", "--range", str(X0), str(X0 + L), "--quiet", "--classifier"]
E_FRAMES = range(1000, 1000 + FRAMES)      # endless frames numbered off zero


def measure(endless, source, extra=(), label=""):
    table = io.StringIO()
    with contextlib.redirect_stdout(table):
        r = ms.run(["--endless", endless, "--endless-frames", f"{E_FRAMES[0]}:{E_FRAMES[-1]}",
                    "--source", source, "--source-frames", f"0:{FRAMES - 1}", *COMMON, *extra])
    s = r["summary"]
    if label:
        print(f"  {label:<26} p01 {s['p01']:.3f} p99 {s['p99']:.3f} max {s['max']:.3f} thin {s['thin_share']:.2f} "
              f"count {s['count_ratio']:.3f} unweighted {s['unweighted_count_ratio']:.3f} classifier "
              f"{s['classifier_cells']:.2f}/{s['classifier_speed']:.2f}/{s['classifier_vz']:.2f}")
    return r


def main():
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="measure_seams_test.") as tmp:
        checks(tmp)
    print(f"test_measure_seams: all checks passed in {time.time() - t0:.1f} s")
    return 0


def checks(tmp):
    src_lat, end_lat = Lattice(1), Lattice(2)
    source = write_set(tmp, "source", range(FRAMES), lambda k: (*src_lat.frame(k), None))
    # the endless copy: an independent realisation, 120 frames later in the flow, with weights 1
    copy = lambda k: (*end_lat.frame(k - 1000 + 120), np.ones(N))  # noqa: E731

    # ---- 0. readers: PLY binary / ASCII vs HDF5, origin added
    pos, vel, ids = src_lat.frame(5)
    w = np.linspace(0.0, 1.0, N)
    write_h5(os.path.join(tmp, "one.h5"), pos, vel, ids, w)
    write_ply(os.path.join(tmp, "one.ply"), pos, vel, ids, w)
    write_ply(os.path.join(tmp, "one_ascii.ply"), pos[:50], vel[:50], ids[:50], w[:50], ascii=True)
    a = ms.read_h5(os.path.join(tmp, "one.h5"))
    b = ms.read_ply(os.path.join(tmp, "one.ply"))
    c = ms.read_ply(os.path.join(tmp, "one_ascii.ply"))
    assert np.allclose(a.positions, pos, atol=1e-5), "HDF5 positions are origin + offsets"
    assert a.positions.min(axis=0)[0] > X0 - 0.1, "origin added"
    assert np.allclose(b.positions, pos, atol=1e-4) and np.array_equal(b.ids, ids) and np.allclose(b.weight, w)
    assert np.allclose(c.positions, pos[:50], atol=1e-4) and np.array_equal(c.ids, ids[:50])
    assert np.allclose(c.velocities, vel[:50], atol=1e-6)
    # the Writer's other PLY choices: double coordinates (|x| > 1e4 m) and 64-bit ids as id_hi id_lo
    far = pos[:20] + np.array([2e4, 0.0, 0.0])
    big = np.uint64(5) << np.uint64(32) | np.arange(20, dtype=np.uint64)
    rec = np.zeros(20, dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("vx", "<f4"), ("vy", "<f4"), ("vz", "<f4"),
                              ("id_hi", "<u4"), ("id_lo", "<u4")])
    for j, k in enumerate("xyz"):
        rec[k] = far[:, j]
    rec["vx"] = 1.0
    rec["id_hi"], rec["id_lo"] = (big >> np.uint64(32)).astype(np.uint32), (big & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    with open(os.path.join(tmp, "far.ply"), "wb") as f:
        f.write(b"ply\nformat binary_little_endian 1.0\ncomment positions as double\nelement vertex 20\n"
                b"property double x\nproperty double y\nproperty double z\nproperty float vx\nproperty float vy\n"
                b"property float vz\nproperty uint id_hi\nproperty uint id_lo\nend_header\n" + rec.tobytes())
    d = ms.read_ply(os.path.join(tmp, "far.ply"))
    assert np.array_equal(d.positions, far) and np.array_equal(d.ids, big) and d.weight is None
    # a whole particle_frames sequence in one .h5 (a Writer .h5 path without a pattern)
    with h5py.File(os.path.join(tmp, "seq.h5"), "w") as f:
        f.attrs["type"], f.attrs["fps"], f.attrs["start_time"], f.attrs["count"] = "particle_frames", 30.0, 0.0, 3
        for k in range(3):
            g = f.create_group("frame_%06d" % k)
            p_k, v_k, i_k = src_lat.frame(k)
            g.attrs["type"], g.attrs["time"] = "particles", k / FPS
            g.create_dataset("origin", data=ORIGIN)
            g.create_dataset("ids", data=i_k)
            g.create_dataset("positions", data=(p_k - ORIGIN).astype("<f4"))
            g.create_dataset("velocities", data=v_k.astype("<f4"))
    seq = ms.FrameSet("source", os.path.join(tmp, "seq.h5"), None)
    assert seq.frames == [0, 1, 2] and np.allclose(seq.read(2).positions, src_lat.frame(2)[0], atol=1e-5)
    assert ms.frame_path("a.{frame:04d}.h5", 7) == "a.0007.h5" and ms.frame_path("a.{frame}.h5", 7) == "a.7.h5"
    assert ms.frame_path("a.####.ply", 42) == "a.0042.ply" and ms.frame_path("a.h5", 3) is None

    # ---- 1. endless copy: indistinguishable
    endless1 = write_set(os.path.join(tmp, "e1"), "endless", E_FRAMES, copy)
    r = measure(endless1, source, label="1 endless copy")
    s = r["summary"]
    assert 0.85 < s["p01"] < 1.0 < s["p99"] < 1.15, s
    assert abs(s["p01"] - s["source_p01"]) < 0.05 and abs(s["p99"] - s["source_p99"]) < 0.05, s
    assert s["thin_share"] == 0.0 and s["source_thin_share"] == 0.0, s
    assert abs(s["count_ratio"] - 1) < 0.02 and abs(s["unweighted_count_ratio"] - 1) < 0.02, s
    expected_flux = V / FPS / DX * NY * NZ          # lattice columns crossing a plane per frame: 100
    assert abs(r["flux"]["source_mean"] - expected_flux) < 0.05 * expected_flux, r["flux"]
    assert abs(r["flux"]["mean_ratio"] - 1) < 0.05, r["flux"]
    assert r["velocity"]["ks_speed"] < 0.05 and abs(r["velocity"]["mean_speed_ratio"] - 1) < 0.01, r["velocity"]
    for k in ("cells", "speed", "vz"):
        acc = s[f"classifier_{k}"]
        assert 0.3 <= acc <= 0.7, (k, acc)
    # the flux sign: the same flow against a reversed normal is negative
    r_rev = measure(endless1, source, ["--flux-point", "101", "0", "0", "--flux-normal", "-1", "0", "0"])
    assert r_rev["flux"]["endless_mean"] < -0.9 * expected_flux, r_rev["flux"]
    # and along -x the same flow runs against the axis: the default plane's flux is negative too
    r_neg = measure(endless1, source, ["--axis", "-x", "--range", str(-X0 - L), str(-X0)])
    assert r_neg["flux"]["source_mean"] < -0.9 * expected_flux and 0.85 < r_neg["summary"]["p01"], r_neg["flux"]

    # ---- 2. doubled slab moving downstream
    def doubled(k, weight):
        pos, vel, ids, _ = copy(k)
        c = slab_centre(k - 1000)
        inside = np.abs(pos[:, 0] - X0 - c) < 0.1
        pos2 = pos[inside] + np.array([0.003, 0.0, 0.0])
        ids2 = ids[inside] + np.uint64(10 ** 9)
        w = np.ones(N + inside.sum())
        if weight is not None:
            w[np.concatenate([inside, np.ones(inside.sum(), bool)])] = weight
        return (np.vstack([pos, pos2]), np.vstack([vel, vel[inside]]), np.concatenate([ids, ids2]),
                w if weight is not None else None)

    endless2 = write_set(os.path.join(tmp, "e2"), "endless", E_FRAMES, lambda k: doubled(k, None))
    s = measure(endless2, source, label="2 doubled slab")["summary"]
    assert 1.7 < s["p99"] < 2.3 and s["max"] < 2.5, s
    assert s["source_p99"] < 1.15, s
    assert s["classifier_cells"] >= 0.8, s
    assert 1.05 < s["count_ratio"] < 1.15, s
    # the same slab cross-faded (weight 0.5 on both copies): seamless by weight, excess unweighted
    endless2b = write_set(os.path.join(tmp, "e2b"), "endless", E_FRAMES, lambda k: doubled(k, 0.5))
    s = measure(endless2b, source, label="2b cross-faded slab")["summary"]
    assert s["p99"] < 1.15 and abs(s["count_ratio"] - 1) < 0.02, s
    assert 1.05 < s["unweighted_count_ratio"] < 1.15, s

    # ---- 3. a hole slab moving downstream
    def holed(k):
        pos, vel, ids, w = copy(k)
        keep = np.abs(pos[:, 0] - X0 - slab_centre(k - 1000)) >= 0.05
        return pos[keep], vel[keep], ids[keep], w[keep]

    endless3 = write_set(os.path.join(tmp, "e3"), "endless", E_FRAMES, holed)
    s = measure(endless3, source, label="3 hole slab")["summary"]
    assert s["thin_share"] > 0.95 and s["source_thin_share"] == 0.0, s
    assert s["p01"] < 0.2, s

    # ---- 4. particles inside a sphere (absolute centre), r = 4 cm, r_p = 1 cm: deeper than 5 mm counts
    centre, radius = np.array([X0 + 1.0, 0.2, 0.06]), 0.04
    dist = np.array([0.0, 0.02, 0.03, 0.037, 0.039])          # depths 4, 2, 1, 0.3, 0.1 cm: three count
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=float)

    def with_sphere(k):
        pos, vel, ids, w = copy(k)
        keep = np.linalg.norm(pos - centre, axis=1) >= radius
        extra = centre + dist[:, None] * dirs
        return (np.vstack([pos[keep], extra]), np.vstack([vel[keep], np.tile([V, 0, 0], (5, 1))]),
                np.concatenate([ids[keep], np.uint64(2 * 10 ** 9) + np.arange(5, dtype=np.uint64)]),
                np.concatenate([w[keep], np.ones(5)]))

    endless4 = write_set(os.path.join(tmp, "e4"), "endless", E_FRAMES, with_sphere)
    r = measure(endless4, source, ["--sphere", *map(str, centre), str(radius), "--particle-radius", "0.01"],
                label="4 particles in a sphere")
    sph = r["spheres"][0]
    assert sph["endless_total"] == 3 * FRAMES and sph["endless_max_per_frame"] == 3, sph
    assert abs(sph["endless_max_depth"] - radius) < 1e-5, sph
    src_expected = 0
    for k in range(FRAMES):
        p, _, _ = src_lat.frame(k)
        src_expected += int((radius - np.linalg.norm((p - ORIGIN).astype(np.float32).astype(np.float64) + ORIGIN
                                                     - centre, axis=1) > 0.005).sum())
    assert sph["source_total"] == src_expected and src_expected > 0, (sph["source_total"], src_expected)

    # ---- 0b. the command line: PLY source through a '#' pattern, plot and JSON; error exits
    source_ply = write_set(os.path.join(tmp, "ply"), "source", range(FRAMES),
                           lambda k: (*src_lat.frame(k), None), ext="ply").replace("{frame:04d}", "####")
    tool = os.path.join(HERE, "measure_seams.py")
    out_json, out_png = os.path.join(tmp, "out.json"), os.path.join(tmp, "out.png")
    cmd = [sys.executable, tool, "--endless", endless1, "--source", source_ply, "--source-frames", "0:59",
           "--range", str(X0), str(X0 + L), "--quiet", "--json", out_json, "--plot", out_png]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "cell ratio p99" in p.stdout
    with open(out_json) as f:
        j = json.load(f)
    assert j["endless"]["frames"] == FRAMES, "endless frames found on disk without --endless-frames"
    assert 0.85 < j["summary"]["p01"] and j["summary"]["p99"] < 1.15 and j["summary"]["thin_share"] == 0.0
    assert os.path.getsize(out_png) > 10000
    missing = subprocess.run(cmd[:-4] + ["--endless-frames", "1000:1060"], capture_output=True, text=True)
    assert missing.returncode == 2 and "endless.1060.h5" in missing.stderr, missing.stderr
    bad = os.path.join(tmp, "e1", "endless.1010.h5")
    with open(bad, "wb") as f:
        f.write(b"not an hdf5 file")
    broken = subprocess.run(cmd[:-4], capture_output=True, text=True)
    assert broken.returncode == 2 and "endless.1010.h5" in broken.stderr, broken.stderr
    write_h5(bad, *end_lat.frame(130), None)
    with h5py.File(bad, "r+") as f:
        del f["origin"]
    broken = subprocess.run(cmd[:-4], capture_output=True, text=True)
    assert broken.returncode == 2 and "endless.1010.h5" in broken.stderr and "origin" in broken.stderr, broken.stderr



if __name__ == "__main__":
    sys.exit(main())
