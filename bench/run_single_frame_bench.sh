#!/usr/bin/env bash
# One far endless frame of the river as a whole process (issue 16: "frame 10^6 alone in <= 50 ms as a
# whole process"), for one build or two side by side (interleaved, so both see the same machine state):
#
#   bench/run_single_frame_bench.sh DIR [OLD_DIR]     # REPS=10, FRAME=1000000 by default
#
# A DIR holds bin/spillway and lib/ of a Release build (cp -a build/bin build/lib DIR/). The river's
# cache must hold its database and sequence (`spillway plan graphs/river.yaml --target endless
# --frames F:F` shows "cache hit" for db); the runs are --cache read-only, so they change nothing in
# it, and a database entry that no `auto` run or `spillway cache verify` has stamped is read whole by
# each of them (docs/formats.md, "Verification stamps"). Prints, per DIR, the medians (and the best)
# of: the whole process, the run report's wall_seconds, the db node's load, FrameAssembly, peak RSS.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
reps=${REPS:-10}
frame=${FRAME:-1000000}
graph=${GRAPH:-$root/graphs/river.yaml}
dirs=("$(realpath "$1")")
[[ $# -ge 2 ]] && dirs+=("$(realpath "$2")")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "== $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ), $reps runs each, frame $frame"
for ((i = 0; i < reps; ++i)); do
  for k in "${!dirs[@]}"; do
    d=${dirs[$k]}
    /usr/bin/time -o "$work/time" -f "%e %M" "$d/bin/spillway" run "$graph" --target endless \
      --frames "$frame:$frame" --cache read-only --report "$work/report.json" --quiet
    python3 - "$work/report.json" "$work/time" >> "$work/rows$k" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
t = open(sys.argv[2]).read().split()
n = {x["name"]: x for x in r["nodes"]}
print(t[0], r["wall_seconds"], n["db"]["wall_seconds"], n["endless"]["wall_seconds"], float(t[1]) / 1024)
PY
  done
done
for k in "${!dirs[@]}"; do
  python3 - "$work/rows$k" "${dirs[$k]}" <<'PY'
import statistics, sys
rows = [list(map(float, l.split())) for l in open(sys.argv[1])]
cols = list(zip(*rows))
names = ["process s", "run s", "db s", "FrameAssembly s", "peak MB"]
print(sys.argv[2] + ": " + ", ".join(f"{n} {statistics.median(c):.3f} ({min(c):.3f})" for n, c in zip(names, cols)))
PY
done
echo "== load $(cut -d' ' -f1-3 /proc/loadavg) at the end"
