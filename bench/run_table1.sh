#!/usr/bin/env bash
# The paper's Table 1 on this machine (docs/performance.md, "The paper's Table 1"):
#   Ts     simulating 200 frames (river; both pipes of the blended-pipe scene)
#   T_CPG  making one frame of particle data from the database (frame 1,000,000 on its own)
#   T_CEA  making 1,000 endless frames: particles alone, and with their surfaces (MarchingCubes)
#   T_BPG  blending two groups of 566 particles (bench_blend), and the whole Blend node of the pipe scene
# plus what the paper does not list: building the database (capture, groups, similarity, sequence).
# Every stage runs into a fresh cache, so nothing is reused from an earlier run; the per-frame
# stages of T_CEA are kept in memory (no disk cache), as the paper's timing is of making the
# frames, not of storing them. Run on an otherwise idle machine: the figures are wall-clock.
#   BUILD_DIR=build  KEEP=1 (keep the scratch folder)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
cmake --build "$build" --target spillway bench_blend >/dev/null
bin="$build/bin/spillway"
scratch=$(mktemp -d /tmp/spillway-table1.XXXXXX)
[[ "${KEEP:-0}" == 1 ]] || trap 'rm -rf "$scratch"' EXIT
cache="$scratch/cache"
mkdir -p graphs/out
# Copies of the graphs beside the originals (relative paths resolve the same way) with every
# per-frame stage kept out of the disk cache.
for g in river pipe_blend; do
  { echo "cache: {per_frame: memory}"; grep -v '^cache:' "graphs/$g.yaml"; } > "graphs/out/.table1_$g.yaml"
  sed -i 's#path: "out/#path: "table1/#; s#path: out/#path: table1/#' "graphs/out/.table1_$g.yaml"
done

run() {  # run NAME GRAPH ARGS...: one timed run, its report in $scratch/NAME.json
  local name=$1 graph=$2
  shift 2
  "$bin" run "$graph" --cache-dir "$cache" --quiet --report "$scratch/$name.json" "$@" >/dev/null
}

river=graphs/out/.table1_river.yaml
pipe=graphs/out/.table1_pipe_blend.yaml
# Ts is the paper's 200 frames (6.6334 s at 30 fps); the graphs simulate longer (10-12 s) so that the
# database is captured from steady flow, and the stages after Ts use the graphs as shipped, so their
# simulations are made first, untimed.
run river_sim "$river" --target sim --set sim.duration=6.6334
"$bin" run "$river" --cache-dir "$cache" --quiet --target sim >/dev/null
run river_db "$river" --target sequence
run river_cpg "$river" --target endless --frames 1000000
run river_cea "$river" --target endless --frames 0:999
run river_cea_surf "$river" --target surface --frames 0:999
run pipe_sim "$pipe" --target curved_sim --target straight_sim --set curved_sim.duration=6.6334 --set straight_sim.duration=6.6334
"$bin" run "$pipe" --cache-dir "$cache" --quiet --target curved_sim --target straight_sim >/dev/null
run pipe_db "$pipe" --target sequence
run pipe_cpg "$pipe" --target endless --frames 1000000
run pipe_cea "$pipe" --target endless --frames 0:999
run pipe_cea_surf "$pipe" --target surface --frames 0:999
"$build/bin/bench_blend" --benchmark_filter='BM_Blend566' --benchmark_repetitions=5 \
  --benchmark_report_aggregates_only=true --benchmark_format=json >"$scratch/blend.json" 2>/dev/null

/usr/bin/python3 - "$scratch" <<'PY'
import json, sys, os
d = sys.argv[1]
def rep(n): return json.load(open(os.path.join(d, n + ".json")))
def node(r, name): return next(x for x in r["nodes"] if x["name"] == name)
def wall(n): return rep(n)["wall_seconds"]
def ran(r, names): return sum(node(r, x)["compute_seconds"] for x in names)
blend = json.load(open(os.path.join(d, "blend.json")))
med = [b for b in blend["benchmarks"] if b.get("aggregate_name") == "median"]
scale = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}
tbpg = max(b["real_time"] * scale[b["time_unit"]] for b in med) if med else float("nan")  # the slower weight
pdb = rep("pipe_db")
blend_node = node(pdb, "blend")["compute_seconds"]
print("| scene | Ts (200 frames) | database | T_CPG (one frame) | T_CEA (1,000 frames) | T_CEA with surfaces | T_BPG |")
print("| --- | --- | --- | --- | --- | --- | --- |")
rs = rep("river_sim")
print("| river | %.1f s | %.2f s | %.3f s | %.1f s | %.1f s | — |" % (
    wall("river_sim"), wall("river_db"), node(rep("river_cpg"), "endless")["compute_seconds"],
    wall("river_cea"), wall("river_cea_surf")))
ps = rep("pipe_sim")
print("| pipe (curved + straight) | %.1f s (%.1f + %.1f) | %.2f s | %.3f s | %.1f s | %.1f s | %.4f s (566 x 566); Blend node %.2f s |" % (
    wall("pipe_sim"), node(ps, "curved_sim")["compute_seconds"], node(ps, "straight_sim")["compute_seconds"],
    wall("pipe_db"), node(rep("pipe_cpg"), "endless")["compute_seconds"], wall("pipe_cea"), wall("pipe_cea_surf"),
    tbpg, blend_node))
for n in ["river_cea", "river_cea_surf", "pipe_cea", "pipe_cea_surf"]:
    r = rep(n)
    parts = ", ".join("%s %.1f s" % (x["name"], x["compute_seconds"]) for x in r["nodes"]
                      if x["ran"] > 0 and x["compute_seconds"] > 0.05)
    print("%s: wall %.1f s; compute (summed over threads): %s" % (n, r["wall_seconds"], parts))
m = {k: v["last"] for k, v in node(rs, "sim")["metrics"].items()}
print("river sim: %d emitted, %d lost; pipe sims: %s" % (m["particles_emitted"], m["particles_lost"],
      ", ".join("%s %d emitted" % (s, node(ps, s)["metrics"]["particles_emitted"]["last"]) for s in ["curved_sim", "straight_sim"])))
PY
