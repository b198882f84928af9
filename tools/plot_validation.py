#!/usr/bin/env python3
"""Error against run time for the validation study (tools/validation_study.sh).

Reads the CSV tables that `spillway sweep` wrote for the dam break
(dam_break.rR.csv: one per particle radius R, varying sim.method; error: the
SurgeFront metric rms_error, and height_rms_error, the residual column height's,
where the table has it) and the hydrostatic tank (hydrostatic.rR.csv, the
same; error: the SPHSolver metric gauge_error),
draws error against the solver's run time (SPHSolver metric simulation_seconds)
on log-log axes, one line per case and method, and prints a Markdown table.

    python3 tools/plot_validation.py --out docs/images/validation_error_vs_time.png \
        --table build/validation-study/table.md build/validation-study/*.csv

With --front LABEL=TRAJECTORY.csv (the dam-break graph's out/dam_break/trajectory.csv;
repeatable) it also draws Z against T with the experiment (--reference, Table 2), to
--front-out, and, for the trajectories with the columns T_height and H, the residual
column height H against T_height with the experiment's Table 6, to --height-out.
"""
import argparse
import csv
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def number(row, key):
    v = row.get(key, "")
    return float(v) if v not in ("", None) else None


def collect(paths):
    """One record per sweep point: case, method, r, particles, steps, seconds, wall, error, height_error.

    height_error: the dam break's SurgeFront metric height_rms_error, None where the table lacks it
    (sweeps from before the height series, or with front.compare_height false)."""
    records = []
    for path in paths:
        name = os.path.basename(path)
        m = re.search(r"\.r([0-9.eE+-]+?)\.csv$", name)
        file_r = float(m.group(1)) if m else None
        height_key = None
        if name.startswith("dam_break"):
            case, error_key, height_key = "dam break", "front:rms_error", "front:height_rms_error"
        elif name.startswith("hydrostatic"):
            case, error_key = "hydrostatic", "sim:gauge_error"
        else:
            print(f"plot_validation: skipping {path} (not dam_break*.csv or hydrostatic*.csv)", file=sys.stderr)
            continue
        for row in read_rows(path):
            r = number(row, "sim.particle_radius") or file_r
            rec = {
                "case": case,
                "method": row.get("sim.method", "dfsph"),
                "r": r,
                "status": row["status"],
                "particles": number(row, "sim:particles_alive"),
                "steps": number(row, "sim:steps"),
                "seconds": number(row, "sim:simulation_seconds"),
                "wall": number(row, "wall_seconds"),
                # The dam break's errors at zero delay where the table has them (the graph's start_delay may not be 0).
                "error": number(row, error_key + "_zero_delay") if height_key and number(row, error_key + "_zero_delay")
                is not None else number(row, error_key),
                "height_error": (number(row, height_key + "_zero_delay") if number(row, height_key + "_zero_delay")
                                 is not None else number(row, height_key)) if height_key else None,
                # At the start delay fitted on the front series (SurgeFront), where the table has it.
                "delay": number(row, "front:front_best_delay") if height_key else None,
                "error_delay": number(row, "front:rms_error_at_best_delay") if height_key else None,
                "height_error_delay": number(row, "front:height_rms_error_at_front_best_delay") if height_key else None,
                "particle_max": number(row, "sim:density_error_particle_max"),
            }
            records.append(rec)
    records.sort(key=lambda x: (x["case"], x["method"], -(x["r"] or 0)))
    return records


def table(records):
    """The Markdown table; where any record has the height series, also the errors at the start
    delay fitted on the front (the delay in ms) and the worst particle's compression."""
    with_height = any(x.get("height_error") is not None for x in records)
    header = "| case | method | r (m) | particles | steps | solver time (s) | point wall time (s) | error |"
    rule = "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    if with_height:
        header += " height error | fitted delay | front error at it | height error at it | worst particle |"
        rule += " ---: | ---: | ---: | ---: | ---: |"
    lines = [header, rule]
    pct = lambda v: f" {100 * v:.2f}% |" if v is not None else " |"  # noqa: E731
    for x in records:
        if x["status"] != "ok":
            lines.append(f"| {x['case']} | {x['method'].upper()} | {x['r']:g} | | | | | failed |" +
                         (" | | | | |" if with_height else ""))
            continue
        line = (
            f"| {x['case']} | {x['method'].upper()} | {x['r']:g} | {x['particles']:,.0f} | {x['steps']:,.0f} | "
            f"{x['seconds']:.1f} | {x['wall']:.1f} | {100 * x['error']:.2f}% |"
        )
        if with_height:
            line += pct(x.get("height_error"))
            d = x.get("delay")
            line += f" {1000 * d:.1f} ms |" if d is not None else " |"
            line += pct(x.get("error_delay")) + pct(x.get("height_error_delay")) + pct(x.get("particle_max"))
        lines.append(line)
    return "\n".join(lines) + "\n"


def plot(records, out):
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    styles = {"dfsph": "-", "wcsph": "--"}
    markers = {"dam break": "o", "hydrostatic": "s"}
    for case in sorted({x["case"] for x in records}):
        for method in sorted({x["method"] for x in records}):
            pts = [x for x in records if x["case"] == case and x["method"] == method and x["status"] == "ok"]
            if not pts:
                continue
            pts.sort(key=lambda x: x["seconds"])
            ax.plot([p["seconds"] for p in pts], [100 * p["error"] for p in pts], styles.get(method, ":"),
                    marker=markers.get(case, "x"), label=f"{case}, {method.upper()}")
            for p in pts:
                ax.annotate(f"r={p['r'] * 1000:g} mm", (p["seconds"], 100 * p["error"]), fontsize=7,
                            textcoords="offset points", xytext=(4, 4))
            heights = [p for p in pts if p.get("height_error") is not None]
            if heights:
                ax.plot([p["seconds"] for p in heights], [100 * p["height_error"] for p in heights],
                        styles.get(method, ":"), marker="^", label=f"{case} (column height), {method.upper()}")
            delayed = [p for p in pts if p.get("error_delay") is not None]
            if delayed:
                ax.plot([p["seconds"] for p in delayed], [100 * p["error_delay"] for p in delayed],
                        styles.get(method, ":"), marker="o", mfc="none",
                        label=f"{case} (front, fitted delay), {method.upper()}")
                ax.plot([p["seconds"] for p in delayed], [100 * p["height_error_delay"] for p in delayed],
                        styles.get(method, ":"), marker="^", mfc="none",
                        label=f"{case} (column height, front's delay), {method.upper()}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.yaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.set_xlabel("solver run time (s, 2-core VM)")
    ax.set_ylabel("error (%)")
    with_height = any(x.get("height_error") is not None for x in records)
    ax.set_title("Error against run time: dam break (RMS front, % of Z" + ("; column height, % of H" if with_height else "")
                 + ")\nand hydrostatic (floor pressure)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fig.savefig(out)
    print(f"plot_validation: wrote {out}", file=sys.stderr)


def read_reference(reference, series):
    """The (T, value) rows of one series of the reference CSV (series, T, value; # comments)."""
    ref = []
    with open(reference) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            if row["series"] == series:
                ref.append((float(row["T"]), float(row["value"])))
    return ref


def plot_front(fronts, reference, out, delay=0.0, a=0.1):
    """Z against T; with delay > 0 s each trajectory again, dashed, shifted later by the start delay."""
    ref = read_reference(reference, "front")
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    shift = delay * (2 * 9.81 / a) ** 0.5
    for spec in fronts:
        label, _, path = spec.rpartition("=")
        traj = read_rows(path)
        line, = ax.plot([float(r["T"]) for r in traj], [float(r["Z"]) for r in traj], "-", label=label or path)
        if delay > 0:
            ax.plot([float(r["T"]) + shift for r in traj], [float(r["Z"]) for r in traj], "--", color=line.get_color(),
                    label=f"{label or path}, {1000 * delay:g} ms later")
    ax.plot([t for t, _ in ref], [z for _, z in ref], "o", label="Martin and Moyce (1952), Table 2")
    ax.axvspan(0.4, 3.3, color="0.9", zorder=0, label="compared: T = 0.4 to 3.3")
    ax.set_xlabel("T = t sqrt(2g/a)")
    ax.set_ylabel("Z = x/a")
    ax.set_xlim(0, 3.6)
    ax.set_ylim(1, 4.6)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    print(f"plot_validation: wrote {out}", file=sys.stderr)


def plot_height(fronts, reference, out, delay=0.0, a=0.1):
    """H against T_height (the trajectories' columns of those names) with Table 6, and with delay > 0 s each again,
    dashed, shifted later by the start delay; False when no trajectory has them."""
    curves = []
    for spec in fronts:
        label, _, path = spec.rpartition("=")
        traj = read_rows(path)
        if not traj or "T_height" not in traj[0] or "H" not in traj[0]:
            print(f"plot_validation: {path} has no T_height and H columns (a SurgeFront before version 2); "
                  "not in the height plot", file=sys.stderr)
            continue
        curves.append((label or path, [float(r["T_height"]) for r in traj], [float(r["H"]) for r in traj]))
    if not curves:
        return False
    ref = read_reference(reference, "height")
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    shift = delay * (9.81 / a) ** 0.5
    for label, T, H in curves:
        line, = ax.plot(T, H, "-", label=label)
        if delay > 0:
            ax.plot([t + shift for t in T], H, "--", color=line.get_color(), label=f"{label}, {1000 * delay:g} ms later")
    if ref:
        ax.plot([t for t, _ in ref], [h for _, h in ref], "o", label="Martin and Moyce (1952), Table 6")
    ax.axvspan(0.5, 7.5, color="0.9", zorder=0, label="compared: T = 0.5 to 7.5")
    ax.set_xlabel("T = t sqrt(g/a)")
    ax.set_ylabel("H = eta/(n^2 a)")
    ax.set_xlim(0, 8)
    ax.set_ylim(0, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fig.savefig(out)
    print(f"plot_validation: wrote {out}", file=sys.stderr)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", nargs="*", help="sweep tables (dam_break.rR.csv, hydrostatic.rR.csv)")
    ap.add_argument("--out", default="docs/images/validation_error_vs_time.png")
    ap.add_argument("--table", help="also write the Markdown table here")
    ap.add_argument("--front", action="append", default=[],
                    help="LABEL=TRAJECTORY.csv: a dam-break trajectory to plot against the experiment (repeatable)")
    ap.add_argument("--reference", default="graphs/validation/martin_moyce_1952.csv")
    ap.add_argument("--front-out", default="docs/images/dam_break_front.png")
    ap.add_argument("--height-out", default="docs/images/dam_break_height.png",
                    help="where the residual column height against T_height goes (with --front)")
    ap.add_argument("--delay", type=float, default=0.0,
                    help="with --front: also draw each trajectory shifted later by this start delay (s)")
    ap.add_argument("--column-width", type=float, default=0.1, help="a, m, for the T scales of --delay")
    args = ap.parse_args()
    if args.csv:
        records = collect(args.csv)
        md = table(records)
        print(md, end="")
        if args.table:
            with open(args.table, "w") as f:
                f.write(md)
        plot(records, args.out)
    if args.front:
        plot_front(args.front, args.reference, args.front_out, args.delay, args.column_width)
        plot_height(args.front, args.reference, args.height_out, args.delay, args.column_width)


if __name__ == "__main__":
    main()
