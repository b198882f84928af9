#!/usr/bin/env bash
# Issue 16's "rerun of the unchanged river": the same `spillway run` twice on a copy of
# graphs/river.yaml in a temporary folder (its outputs and its cache there too, so the shipped
# outputs and cache are not touched): first into an empty cache (cold: everything computed and
# written), then again with nothing changed (every needed node a cache hit, the rest elided).
# Both are whole processes timed by /usr/bin/time -v; printed: the two wall times, peak memory,
# their ratio and the aim (the rerun <= 2% of the cold run), and the load average before and after.
#
# Usage: bench/run_rerun_bench.sh [extra `spillway run` options...]
#   bench/run_rerun_bench.sh                                   # the river as shipped (minutes)
#   bench/run_rerun_bench.sh --set sim.duration=3 --frames 0:29 # a shorter one
# Environment: SPILLWAY_BIN (default build/bin/spillway), SPILLWAY_PLUGIN_PATH (default build/plugins).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${SPILLWAY_BIN:-$root/build/bin/spillway}
export SPILLWAY_PLUGIN_PATH=${SPILLWAY_PLUGIN_PATH:-$root/build/plugins}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$root/graphs/river.yaml" "$work/river.yaml"

# Runs the river once; prints "seconds peak_MB".
measure() {
  /usr/bin/time -v "$bin" run "$work/river.yaml" --cache-dir "$work/cache" --quiet "$@" \
    >"$work/stdout" 2>"$work/time" || { cat "$work/stdout" "$work/time" >&2; exit 1; }
  awk -F': ' '/Elapsed \(wall clock\)/ { n = split($2, t, ":"); s = 0; for (i = 1; i <= n; ++i) s = s * 60 + t[i] }
              /Maximum resident set size/ { kb = $2 }
              END { printf "%.3f %.1f\n", s, kb / 1024 }' "$work/time"
}

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)   ($(nproc) cores; $bin $*)"
read -r cold cold_mb < <(measure "$@")
read -r warm warm_mb < <(measure "$@")
echo "load average after:  $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$cold" "$cold_mb" "$warm" "$warm_mb" <<'PY'
import sys
cold, cold_mb, warm, warm_mb = map(float, sys.argv[1:])
ratio = warm / cold
print("cold run  %9.2f s  %8.1f MB peak" % (cold, cold_mb))
print("rerun     %9.2f s  %8.1f MB peak" % (warm, warm_mb))
print("rerun / cold: %.4f (1/%.0f); aim <= 0.02: %s" % (ratio, 1 / ratio, "met" if ratio <= 0.02 else "MISSED"))
PY
