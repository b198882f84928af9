#!/usr/bin/env python3
"""One-page figure of a seam measurement: reads the JSON that tools/measure_seams.py --json wrote.

    /usr/bin/python3 tools/plot_seams.py /tmp/seams/river/seams.json --name river \
        --report /tmp/seams/river/report.json --out docs/images/seams_river.png

Panels (endless frames red, the source's steady window blue):
 (a) weighted particles per metre of the axis, per cell: the source's mean and p01-p99 band, the
     endless frames' median and p01/p99 (every cell drawn over its own width);
 (b) the same as a ratio to the source's mean, with the worst endless cell of all frames marked;
 (c) per frame: the weighted count in range and the signed flux through the plane (the source as
     its mean and min-max band, since its frames are a different, shorter time span);
 (d) speed and vertical-velocity distributions (weighted, particles within range);
 a table of the headline figures, with the engine's SequenceQuality metrics beside them when
 --report (a `spillway run --report` JSON that evaluated a SequenceQuality node) is given.
Needs numpy and matplotlib only.
"""
import argparse
import json
import math
import sys

import numpy as np

RED, BLUE = "tab:red", "tab:blue"


def arr(v):
    return np.array([np.nan if x is None else x for x in v], dtype=float)


def axis_name(axis):
    names = {(1, 0, 0): "x", (0, 1, 0): "y", (0, 0, 1): "z", (-1, 0, 0): "−x", (0, -1, 0): "−y", (0, 0, -1): "−z"}
    key = tuple(int(round(a)) if abs(abs(a) - 1) < 1e-9 or abs(a) < 1e-9 else 9 for a in axis)
    return names.get(key, "(%.3g, %.3g, %.3g)" % tuple(axis))


def engine_metrics(path, node=None):
    """The metrics of the report's SequenceQuality node (or the named node): {name: value}."""
    with open(path) as f:
        rep = json.load(f)
    for n in rep.get("nodes", []):
        if (node and n["name"] == node) or (not node and n.get("type") == "SequenceQuality" and n.get("metrics")):
            return n["name"], {k: v.get("last") for k, v in n["metrics"].items()}
    return None, {}


def f3(v, d=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, int):
        return str(v)
    return f"{v:.{d}f}"


def table_rows(r, eng):
    c, fl, v = r["count"], r["flux"], r["velocity"]
    ri, rs = r["ratio"]["endless"], r["ratio"]["source"]
    g = eng.get
    rows = [
        ("cell ratio p01", ri["p01"], rs["p01"], g("cell_ratio_p01")),
        ("cell ratio p99", ri["p99"], rs["p99"], g("cell_ratio_p99")),
        ("cell ratio max", ri["max"], rs["max"], g("cell_ratio_max")),
        ("thin-frame share", r["thin"]["endless"]["share"], r["thin"]["source"]["share"], g("thin_frames")),
        ("min slice ratio", r["thin"]["endless"].get("min_slice_ratio"), r["thin"]["source"].get("min_slice_ratio"), None),
        ("count ratio (weighted)", c["ratio"], 1.0, g("count_ratio")),
        ("unweighted ratio ¹", c["unweighted_ratio"], 1.0, g("unweighted_ratio")),
    ]
    if fl.get("available"):
        rows += [("flux mean / frame", fl["endless_mean"], fl["source_mean"], g("flux_mean")),
                 ("flux std / frame ²", fl["endless_std"], fl["source_std"], g("flux_std")),
                 ("flux std ratio", fl["std_ratio"], 1.0, g("flux_std_ratio"))]
    if v.get("available"):
        rows += [("mean speed (m/s)", v["endless_mean_speed"], v["source_mean_speed"], None),
                 ("speed: KS | TV ³", v["ks_speed"], None, g("speed_distance")),
                 ("vz: KS | TV ³", v["ks_vz"], None, g("vz_distance"))]
    clf = r.get("classifier")
    if clf:
        for k, label in (("cells", "classifier: cells"), ("speed", "classifier: speed"), ("vz", "classifier: vz")):
            rows.append((label, clf[k].get("accuracy"), None, None))
    for sph in r.get("spheres", []):
        rows.append((f"sphere {sph['index']}: deep particles", sph["endless_total"], sph["source_total"],
                     None if g("solid_deep_particles") is None else int(round(g("solid_deep_particles")))))
        rows.append((f"sphere {sph['index']}: max depth (mm)", 1e3 * sph["endless_max_depth"],
                     1e3 * sph["source_max_depth"], None if g("solid_max_depth") is None else 1e3 * g("solid_max_depth")))
    return rows


def fit_y(ax, series, below=0.3, above=0.06, floor=None):
    """y limits around the data, with room below for the legend."""
    v = np.concatenate([np.asarray(s, float).ravel() for s in series])
    v = v[np.isfinite(v)]
    if v.size:
        lo, hi = v.min(), v.max()
        span = max(hi - lo, 1e-9)
        bottom = lo - below * span
        ax.set_ylim(bottom if floor is None else max(bottom, floor), hi + above * span)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("json", help="measure_seams.py --json output")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--name", default="", help="what was measured (the graph), for the title")
    p.add_argument("--report", help="a spillway --report JSON with a SequenceQuality node, for the engine column")
    p.add_argument("--quality-node", help="that node's name (default: the first SequenceQuality node)")
    p.add_argument("--window-label", default="capture window", help="what the source frames are, for the title")
    a = p.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(a.json) as f:
        r = json.load(f)
    qname, eng = engine_metrics(a.report, a.quality_node) if a.report else (None, {})
    lo, hi = r["range"]
    cw = r["cells"]["width"]
    n = len(r["cells"]["centres"])
    edges = np.minimum(lo + cw * np.arange(n + 1), hi)
    width = np.diff(edges)
    used = np.asarray(r["cells"]["used_mask"], bool)
    sm = arr(r["cells"]["source_mean"])
    ax_label = f"distance along {axis_name(r['axis'])} (m)"

    fig = plt.figure(figsize=(15, 12.5))
    gs = fig.add_gridspec(4, 3, width_ratios=[1, 1, 1.0], height_ratios=[1.5, 1.1, 1, 1], hspace=0.42, wspace=0.28)
    e, s = r["endless"], r["source"]
    fig.suptitle(f"{a.name + ': ' if a.name else ''}seams of {e['frames']} endless frames ({e['first']}–{e['last']}) "
                 f"against the source's {s['frames']} frames {s['first']}–{s['last']} ({a.window_label}),\n"
                 f"range {lo:g}–{hi:g} m along {axis_name(r['axis'])}", fontsize=12.5, y=1.01)

    # (a) profile per metre
    a1 = fig.add_subplot(gs[0, :2])
    per_m = lambda key: arr(r["cells"][key]) / width  # noqa: E731
    band = np.vstack([per_m("source_p01"), per_m("source_p99")])
    a1.stairs(band[1], edges, baseline=band[0], fill=True, color=BLUE, alpha=0.22, label="source p01–p99")
    a1.stairs(sm / width, edges, baseline=None, color=BLUE, lw=2.2, label="source mean")
    a1.stairs(per_m("endless_median"), edges, baseline=None, color=RED, lw=1.6, label="endless median")
    a1.stairs(per_m("endless_p01"), edges, baseline=None, color=RED, lw=1.1, ls=":", label="endless p01")
    a1.stairs(per_m("endless_p99"), edges, baseline=None, color=RED, lw=1.1, ls="--", label="endless p99")
    for i in np.flatnonzero(~used):
        a1.axvspan(edges[i], edges[i + 1], color="0.85", zorder=0)
    a1.set_ylabel("weighted particles per m of axis")
    fit_y(a1, [band[0], band[1], per_m("endless_p01"), per_m("endless_p99")], below=0.3, floor=0.0)
    a1.set_xlim(lo, hi)
    a1.set_title(f"(a) water along the axis, {cw:g} m cells", loc="left", fontsize=10.5)
    a1.legend(fontsize=8.5, ncol=5, loc="best")
    a1.set_xlabel(ax_label)
    a1.grid(alpha=0.25)

    # (b) ratio to the source mean
    a2 = fig.add_subplot(gs[1, :2], sharex=a1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rat = lambda key: np.where(used, arr(r["cells"][key]) / sm, np.nan)  # noqa: E731
    a2.stairs(rat("source_p99"), edges, baseline=rat("source_p01"), fill=True, color=BLUE, alpha=0.22,
              label="source p01–p99")
    a2.stairs(rat("endless_median"), edges, baseline=None, color=RED, lw=1.6, label="endless median")
    a2.stairs(rat("endless_p01"), edges, baseline=None, color=RED, lw=1.1, ls=":", label="endless p01")
    a2.stairs(rat("endless_p99"), edges, baseline=None, color=RED, lw=1.1, ls="--", label="endless p99")
    a2.axhline(1.0, color="0.4", lw=0.7)
    for key, mk, lab in (("max_at", "v", "max"), ("min_at", "^", "min")):
        at = r["ratio"]["endless"].get(key)
        if at:
            val = r["ratio"]["endless"][lab]
            a2.plot([at["cell_centre"]], [val], marker=mk, color="k", ms=7, ls="none",
                    label=f"endless {lab} {val:.3f} (frame {at['frame']})")
    a2.set_ylabel("ratio to the source mean")
    ext = [rat("source_p01"), rat("source_p99"), rat("endless_p01"), rat("endless_p99"), [1.0]]
    ext += [[r["ratio"]["endless"][k]] for k in ("max", "min") if r["ratio"]["endless"].get(k) is not None]
    fit_y(a2, ext, below=0.45)
    a2.set_xlabel(ax_label)
    a2.set_title("(b) the same as a ratio to the source's mean per cell (1 = the source)", loc="left", fontsize=10.5)
    a2.legend(fontsize=8.5, ncol=3, loc="lower left")
    a2.grid(alpha=0.25)

    # (c) per frame
    pe, ps = r["per_frame"]["endless"], r["per_frame"]["source"]
    fe = arr(pe["frame"])
    for col, key, title, unit in ((0, "weighted_count", "(c) weighted particles in range, per frame", "particles"),
                                  (1, "flux", "(d) signed flux through the plane, per frame", "particles / frame")):
        ax = fig.add_subplot(gs[2, col])
        ye, ys = arr(pe[key]), arr(ps[key])
        ys = ys[np.isfinite(ys)]
        if ys.size:
            ax.axhspan(ys.min(), ys.max(), color=BLUE, alpha=0.18, label="source min–max")
            ax.axhline(ys.mean(), color=BLUE, lw=1.8, label=f"source mean {ys.mean():.1f} (std {ys.std(ddof=1):.2f})")
        ok = np.isfinite(ye)
        ax.plot(fe[ok], ye[ok], color=RED, lw=0.6, label=f"endless (mean {ye[ok].mean():.1f}, std {ye[ok].std(ddof=1):.2f})")
        ax.set_xlabel("endless frame")
        ax.set_ylabel(unit)
        ax.set_title(title, loc="left", fontsize=10.5)
        lo_y = min(np.nanmin(ye), ys.min() if ys.size else np.inf)
        hi_y = max(np.nanmax(ye), ys.max() if ys.size else -np.inf)
        ax.set_ylim(lo_y - 0.15 * (hi_y - lo_y), hi_y + 0.45 * (hi_y - lo_y))
        ax.legend(fontsize=8, loc="upper left", ncol=1)
        ax.grid(alpha=0.25)
        if key == "flux" and r["flux"].get("available"):
            pp, nn = r["flux"]["plane_point"], r["flux"]["plane_normal"]
            ax.text(0.99, 0.03, "plane through (%.3g, %.3g, %.3g) m,\nnormal (%.3g, %.3g, %.3g)" % (*pp, *nn),
                    transform=ax.transAxes, ha="right", va="bottom", fontsize=7.5, color="0.3")

    # (e) velocity distributions
    v = r["velocity"]
    if v.get("available"):
        for col, key, bins_key, title, xl in ((0, "speed", "speed_bins", "(e) speed", "speed (m/s)"),
                                              (1, "vz", "vz_bins", "(f) vertical velocity", "v_z (m/s)")):
            ax = fig.add_subplot(gs[3, col])
            b = arr(v[bins_key])
            hs, he = arr(v[f"source_{key}_hist"]), arr(v[f"endless_{key}_hist"])
            ax.stairs(hs / np.diff(b), b, fill=True, color=BLUE, alpha=0.35, label="source")
            ax.stairs(he / np.diff(b), b, baseline=None, color=RED, lw=1.5, label="endless")
            nz = np.flatnonzero((hs + he) > 1e-4)
            if nz.size:
                ax.set_xlim(b[max(nz[0] - 1, 0)], b[min(nz[-1] + 2, b.size - 1)])
            tv = 0.5 * np.nansum(np.abs(hs - he))
            ax.set_title(f"{title}: KS {v[f'ks_{key}']:.3f}, TV {tv:.3f} (0.1 m/s bins)", loc="left", fontsize=10.5)
            ax.set_xlabel(xl)
            ax.set_ylabel("weighted share per m/s")
            ax.legend(fontsize=8.5, loc="best")
            ax.grid(alpha=0.25)

    # the table
    at = fig.add_subplot(gs[:, 2])
    at.axis("off")
    rows = table_rows(r, eng)
    cells = [[name, f3(x), f3(y), f3(z)] for name, x, y, z in rows]
    cols = ["measure", "endless", "source", "engine"]
    if not eng:
        cells = [c[:3] for c in cells]
        cols = cols[:3]
    tab = at.table(cellText=cells, colLabels=cols, loc="upper center", cellLoc="right", colLoc="center",
                   colWidths=[0.46, 0.18, 0.18, 0.18][:len(cols)])
    tab.auto_set_font_size(False)
    tab.set_fontsize(8.8)
    tab.scale(1.0, 1.45)
    for (i, j), cell in tab.get_celld().items():
        if j == 0:
            cell.set_text_props(ha="left")
        if i == 0:
            cell.set_text_props(weight="bold")
    notes = [f"engine: the metrics of SequenceQuality node '{qname}' (--report)." if qname else "",
             "Cell and slice ratios: weighted counts over the source's mean in that cell;",
             f"a frame is thin when a {r['slices']['width']:g} m slice holds < {r['thin_fraction']:.0%} of it.",
             "Classifier: held-out accuracy telling endless from source frames,",
             "0.5 = indistinguishable (noise 1 sd %s)." % f3(r["classifier"]["cells"].get("noise_1sd"))
             if r.get("classifier") else "",
             "¹ measure_seams: endless unweighted / source count;",
             "   engine: endless unweighted / endless weighted.",
             "² measure_seams: sample std (n−1); engine: population std (n).",
             "³ measure_seams: KS, particles within range; engine: total",
             "   variation of 12 bins of 0.25 m/s, within range."]
    at.text(0.0, 0.36, "\n".join(x for x in notes if x), transform=at.transAxes, fontsize=8.5, va="top", color="0.25")

    fig.subplots_adjust(top=0.95, left=0.05, right=0.99, bottom=0.05)
    fig.savefig(a.out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    print(f"plot_seams: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
