#!/usr/bin/env python3
"""Surface accuracy against run time (tools/surface_study.sh).

Reads the CSV of bench/surface_accuracy.cpp (one row per shape, voxel size and
kernel radius; `#` lines are comments), prints a Markdown table and draws, per
shape, the volume error and the mean vertex distance to the true surface against
the meshing time, one line per kernel radius (its points: the voxel sizes).

    /usr/bin/python3 tools/plot_surface_study.py --out docs/images/surface_accuracy.png \\
        docs/data/surface_accuracy.csv
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

R = 0.01  # particle radius of the study


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    for r in rows:
        for k in r:
            if k != "shape":
                r[k] = float(r[k])
    return rows


def radius_label(x):
    return f"{x / R:g}r"


def table(rows):
    lines = [
        "| shape | voxel | kernel radius | volume error | mean \\|distance\\| | max \\|distance\\| | vertices | time (ms) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        default = r["voxel_size"] == 0.01 and r["kernel_radius"] == 0.04
        mark = "**" if default else ""
        if r["vertices"] == 0:
            lines.append(
                f"| {r['shape']} | {r['voxel_size'] * 1000:g} mm | {r['kernel_radius'] * 1000:g} mm "
                f"({radius_label(r['kernel_radius'])}) | no surface | | | 0 | {1000 * r['seconds']:.1f} |"
            )
            continue
        lines.append(
            f"| {r['shape']} | {mark}{r['voxel_size'] * 1000:g} mm{mark} | {mark}{r['kernel_radius'] * 1000:g} mm "
            f"({radius_label(r['kernel_radius'])}){mark} | {r['volume_error_percent']:+.2f}% | "
            f"{1000 * r['mean_abs_distance']:.2f} mm | {1000 * r['max_abs_distance']:.1f} mm | "
            f"{r['vertices']:,.0f} | {1000 * r['seconds']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def plot(rows, out):
    shapes = [s for s in ("sphere", "box") if any(r["shape"] == s for r in rows)]
    fig, axes = plt.subplots(2, len(shapes), figsize=(5 * len(shapes), 7), dpi=120, squeeze=False)
    kernels = sorted({r["kernel_radius"] for r in rows})
    markers = {0.005: "o", 0.01: "s", 0.02: "^"}
    for c, shape in enumerate(shapes):
        for h in kernels:
            pts = [r for r in rows if r["shape"] == shape and r["kernel_radius"] == h and r["vertices"] > 0]
            pts.sort(key=lambda r: r["seconds"])
            if not pts:
                continue
            t = [1000 * p["seconds"] for p in pts]
            for row, key, scale in ((0, "volume_error_percent", 1.0), (1, "mean_abs_distance", 1000.0)):
                ax = axes[row][c]
                (line,) = ax.plot(t, [scale * p[key] for p in pts], "-", label=f"h = {h * 1000:g} mm ({radius_label(h)})")
                for p, x in zip(pts, t):
                    ax.plot([x], [scale * p[key]], markers.get(p["voxel_size"], "x"), color=line.get_color())
                    ax.annotate(f"{p['voxel_size'] * 1000:g}", (x, scale * p[key]), fontsize=6,
                                textcoords="offset points", xytext=(3, 3))
        for row in range(2):
            ax = axes[row][c]
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.xaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.tick_params(axis="x", which="minor", labelsize=6)
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xlabel("meshing time (ms, median, 2 threads)")
        axes[0][c].axhline(0.0, color="0.5", lw=0.8)
        axes[0][c].set_ylabel("volume error (%)")
        axes[0][c].set_title(f"{shape}: volume error (labels: voxel size, mm)", fontsize=9)
        axes[1][c].set_yscale("log")
        axes[1][c].yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        axes[1][c].set_ylabel("mean |vertex distance| (mm)")
        axes[1][c].set_title(f"{shape}: mean vertex distance to the true surface", fontsize=9)
        axes[0][c].legend(fontsize=7)
    fig.suptitle("Surface accuracy against run time: particles at rest, spacing 20 mm, iso 0.5", fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fig.savefig(out)
    print(f"plot_surface_study: wrote {out}", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="the CSV of bench/surface_accuracy.cpp")
    ap.add_argument("--out", default="docs/images/surface_accuracy.png")
    ap.add_argument("--table", help="also write the Markdown table here")
    args = ap.parse_args()
    rows = read(args.csv)
    md = table(rows)
    print(md, end="")
    if args.table:
        with open(args.table, "w") as f:
            f.write(md)
    plot(rows, args.out)


if __name__ == "__main__":
    main()
