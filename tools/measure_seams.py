#!/usr/bin/env python3
"""How seamless are endless particle frames? Measured from the output files alone.

Reads endless particle frames (the Writer's `.h5` or `.ply` particle files) and the source
simulation's frames over a steady window, and compares them along a flow axis:

 1. weighted counts per `--cell`-wide bin along the axis, as a ratio to the source's mean per
    cell (p01, p99, max over every frame and cell), and the source's own frames likewise;
 2. thin slices: a frame is thin when any `--slice`-wide bin holds less than 20 % of the
    source's mean there (share of thin frames, endless and source);
 3. mean weighted count per frame, endless / source, and the unweighted ratio (the
    "unweighted excess" that cross-fading groups carry);
 4. signed flux through a plane (particles matched by id between consecutive frames,
    + along the normal, - against it, each with its mean weight of the two frames);
 5. velocities: speed and vertical-velocity histograms, mean speed, two-sample KS statistics;
 6. with --classifier: held-out accuracy of an L2 logistic regression telling endless frames
    from source frames (balanced classes, time-blocked 5-fold cross-validation), on three
    feature sets; 0.5 means indistinguishable.
 Plus, with --sphere: particles deeper than particle_radius/2 inside solid spheres.

Weights are the files' `weight` dataset/property where present, else 1. Counts, cells and
velocity statistics use the particles within --range along the axis; flux and spheres use all.

    /usr/bin/python3 tools/measure_seams.py \
        --endless 'graphs/out/river/endless.{frame:04d}.h5' --endless-frames 0:299 \
        --source 'graphs/out/river/simulation.{frame:04d}.ply' --source-frames 90:198 \
        --axis x --range 0.1 2.8 --flux-point 2.0 0 0 --flux-normal 1 0 0 \
        --plot seams.png --json seams.json --classifier

Frame patterns: `{frame}`, `{frame:04d}` (any format spec) or a run of `#`. A pattern without
one names a single file: an `.h5` holding a whole `particle_frames` sequence (frame k is its
group `frame_%06d`), or one particle file. Without --*-frames, the frames on disk are used.
Exit status: 0 done, 2 bad arguments or a missing/malformed file (the message names it).
"""
import argparse
import glob
import json
import math
import os
import re
import sys

import numpy as np

SEED = 20240601          # every random choice (subsamples, class balancing) derives from it
THIN_FRACTION = 0.2      # a slice below this share of the source mean makes a frame thin
KS_SAMPLES = 20000       # speeds drawn (in total, per set) for the KS statistics
CLF_SPEED_BINS = np.linspace(0.0, 3.0, 13)
CLF_VZ_BINS = np.linspace(-1.5, 1.5, 13)
REPORT_SPEED_BINS = np.linspace(0.0, 3.0, 31)
REPORT_VZ_BINS = np.linspace(-1.5, 1.5, 31)


class InputError(Exception):
    """A missing or malformed input file, or arguments that cannot be measured."""


# ----------------------------------------------------------------------------- reading files

class Frame:
    """One particle frame: absolute positions (float64), velocities, ids, weights (or None)."""

    def __init__(self, path, positions, velocities=None, ids=None, weight=None):
        self.path = path
        self.positions = positions
        self.velocities = velocities
        self.ids = ids
        self.weight = weight

    @property
    def n(self):
        return self.positions.shape[0]

    def weights(self):
        if self.weight is None:
            return np.ones(self.n)
        return self.weight.astype(np.float64)


def _check_frame(frame):
    path, n = frame.path, frame.n
    if frame.positions.ndim != 2 or frame.positions.shape[1] != 3:
        raise InputError(f"{path}: positions are not [N,3] (shape {frame.positions.shape})")
    if not np.isfinite(frame.positions).all():
        raise InputError(f"{path}: positions hold NaN or infinity")
    if frame.velocities is not None:
        if frame.velocities.shape != (n, 3):
            raise InputError(f"{path}: velocities are {frame.velocities.shape}, expected ({n}, 3)")
        if not np.isfinite(frame.velocities).all():
            raise InputError(f"{path}: velocities hold NaN or infinity")
    if frame.ids is not None:
        if frame.ids.shape != (n,):
            raise InputError(f"{path}: ids are {frame.ids.shape}, expected ({n},)")
        if np.unique(frame.ids).size != n:
            raise InputError(f"{path}: duplicate particle ids (ids must be unique within a frame)")
    if frame.weight is not None:
        if frame.weight.shape != (n,):
            raise InputError(f"{path}: weight is {frame.weight.shape}, expected ({n},)")
        if not np.isfinite(frame.weight).all():
            raise InputError(f"{path}: weight holds NaN or infinity")
    return frame


def _h5py():
    try:
        import h5py
    except ImportError:
        raise InputError("reading .h5 files needs h5py: apt-get install -y python3-h5py")
    return h5py


def _attr_str(obj, name):
    if name not in obj.attrs:
        return None
    v = obj.attrs[name]
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.reshape(()).item()
        return v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
    return str(v)


def read_h5_group(path, group):
    """A particle frame in the layout of Particles::save (docs/formats.md, 'In HDF5')."""
    where = path if group.name == "/" else f"{path} (group {group.name})"
    kind = _attr_str(group, "type")
    if kind is not None and kind != "particles":
        hint = " (a whole sequence: give the file without a frame pattern)" if kind == "particle_frames" else ""
        raise InputError(f"{where}: type attribute is '{kind}', not 'particles'{hint}")
    if "positions" not in group:
        raise InputError(f"{where}: no 'positions' dataset: not a particle frame")
    if "origin" in group:
        origin = np.asarray(group["origin"][()], dtype=np.float64).reshape(-1)
    elif "origin" in group.attrs:
        origin = np.asarray(group.attrs["origin"], dtype=np.float64).reshape(-1)
    else:
        raise InputError(f"{where}: no 'origin' dataset or attribute (positions are offsets from it)")
    if origin.size != 3 or not np.isfinite(origin).all():
        raise InputError(f"{where}: 'origin' does not hold 3 finite values")
    try:
        offsets = np.asarray(group["positions"][()])
        positions = origin + offsets.astype(np.float64)          # summed in double, as the engine does
        velocities = np.asarray(group["velocities"][()], dtype=np.float32) if "velocities" in group else None
        ids = np.asarray(group["ids"][()]).astype(np.uint64) if "ids" in group else None
        weight = np.asarray(group["weight"][()], dtype=np.float32) if "weight" in group else None
    except (OSError, ValueError, TypeError, KeyError) as e:
        raise InputError(f"{where}: cannot read the particle datasets ({e})")
    if offsets.ndim != 2 or offsets.shape[1:] != (3,):
        raise InputError(f"{where}: 'positions' is {offsets.shape}, expected [N,3]")
    return _check_frame(Frame(path, positions, velocities, ids, weight))


def read_h5(path, subgroup=None):
    h5py = _h5py()
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"{path}: cannot open as HDF5 ({e})")
    with f:
        if subgroup is not None:
            if subgroup not in f:
                raise InputError(f"{path}: no group '{subgroup}' (the sequence has {_attr_str(f, 'count')} frames)")
            return read_h5_group(path, f[subgroup])
        return read_h5_group(path, f)


PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
             "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
             "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path):
    """A particle PLY (ascii, binary_little_endian or binary_big_endian), header read generically."""
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")
    with open(path, "rb") as fh:
        if fh.readline().strip() != b"ply":
            raise InputError(f"{path}: not a PLY file (no 'ply' first line)")
        fmt, elements = None, []            # elements: [name, count, [(prop, type) or (prop, 'list', ct, it)]]
        while True:
            raw = fh.readline()
            if not raw:
                raise InputError(f"{path}: PLY header has no end_header")
            t = raw.decode("ascii", "replace").split()
            if not t or t[0] in ("comment", "obj_info"):
                continue
            try:
                if t[0] == "format":
                    fmt = t[1]
                elif t[0] == "element":
                    elements.append([t[1], int(t[2]), []])
                elif t[0] == "property":
                    if not elements:
                        raise InputError(f"{path}: PLY property before any element")
                    if t[1] == "list":
                        elements[-1][2].append((t[4], "list", t[2], t[3]))
                    else:
                        if t[1] not in PLY_TYPES:
                            raise InputError(f"{path}: unknown PLY type '{t[1]}'")
                        elements[-1][2].append((t[2], t[1]))
                elif t[0] == "end_header":
                    break
                else:
                    raise InputError(f"{path}: unexpected PLY header line '{raw.decode('ascii', 'replace').strip()}'")
            except (IndexError, ValueError):
                raise InputError(f"{path}: malformed PLY header line '{raw.decode('ascii', 'replace').strip()}'")
        names = [e[0] for e in elements]
        if "vertex" not in names:
            raise InputError(f"{path}: PLY has no 'vertex' element")
        vi = names.index("vertex")
        n = elements[vi][1]
        vprops = elements[vi][2]
        if any(len(p) != 2 for p in vprops):
            raise InputError(f"{path}: PLY vertex element has list properties (not a particle file)")
        if fmt == "ascii":
            lines = fh.read().decode("ascii", "replace").splitlines()
            lines = [ln for ln in lines if ln.strip()]
            skip = sum(e[1] for e in elements[:vi])
            body = lines[skip:skip + n]
            if len(body) < n:
                raise InputError(f"{path}: PLY truncated: {len(body)} of {n} vertex lines")
            try:
                table = np.loadtxt(body, dtype=np.float64, ndmin=2) if n else np.zeros((0, len(vprops)))
            except ValueError as e:
                raise InputError(f"{path}: PLY vertex data unreadable ({e})")
            if table.shape[1] != len(vprops):
                raise InputError(f"{path}: PLY vertex lines have {table.shape[1]} values, the header {len(vprops)}")
            cols = {p[0]: table[:, k] for k, p in enumerate(vprops)}
        elif fmt in ("binary_little_endian", "binary_big_endian"):
            order = "<" if fmt == "binary_little_endian" else ">"
            for e in elements[:vi]:
                if any(len(p) != 2 for p in e[2]):
                    raise InputError(f"{path}: PLY element '{e[0]}' before 'vertex' has list properties: unsupported")
                fh.seek(e[1] * sum(np.dtype(PLY_TYPES[p[1]]).itemsize for p in e[2]), os.SEEK_CUR)
            dtype = np.dtype([(p[0], order + PLY_TYPES[p[1]]) for p in vprops])
            data = np.fromfile(fh, dtype=dtype, count=n)
            if data.shape[0] != n:
                raise InputError(f"{path}: PLY truncated: {data.shape[0]} of {n} vertices")
            cols = {p[0]: data[p[0]] for p in vprops}
        else:
            raise InputError(f"{path}: unsupported PLY format '{fmt}'")
    for axis in "xyz":
        if axis not in cols:
            raise InputError(f"{path}: PLY vertex has no '{axis}' property")
    positions = np.stack([cols[a].astype(np.float64) for a in "xyz"], axis=1)
    velocities = None
    if all(k in cols for k in ("vx", "vy", "vz")):
        velocities = np.stack([cols[k].astype(np.float32) for k in ("vx", "vy", "vz")], axis=1)
    ids = None
    if "id" in cols:
        ids = cols["id"].astype(np.uint64)
    elif "id_hi" in cols and "id_lo" in cols:
        ids = (cols["id_hi"].astype(np.uint64) << np.uint64(32)) | cols["id_lo"].astype(np.uint64)
    weight = cols["weight"].astype(np.float32) if "weight" in cols else None
    return _check_frame(Frame(path, positions, velocities, ids, weight))


def read_frame_file(path, subgroup=None):
    ext = os.path.splitext(path)[1].lower()
    if ext in (".h5", ".hdf5"):
        return read_h5(path, subgroup)
    if ext == ".ply":
        return read_ply(path)
    raise InputError(f"{path}: unknown particle file extension '{ext}' (use .h5, .hdf5 or .ply)")


_BRACE = re.compile(r"\{frame(?::([^}]*))?\}")
_HASH = re.compile(r"#+")


def frame_path(pattern, frame):
    """The file of `frame` under `pattern`, or None when the pattern has no frame placeholder."""
    if _BRACE.search(pattern):
        try:
            return _BRACE.sub(lambda m: format(frame, m.group(1) or ""), pattern)
        except ValueError as e:
            raise InputError(f"bad frame pattern '{pattern}': {e}")
    runs = list(_HASH.finditer(pattern))
    if runs:
        r = runs[-1]
        return pattern[:r.start()] + str(frame).zfill(r.end() - r.start()) + pattern[r.end():]
    return None


def discover_frames(pattern):
    if _BRACE.search(pattern):
        m = _BRACE.search(pattern)
        pre, post = pattern[:m.start()], pattern[m.end():]
        gl = glob.escape(pre) + "*" + glob.escape(post)
    else:
        r = list(_HASH.finditer(pattern))[-1]
        pre, post = pattern[:r.start()], pattern[r.end():]
        gl = glob.escape(pre) + "[0-9]" * (r.end() - r.start()) + "*" + glob.escape(post)
    rx = re.compile(re.escape(pre) + r"(-?\d+)" + re.escape(post) + r"$")
    frames = sorted({int(m.group(1)) for p in glob.glob(gl) if (m := rx.match(p))})
    frames = [f for f in frames if os.path.exists(frame_path(pattern, f))]
    if not frames:
        raise InputError(f"no files match '{pattern}'")
    return frames


def parse_range(text, what):
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        a, b = int(parts[0]), int(parts[1])
        step = int(parts[2]) if len(parts) == 3 else 1
    except ValueError:
        raise InputError(f"{what}: '{text}' is not A:B (inclusive) or A:B:STEP")
    if b < a or step < 1:
        raise InputError(f"{what}: '{text}' is empty (need A <= B and STEP >= 1)")
    return list(range(a, b + 1, step))


class FrameSet:
    """The frames of one set (endless or source): a pattern and frame numbers."""

    def __init__(self, label, pattern, frames_text):
        self.label, self.pattern = label, pattern
        self.single = frame_path(pattern, 0) is None
        self.sequence = False
        if self.single:
            if not os.path.isfile(pattern):
                raise InputError(f"{pattern}: no such file")
            if os.path.splitext(pattern)[1].lower() in (".h5", ".hdf5"):
                h5py = _h5py()
                try:
                    with h5py.File(pattern, "r") as f:
                        self.sequence = _attr_str(f, "type") == "particle_frames"
                        count = int(f.attrs["count"]) if self.sequence and "count" in f.attrs else None
                except OSError as e:
                    raise InputError(f"{pattern}: cannot open as HDF5 ({e})")
                if self.sequence and count is None:
                    raise InputError(f"{pattern}: particle_frames file without a 'count' attribute")
            if self.sequence:
                self.frames = parse_range(frames_text, f"--{label}-frames") if frames_text else list(range(count))
                bad = [f for f in self.frames if not 0 <= f < count]
                if bad:
                    raise InputError(f"{pattern}: holds frames 0..{count - 1}, not frame {bad[0]}")
            else:
                self.frames = [0]
        else:
            self.frames = parse_range(frames_text, f"--{label}-frames") if frames_text else discover_frames(pattern)
            for f in self.frames:
                p = frame_path(pattern, f)
                if not os.path.isfile(p):
                    raise InputError(f"{p}: no such file ({label} frame {f})")

    def read(self, frame):
        if self.sequence:
            return read_h5(self.pattern, "frame_%06d" % frame)
        return read_frame_file(self.pattern if self.single else frame_path(self.pattern, frame))


# ----------------------------------------------------------------------------- per-frame work

class Config:
    def __init__(self, args, axis, lo, hi, plane_point, plane_normal):
        self.axis, self.lo, self.hi = axis, lo, hi
        self.cell_edges = bin_edges(lo, hi, args.cell)
        self.slice_edges = bin_edges(lo, hi, args.slice)
        self.clf_edges = bin_edges(lo, hi, args.classifier_cell)
        self.plane_point, self.plane_normal = plane_point, plane_normal
        self.spheres = [np.asarray(s, dtype=np.float64) for s in (args.sphere or [])]
        self.particle_radius = args.particle_radius
        self.samples_per_frame = 1


def bin_edges(lo, hi, width):
    n = max(1, int(math.ceil((hi - lo) / width - 1e-9)))
    return np.minimum(lo + width * np.arange(n + 1), hi)


def measure_set(fs, cfg, rng, progress):
    """Reads every frame of `fs` once and keeps what the figures need, per frame."""
    F = len(fs.frames)
    out = {
        "frames": np.asarray(fs.frames),
        "cells": np.zeros((F, len(cfg.cell_edges) - 1)),
        "slices": np.zeros((F, len(cfg.slice_edges) - 1)),
        "clf_cells": np.zeros((F, len(cfg.clf_edges) - 1)),
        "wcount": np.zeros(F), "count": np.zeros(F),
        "speed12": np.zeros((F, 12)), "vz12": np.zeros((F, 12)),
        "speed_hist": np.zeros(len(REPORT_SPEED_BINS) - 1), "vz_hist": np.zeros(len(REPORT_VZ_BINS) - 1),
        "speed_wsum": 0.0, "vz_wsum": 0.0, "vel_w": 0.0,
        "flux": np.full(F, np.nan),
        "has_weight": False, "has_velocity": True, "has_ids": True,
        "sphere_count": np.zeros((len(cfg.spheres), F), dtype=np.int64),
        "sphere_max_depth": np.full(len(cfg.spheres), -np.inf),
        "speed_sample": [], "vz_sample": [],
    }
    prev = None  # (frame number, ids, signed distance to the plane, weight)
    for k, fnum in enumerate(fs.frames):
        fr = fs.read(fnum)
        w = fr.weights()
        out["has_weight"] |= fr.weight is not None
        s = fr.positions @ cfg.axis
        inr = (s >= cfg.lo) & (s <= cfg.hi)
        si, wi = s[inr], w[inr]
        out["cells"][k] = np.histogram(si, cfg.cell_edges, weights=wi)[0]
        out["slices"][k] = np.histogram(si, cfg.slice_edges, weights=wi)[0]
        out["clf_cells"][k] = np.histogram(si, cfg.clf_edges, weights=wi)[0]
        out["wcount"][k] = wi.sum()
        out["count"][k] = inr.sum()
        if fr.velocities is None:
            out["has_velocity"] = False
        elif out["has_velocity"]:
            v = fr.velocities[inr].astype(np.float64)
            speed, vz = np.linalg.norm(v, axis=1), v[:, 2]
            tot = max(wi.sum(), 1e-300)
            out["speed12"][k] = np.histogram(speed, CLF_SPEED_BINS, weights=wi)[0] / tot
            out["vz12"][k] = np.histogram(vz, CLF_VZ_BINS, weights=wi)[0] / tot
            out["speed_hist"] += np.histogram(speed, REPORT_SPEED_BINS, weights=wi)[0]
            out["vz_hist"] += np.histogram(vz, REPORT_VZ_BINS, weights=wi)[0]
            out["speed_wsum"] += float((wi * speed).sum())
            out["vz_wsum"] += float((wi * vz).sum())
            out["vel_w"] += float(wi.sum())
            if wi.sum() > 0:
                pick = rng.choice(speed.size, size=cfg.samples_per_frame, replace=True, p=wi / wi.sum())
                out["speed_sample"].append(speed[pick])
                out["vz_sample"].append(vz[pick])
        d = (fr.positions - cfg.plane_point) @ cfg.plane_normal
        if fr.ids is None:
            out["has_ids"] = False
        elif out["has_ids"]:
            if prev is not None and prev[0] == fnum - 1:
                _, ia, ib = np.intersect1d(prev[1], fr.ids, assume_unique=True, return_indices=True)
                da, db = prev[2][ia], d[ib]
                wm = 0.5 * (prev[3][ia] + w[ib])
                up = (da < 0) & (db >= 0)
                down = (da >= 0) & (db < 0)
                out["flux"][k] = wm[up].sum() - wm[down].sum()
            prev = (fnum, fr.ids, d, w)
        for j, sph in enumerate(cfg.spheres):
            depth = sph[3] - np.linalg.norm(fr.positions - sph[:3], axis=1)
            out["sphere_count"][j, k] = int((depth > 0.5 * cfg.particle_radius).sum())
            if depth.size:
                out["sphere_max_depth"][j] = max(out["sphere_max_depth"][j], float(depth.max()))
        if progress and (k % 50 == 49 or k == F - 1):
            print(f"  {fs.label}: {k + 1}/{F} frames read", file=sys.stderr)
    return out


# ----------------------------------------------------------------------------- figures

def pct(a, q):
    return float(np.percentile(a, q)) if a.size else float("nan")


def ratio_figures(counts, ref, used, centres, frames):
    r = counts[:, used] / ref[used]
    if r.size == 0:
        return {"p01": None, "p99": None, "max": None, "min": None}
    flat = int(np.argmax(r))
    fi, ci = np.unravel_index(flat, r.shape)
    lo = int(np.argmin(r))
    fl, cl = np.unravel_index(lo, r.shape)
    return {"p01": pct(r, 1), "p99": pct(r, 99), "max": float(r.max()), "min": float(r.min()),
            "median": pct(r, 50),
            "max_at": {"frame": int(frames[fi]), "cell_centre": float(centres[used][ci])},
            "min_at": {"frame": int(frames[fl]), "cell_centre": float(centres[used][cl])},
            "per_frame_max": r.max(axis=1), "per_frame_min": r.min(axis=1)}


def thin_figures(slices, ref, used, frames):
    r = slices[:, used] / ref[used]
    if r.size == 0:
        return {"share": None}
    thin = (r < THIN_FRACTION).any(axis=1)
    worst = r.min(axis=1)
    return {"share": float(thin.mean()), "frames": int(thin.sum()),
            "thin_frames": [int(f) for f in np.asarray(frames)[thin]][:50],
            "min_slice_ratio": float(worst.min()), "min_slice_ratio_p01": pct(worst, 1),
            "per_frame_min": worst, "per_frame_thin": thin}


def std(a):
    a = a[np.isfinite(a)]
    return float(a.std(ddof=1)) if a.size > 1 else float("nan")


def mean(a):
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def div(a, b):
    return a / b if (b is not None and a is not None and np.isfinite(a) and np.isfinite(b) and b != 0) else float("nan")


# ---- logistic regression (L2, C=1, intercept not penalised), Newton's method with backtracking

def _expit(z):
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def fit_logistic(X, y, C=1.0, iters=100):
    n, d = X.shape
    A = np.hstack([X, np.ones((n, 1))])
    reg = np.ones(d + 1)
    reg[-1] = 0.0
    w = np.zeros(d + 1)

    def objective(w):
        z = A @ w
        return C * float(np.sum(np.logaddexp(0.0, z) - y * z)) + 0.5 * float(np.sum(reg * w * w))

    f = objective(w)
    for _ in range(iters):
        p = _expit(A @ w)
        g = C * (A.T @ (p - y)) + reg * w
        H = C * (A.T * (p * (1 - p))) @ A + np.diag(reg + 1e-9)
        step = np.linalg.solve(H, g)
        t = 1.0
        while True:
            wn = w - t * step
            fn = objective(wn)
            if fn <= f - 1e-4 * t * float(g @ step) or t < 1e-10:
                break
            t *= 0.5
        done = np.max(np.abs(wn - w)) < 1e-10 or abs(f - fn) < 1e-12 * max(1.0, abs(f))
        w, f = wn, fn
        if done:
            break
    return w


def predict_logistic(w, X):
    return (X @ w[:-1] + w[-1]) > 0.0


def classify(Xe, Xs, folds=5, seed=SEED):
    """Held-out accuracy, endless vs source, balanced and time-blocked (see the module doc)."""
    ne, ns = Xe.shape[0], Xs.shape[0]
    n = min(ne, ns)
    if n < folds:
        return {"accuracy": None, "reason": f"need at least {folds} frames per class (have {ne} and {ns})"}
    rng = np.random.default_rng(seed)
    ie = np.sort(rng.choice(ne, n, replace=False)) if ne > n else np.arange(ne)
    is_ = np.sort(rng.choice(ns, n, replace=False)) if ns > n else np.arange(ns)
    be, bs = np.array_split(ie, folds), np.array_split(is_, folds)
    correct, total, per_fold = 0, 0, []
    for i in range(folds):
        tr_e = np.concatenate([be[j] for j in range(folds) if j != i])
        tr_s = np.concatenate([bs[j] for j in range(folds) if j != i])
        Xtr = np.vstack([Xe[tr_e], Xs[tr_s]])
        ytr = np.concatenate([np.ones(tr_e.size), np.zeros(tr_s.size)])
        mu, sd = Xtr.mean(axis=0), Xtr.std(axis=0)
        sd[sd < 1e-12] = 1.0
        w = fit_logistic((Xtr - mu) / sd, ytr)
        Xte = np.vstack([Xe[be[i]], Xs[bs[i]]])
        yte = np.concatenate([np.ones(be[i].size, bool), np.zeros(bs[i].size, bool)])
        hit = predict_logistic(w, (Xte - mu) / sd) == yte
        per_fold.append(float(hit.mean()))
        correct += int(hit.sum())
        total += hit.size
    return {"accuracy": correct / total, "per_fold": per_fold, "frames_per_class": int(n),
            "features": int(Xe.shape[1]), "noise_1sd": 0.5 / math.sqrt(total)}


# ----------------------------------------------------------------------------- output

def jsonable(x):
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.{digits}f}"


def print_table(res):
    e, s = res["endless"], res["source"]
    ax = res["axis"]
    print(f"measure_seams: {e['frames']} endless frames vs {s['frames']} source frames, "
          f"axis ({ax[0]:.3g}, {ax[1]:.3g}, {ax[2]:.3g}), range {res['range'][0]:.4g}..{res['range'][1]:.4g} m")
    print(f"  cells {res['cells']['width']} m ({res['cells']['used']} of {res['cells']['count']} used, "
          f"source mean >= {res['min_source']}); slices {res['slices']['width']} m "
          f"({res['slices']['used']} of {res['slices']['count']} used)")
    rows = []
    ri, rs = res["ratio"]["endless"], res["ratio"]["source"]
    rows.append(("cell ratio p01", ri["p01"], rs["p01"], "1 = source mean"))
    rows.append(("cell ratio p99", ri["p99"], rs["p99"], ""))
    rows.append(("cell ratio max", ri["max"], rs["max"],
                 f"endless max at frame {ri['max_at']['frame']}, {ri['max_at']['cell_centre']:.3f} m"
                 if ri.get("max_at") else ""))
    rows.append(("cell ratio min", ri["min"], rs["min"], ""))
    ti, ts = res["thin"]["endless"], res["thin"]["source"]
    rows.append(("thin-frame share", ti["share"], ts["share"], f"a slice < {THIN_FRACTION:.0%} of the source mean"))
    rows.append(("min slice ratio", ti.get("min_slice_ratio"), ts.get("min_slice_ratio"), ""))
    c = res["count"]
    rows.append(("weighted count / frame", c["endless_weighted_mean"], c["source_weighted_mean"],
                 f"ratio {fmt(c['ratio'])}"))
    rows.append(("count / frame (unweighted)", c["endless_unweighted_mean"], c["source_unweighted_mean"],
                 f"ratio {fmt(c['unweighted_ratio'])} (unweighted excess)"))
    rows.append(("weighted count std", c["endless_weighted_std"], c["source_weighted_std"], ""))
    fl = res["flux"]
    if fl.get("available"):
        rows.append(("signed flux mean / frame", fl["endless_mean"], fl["source_mean"], f"ratio {fmt(fl['mean_ratio'])}"))
        rows.append(("signed flux std / frame", fl["endless_std"], fl["source_std"], f"ratio {fmt(fl['std_ratio'])}"))
    else:
        rows.append(("signed flux", None, None, fl.get("reason", "")))
    v = res["velocity"]
    if v.get("available"):
        rows.append(("mean speed (m/s)", v["endless_mean_speed"], v["source_mean_speed"],
                     f"KS {fmt(v['ks_speed'])}"))
        rows.append(("mean vz (m/s)", v["endless_mean_vz"], v["source_mean_vz"], f"KS {fmt(v['ks_vz'])}"))
    else:
        rows.append(("velocities", None, None, v.get("reason", "")))
    for sph in res["spheres"]:
        rows.append((f"sphere {sph['index']}: deep particles (all frames)", sph["endless_total"], sph["source_total"],
                     f"deeper than {sph['threshold']:.4g} m; endless max depth {fmt(sph['endless_max_depth'], 4)} m, "
                     f"{sph['endless_frames_with_any']} frames"))
    clf = res.get("classifier")
    if clf:
        for key, label in (("cells", "classifier: cells"), ("speed", "classifier: speed hist"),
                           ("vz", "classifier: vz hist")):
            a = clf[key]
            note = ("0.5 = indistinguishable, noise 1sd %.3f" % a["noise_1sd"]) if a.get("accuracy") is not None \
                else a.get("reason", "")
            rows.append((label, a.get("accuracy"), None, note))
    w0 = max(len(r[0]) for r in rows)
    print(f"  {'measure':<{w0}}  {'endless':>10}  {'source':>10}  note")
    for name, a, b, note in rows:
        print(f"  {name:<{w0}}  {fmt(a):>10}  {fmt(b):>10}  {note}")


def plot(res, path, endless, source, cfg):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = 0.5 * (cfg.cell_edges[:-1] + cfg.cell_edges[1:])
    width = np.diff(cfg.cell_edges)
    # per metre, so that a narrower last cell is not drawn low
    sc, ec = source["cells"] / width, endless["cells"] / width
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    a1.fill_between(x, np.percentile(sc, 1, axis=0), np.percentile(sc, 99, axis=0), step="mid",
                    color="tab:blue", alpha=0.25, label="source p01–p99")
    a1.step(x, sc.mean(axis=0), where="mid", color="tab:blue", lw=2, label="source mean")
    for q, style in ((1, ":"), (50, "-"), (99, "--")):
        a1.step(x, np.percentile(ec, q, axis=0), where="mid", color="tab:red", ls=style, lw=1.5,
                label=f"endless p{q:02d}" if q != 50 else "endless median")
    picks = np.unique(np.linspace(0, ec.shape[0] - 1, min(4, ec.shape[0])).astype(int))
    for i in picks:
        a1.step(x, ec[i], where="mid", color="0.4", lw=0.6, alpha=0.7)
    a1.plot([], [], color="0.4", lw=0.6, label="endless frames " + ", ".join(str(endless["frames"][i]) for i in picks))
    a1.set_ylabel("weighted particles per m of axis")
    a1.legend(fontsize=8, ncol=2)
    a1.set_title(f"Endless vs source along the axis ({cfg.cell_edges[1] - cfg.cell_edges[0]:.3g} m cells)")
    used = np.asarray(res["cells"]["used_mask"])
    ref = source["cells"].mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        re_ = np.where(used, endless["cells"] / ref, np.nan)
        rs_ = np.where(used, source["cells"] / ref, np.nan)
    a2.fill_between(x, np.nanpercentile(rs_, 1, axis=0), np.nanpercentile(rs_, 99, axis=0), step="mid",
                    color="tab:blue", alpha=0.25, label="source p01–p99")
    a2.step(x, np.nanpercentile(re_, 1, axis=0), where="mid", color="tab:red", ls=":", label="endless p01")
    a2.step(x, np.nanpercentile(re_, 99, axis=0), where="mid", color="tab:red", ls="--", label="endless p99")
    a2.step(x, np.nanmax(re_, axis=0), where="mid", color="k", lw=0.8, label="endless max")
    a2.axhline(1.0, color="0.5", lw=0.5)
    a2.set_ylabel("ratio to source mean")
    a2.set_xlabel("position along the axis (m)")
    a2.legend(fontsize=8, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------- main

AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="See the module docstring (head of this file) for the figures.")
    p.add_argument("--endless", required=True, help="endless frames' pattern, e.g. 'out/endless.{frame:04d}.h5'")
    p.add_argument("--endless-frames", help="A:B inclusive (default: the files on disk)")
    p.add_argument("--source", required=True, help="source frames' pattern (the steady window)")
    p.add_argument("--source-frames", help="A:B inclusive (default: the files on disk)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--axis", default=None, help="x, y, z, -x, -y or -z (default x)")
    g.add_argument("--axis-vector", nargs=3, type=float, metavar=("AX", "AY", "AZ"))
    p.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="along the axis, m (default: the source's extent)")
    p.add_argument("--cell", type=float, default=0.05, help="cell width for the profile figures, m")
    p.add_argument("--slice", type=float, default=0.02, help="slice width for thin frames, m")
    p.add_argument("--classifier-cell", type=float, default=0.05, help="cell width of feature set (a), m")
    p.add_argument("--min-source", type=float, default=2.0,
                   help="ignore cells/slices whose source mean weighted count is below this")
    p.add_argument("--flux-point", nargs=3, type=float, metavar=("PX", "PY", "PZ"),
                   help="a point of the flux plane (default: mid-range on the axis through the origin)")
    p.add_argument("--flux-normal", nargs=3, type=float, metavar=("NX", "NY", "NZ"),
                   help="the flux plane's normal, + counts along it (default: the axis)")
    p.add_argument("--sphere", nargs=4, type=float, action="append", metavar=("CX", "CY", "CZ", "R"),
                   help="a solid sphere; repeatable")
    p.add_argument("--particle-radius", type=float, default=0.01, help="m; sphere depth threshold is half of it")
    p.add_argument("--plot", help="profile plot, PNG")
    p.add_argument("--json", help="write every figure here")
    p.add_argument("--classifier", action="store_true", help="run the endless-vs-source classifier")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    argv = list(sys.argv[1:] if argv is None else argv)
    i = 0
    while i < len(argv) - 1:                 # '--axis -x': argparse would take '-x' for an option
        if argv[i] == "--axis" and argv[i + 1].lower() in ("-x", "-y", "-z"):
            argv[i:i + 2] = ["--axis=" + argv[i + 1]]
        i += 1
    args = p.parse_args(argv)
    for name in ("cell", "slice", "classifier_cell", "particle_radius"):
        if not getattr(args, name) > 0:
            p.error(f"--{name.replace('_', '-')} must be positive")
    if args.sphere:
        for s in args.sphere:
            if not s[3] > 0:
                p.error(f"--sphere radius must be positive (got {s[3]})")
    return args


def unit(v, what):
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v)
    if not (np.isfinite(n) and n > 0):
        raise InputError(f"{what} must be a non-zero vector")
    return v / n


def run(argv=None):
    """Measures and returns the result dictionary (also printed / written as asked)."""
    args = parse_args(argv)
    if args.axis_vector is not None:
        axis = unit(args.axis_vector, "--axis-vector")
    else:
        name = (args.axis or "x").strip().lower()
        sign = -1.0 if name.startswith("-") else 1.0
        if name.lstrip("+-") not in AXES:
            raise InputError(f"--axis '{args.axis}' is not x, y, z, -x, -y or -z")
        axis = sign * np.asarray(AXES[name.lstrip("+-")], dtype=np.float64)

    endless_fs = FrameSet("endless", args.endless, args.endless_frames)
    source_fs = FrameSet("source", args.source, args.source_frames)

    if args.range:
        lo, hi = args.range
        if not hi > lo:
            raise InputError(f"--range {lo} {hi}: HI must exceed LO")
    else:
        f0 = source_fs.read(source_fs.frames[0])
        s0 = f0.positions @ axis
        if s0.size == 0:
            raise InputError(f"{f0.path}: no particles; give --range")
        lo, hi = float(s0.min()), float(s0.max())
    plane_normal = unit(args.flux_normal, "--flux-normal") if args.flux_normal else axis
    plane_point = np.asarray(args.flux_point, dtype=np.float64) if args.flux_point else axis * 0.5 * (lo + hi)

    cfg = Config(args, axis, lo, hi, plane_point, plane_normal)
    progress = not args.quiet
    rng = np.random.default_rng(SEED)
    cfg.samples_per_frame = max(1, int(math.ceil(KS_SAMPLES / len(endless_fs.frames))))
    E = measure_set(endless_fs, cfg, rng, progress)
    cfg.samples_per_frame = max(1, int(math.ceil(KS_SAMPLES / len(source_fs.frames))))
    S = measure_set(source_fs, cfg, rng, progress)

    res = {"endless": {"pattern": args.endless, "frames": len(endless_fs.frames),
                       "first": endless_fs.frames[0], "last": endless_fs.frames[-1], "has_weight": E["has_weight"]},
           "source": {"pattern": args.source, "frames": len(source_fs.frames),
                      "first": source_fs.frames[0], "last": source_fs.frames[-1], "has_weight": S["has_weight"]},
           "axis": axis, "range": [lo, hi], "min_source": args.min_source, "thin_fraction": THIN_FRACTION,
           "seed": SEED}

    # 1. cells
    centres = 0.5 * (cfg.cell_edges[:-1] + cfg.cell_edges[1:])
    ref = S["cells"].mean(axis=0)
    used = ref >= args.min_source
    if not used.any():
        raise InputError(f"no {args.cell} m cell in range {lo:.4g}..{hi:.4g} has a source mean of at least "
                         f"{args.min_source} (largest {ref.max():.3g}): check --source, --axis, --range")
    re_, rs_ = ratio_figures(E["cells"], ref, used, centres, E["frames"]), \
        ratio_figures(S["cells"], ref, used, centres, S["frames"])
    res["cells"] = {"width": args.cell, "count": int(used.size), "used": int(used.sum()), "used_mask": used,
                    "centres": centres, "source_mean": ref,
                    "source_p01": np.percentile(S["cells"], 1, axis=0),
                    "source_p99": np.percentile(S["cells"], 99, axis=0),
                    "endless_p01": np.percentile(E["cells"], 1, axis=0),
                    "endless_median": np.percentile(E["cells"], 50, axis=0),
                    "endless_p99": np.percentile(E["cells"], 99, axis=0)}
    res["ratio"] = {"endless": {k: v for k, v in re_.items() if not k.startswith("per_frame")},
                    "source": {k: v for k, v in rs_.items() if not k.startswith("per_frame")}}
    # 2. thin slices
    sref = S["slices"].mean(axis=0)
    sused = sref >= args.min_source
    te = thin_figures(E["slices"], sref, sused, E["frames"])
    ts = thin_figures(S["slices"], sref, sused, S["frames"])
    res["slices"] = {"width": args.slice, "count": int(sused.size), "used": int(sused.sum())}
    res["thin"] = {"endless": {k: v for k, v in te.items() if not k.startswith("per_frame")},
                   "source": {k: v for k, v in ts.items() if not k.startswith("per_frame")}}
    # 3. counts
    res["count"] = {
        "endless_weighted_mean": mean(E["wcount"]), "source_weighted_mean": mean(S["wcount"]),
        "endless_weighted_std": std(E["wcount"]), "source_weighted_std": std(S["wcount"]),
        "endless_unweighted_mean": mean(E["count"]), "source_unweighted_mean": mean(S["count"]),
    }
    res["count"]["ratio"] = div(res["count"]["endless_weighted_mean"], res["count"]["source_weighted_mean"])
    res["count"]["unweighted_ratio"] = div(res["count"]["endless_unweighted_mean"],
                                           res["count"]["source_unweighted_mean"])
    # 4. flux
    if E["has_ids"] and S["has_ids"] and np.isfinite(E["flux"]).any() and np.isfinite(S["flux"]).any():
        fl = {"available": True, "plane_point": plane_point, "plane_normal": plane_normal,
              "endless_mean": mean(E["flux"]), "endless_std": std(E["flux"]),
              "source_mean": mean(S["flux"]), "source_std": std(S["flux"]),
              "endless_pairs": int(np.isfinite(E["flux"]).sum()), "source_pairs": int(np.isfinite(S["flux"]).sum())}
        fl["mean_ratio"] = div(fl["endless_mean"], fl["source_mean"])
        fl["std_ratio"] = div(fl["endless_std"], fl["source_std"])
    else:
        why = "no particle ids in the files" if not (E["has_ids"] and S["has_ids"]) else \
            "no two consecutive frame numbers in a set"
        fl = {"available": False, "reason": why, "plane_point": plane_point, "plane_normal": plane_normal}
    res["flux"] = fl
    # 5. velocities
    if E["has_velocity"] and S["has_velocity"] and E["vel_w"] > 0 and S["vel_w"] > 0:
        from scipy.stats import ks_2samp
        es, ss = np.concatenate(E["speed_sample"]), np.concatenate(S["speed_sample"])
        ez, sz = np.concatenate(E["vz_sample"]), np.concatenate(S["vz_sample"])
        ks_s, ks_z = ks_2samp(es, ss), ks_2samp(ez, sz)
        res["velocity"] = {
            "available": True,
            "endless_mean_speed": E["speed_wsum"] / E["vel_w"], "source_mean_speed": S["speed_wsum"] / S["vel_w"],
            "endless_mean_vz": E["vz_wsum"] / E["vel_w"], "source_mean_vz": S["vz_wsum"] / S["vel_w"],
            "ks_speed": float(ks_s.statistic), "ks_speed_pvalue": float(ks_s.pvalue),
            "ks_vz": float(ks_z.statistic), "ks_vz_pvalue": float(ks_z.pvalue),
            "ks_samples": [int(es.size), int(ss.size)],
            "speed_bins": REPORT_SPEED_BINS, "vz_bins": REPORT_VZ_BINS,
            "endless_speed_hist": E["speed_hist"] / E["vel_w"], "source_speed_hist": S["speed_hist"] / S["vel_w"],
            "endless_vz_hist": E["vz_hist"] / E["vel_w"], "source_vz_hist": S["vz_hist"] / S["vel_w"],
            "note": "weighted, particles within range; KS on weight-proportional samples (p-values assume "
                    "independent samples, which frames are not)",
        }
        res["velocity"]["mean_speed_ratio"] = div(res["velocity"]["endless_mean_speed"],
                                                  res["velocity"]["source_mean_speed"])
    else:
        res["velocity"] = {"available": False, "reason": "no velocities (vx vy vz) in the files, or no weight in range"}
    # spheres
    res["spheres"] = []
    for j, sph in enumerate(cfg.spheres):
        res["spheres"].append({
            "index": j, "centre": sph[:3], "radius": float(sph[3]), "threshold": 0.5 * args.particle_radius,
            "endless_total": int(E["sphere_count"][j].sum()), "source_total": int(S["sphere_count"][j].sum()),
            "endless_max_per_frame": int(E["sphere_count"][j].max()),
            "source_max_per_frame": int(S["sphere_count"][j].max()),
            "endless_frames_with_any": int((E["sphere_count"][j] > 0).sum()),
            "source_frames_with_any": int((S["sphere_count"][j] > 0).sum()),
            "endless_max_depth": float(E["sphere_max_depth"][j]) if E["sphere_max_depth"][j] > 0 else 0.0,
            "source_max_depth": float(S["sphere_max_depth"][j]) if S["sphere_max_depth"][j] > 0 else 0.0,
            "endless_per_frame": E["sphere_count"][j], "source_per_frame": S["sphere_count"][j]})
    # 6. classifier
    if args.classifier:
        cref = S["clf_cells"].mean(axis=0)
        cused = cref >= args.min_source
        clf = {"C": 1.0, "folds": 5, "seed": SEED, "balanced": True, "time_blocked": True}
        if cused.any():
            clf["cells"] = classify(E["clf_cells"][:, cused] / cref[cused], S["clf_cells"][:, cused] / cref[cused])
        else:
            clf["cells"] = {"accuracy": None, "reason": "no classifier cell with enough source particles"}
        clf["cells"]["cell"] = args.classifier_cell
        if res["velocity"]["available"]:
            clf["speed"] = classify(E["speed12"], S["speed12"])
            clf["vz"] = classify(E["vz12"], S["vz12"])
        else:
            clf["speed"] = clf["vz"] = {"accuracy": None, "reason": "no velocities"}
        res["classifier"] = clf
    # per frame
    res["per_frame"] = {
        "endless": {"frame": E["frames"], "weighted_count": E["wcount"], "count": E["count"],
                    "max_cell_ratio": re_.get("per_frame_max"), "min_cell_ratio": re_.get("per_frame_min"),
                    "min_slice_ratio": te.get("per_frame_min"), "thin": te.get("per_frame_thin"), "flux": E["flux"]},
        "source": {"frame": S["frames"], "weighted_count": S["wcount"], "count": S["count"],
                   "max_cell_ratio": rs_.get("per_frame_max"), "min_cell_ratio": rs_.get("per_frame_min"),
                   "min_slice_ratio": ts.get("per_frame_min"), "thin": ts.get("per_frame_thin"), "flux": S["flux"]},
    }
    # headline figures, flat
    res["summary"] = {
        "p01": re_["p01"], "p99": re_["p99"], "max": re_["max"],
        "source_p01": rs_["p01"], "source_p99": rs_["p99"], "source_max": rs_["max"],
        "thin_share": te["share"], "source_thin_share": ts["share"],
        "count_ratio": res["count"]["ratio"], "unweighted_count_ratio": res["count"]["unweighted_ratio"],
        "flux_std_ratio": fl.get("std_ratio"), "flux_mean_ratio": fl.get("mean_ratio"),
        "ks_speed": res["velocity"].get("ks_speed"),
    }
    if args.classifier:
        for k in ("cells", "speed", "vz"):
            res["summary"][f"classifier_{k}"] = res["classifier"][k].get("accuracy")

    print_table(res)
    if args.plot:
        try:
            plot(res, args.plot, E, S, cfg)
        except OSError as e:
            raise InputError(f"{args.plot}: cannot write the plot ({e})")
        print(f"  plot: {args.plot}")
    if args.json:
        try:
            with open(args.json, "w") as f:
                json.dump(jsonable(res), f, indent=1)
                f.write("\n")
        except OSError as e:
            raise InputError(f"{args.json}: cannot write ({e})")
        print(f"  json: {args.json}")
    return res


def main(argv=None):
    try:
        run(argv)
    except InputError as e:
        print(f"measure_seams: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:                  # e.g. piped into head
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
