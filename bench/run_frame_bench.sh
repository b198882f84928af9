#!/usr/bin/env bash
# Per-frame engine figures (issues 15 and 16), each against its aim, with peak memory from
# /usr/bin/time -v and the load average (the machine is shared: note it beside any figure):
#   1. `spillway plan --frames 0:999999999`: a graph of test nodes with ten frames cached, and
#      graphs/river.yaml (aim: under 1 s and 100 MB);
#   2. 1,000 endless river frames, particles only (`--target endless`), from the cached database,
#      nothing written (`--cache read-only`), under the default 2 GiB memory budget and under
#      `--memory-budget 64M` (aim: no slower with more memory; FrameAssembly's compute <= 0.2 s,
#      the whole process <= 0.5 s).
# Part 2 needs the river's database in its cache (run `spillway run graphs/river.yaml` once,
# about 5 minutes); it is skipped with a message otherwise.
#
# Usage: bench/run_frame_bench.sh [FIRST_FRAME]   (default 1000: frames 1000..1999)
# Environment: SPILLWAY_BIN (default build/bin/spillway), SPILLWAY_PLUGIN_PATH (default build/plugins).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${SPILLWAY_BIN:-$root/build/bin/spillway}
export SPILLWAY_PLUGIN_PATH=${SPILLWAY_PLUGIN_PATH:-$root/build/plugins}
first=${1:-1000}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Runs a command under /usr/bin/time -v; prints "seconds peak_MB".
measure() {
  /usr/bin/time -v "$@" >"$work/stdout" 2>"$work/time" || { cat "$work/stdout" "$work/time" >&2; exit 1; }
  awk -F': ' '/Elapsed \(wall clock\)/ { n = split($2, t, ":"); s = 0; for (i = 1; i <= n; ++i) s = s * 60 + t[i] }
              /Maximum resident set size/ { kb = $2 }
              END { printf "%.3f %.1f\n", s, kb / 1024 }' "$work/time"
}
# FrameAssembly's compute seconds (summed over its items) from a report.
compute_of() {
  python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); print("%.3f" % sum(n["compute_seconds"] for n in r["nodes"] if n["type"] == "FrameAssembly"))' "$1"
}

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)   ($(nproc) cores; $bin)"
echo
echo "== plan --frames 0:999999999 (aim: < 1 s, < 100 MB) =="
cat >"$work/graph.yaml" <<'EOF'
spillway: 1
nodes:
  base: {type: test.Constant, params: {value: 1.5}}
  clock: {type: test.Ramp, params: {step: 0.5}}
  shifted: {type: test.Add, inputs: {a: clock.out, b: base.out}}
  row: {type: test.ToTable, inputs: {in: shifted.out}}
  write_rows: {type: Writer, inputs: {value: row.out}, params: {path: "out/row.{frame:04d}.csv"}}
outputs: [write_rows]
EOF
"$bin" run "$work/graph.yaml" --frames 0:9 --quiet
read -r s mb < <(measure "$bin" plan "$work/graph.yaml" --frames 0:999999999)
printf "%-44s %8.3f s %8.1f MB   %.2f x the time aim\n" "test nodes, 10 frames cached" "$s" "$mb" "$(echo "$s / 1" | bc -l)"
if [ -d "$root/graphs/.spillway/cache" ]; then
  read -r s mb < <(measure "$bin" plan "$root/graphs/river.yaml" --frames 0:999999999)
  entries=$(find "$root/graphs/.spillway/cache" -mindepth 2 -maxdepth 2 -type d | wc -l)
  printf "%-44s %8.3f s %8.1f MB   %.2f x the time aim\n" "graphs/river.yaml ($entries cache entries)" "$s" "$mb" "$(echo "$s / 1" | bc -l)"
fi
echo
echo "== 1,000 endless river frames, particles only, frames $first..$((first + 999)), nothing written =="
if ! "$bin" plan "$root/graphs/river.yaml" --target endless --frames "$first:$first" --cache read-only | grep -qE '^db +GroupDB +static +cache hit'; then
  echo "skipped: the river's database is not in graphs/.spillway/cache (run 'spillway run graphs/river.yaml' once)"
  exit 0
fi
for budget in "" "--memory-budget 64M"; do
  # shellcheck disable=SC2086  # the budget is two words or none
  read -r s mb < <(measure "$bin" run "$root/graphs/river.yaml" --target endless --frames "$first:$((first + 999))" \
                     --cache read-only --quiet --report "$work/report.json" $budget)
  c=$(compute_of "$work/report.json")
  printf "%-22s process %7.3f s (%5.1f x 0.5 s)  FrameAssembly compute %7.3f s (%5.1f x 0.2 s)  peak %7.1f MB\n" \
    "${budget:-default budget}" "$s" "$(echo "$s / 0.5" | bc -l)" "$c" "$(echo "$c / 0.2" | bc -l)" "$mb"
done
read -r s mb < <(measure "$bin" run "$root/graphs/river.yaml" --target endless --frames "$first:$first" --cache read-only --quiet)
printf "%-22s process %7.3f s (process start and the database load: what 1,000 frames add to it is the frames' cost)\n" \
  "one frame" "$s"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
