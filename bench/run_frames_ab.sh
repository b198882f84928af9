#!/usr/bin/env bash
# 1,000 endless river frames, particles only (issue 16: "FrameAssembly at memory bandwidth"), for two builds
# side by side, run for run (interleaved, so both see the same machine state; the machine is shared: read
# the load beside each row):
#
#   bench/run_frames_ab.sh NEW_DIR OLD_DIR      # REPS=5, FIRST=5000 (frames FIRST..FIRST+999) by default
#
# A DIR holds bin/spillway and lib/ of a Release build (cp -a build/bin build/lib DIR/). The river's cache
# must hold its database and sequence (`spillway plan graphs/river.yaml --target endless --frames F:F`
# shows "cache hit" for db); the runs are --cache read-only, nothing is written. Prints a row per run
# (whole process, CPU = user + sys, FrameAssembly's compute summed over the frames from the run report,
# peak RSS, minor page faults, the load average before it), then per DIR the medians, and NEW / OLD.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
reps=${REPS:-5}
first=${FIRST:-5000}
graph=${GRAPH:-$root/graphs/river.yaml}
[[ $# -eq 2 ]] || { echo "usage: $0 NEW_DIR OLD_DIR" >&2; exit 2; }
dirs=("$(realpath "$1")" "$(realpath "$2")")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "== $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ), $reps runs each, frames $first..$((first + 999))"
for ((i = 0; i < reps; ++i)); do
  for k in 0 1; do
    d=${dirs[$k]}
    load=$(cut -d' ' -f1 /proc/loadavg)
    /usr/bin/time -o "$work/time" -f "%e %U %S %M %R" "$d/bin/spillway" run "$graph" --target endless \
      --frames "$first:$((first + 999))" --cache read-only --quiet --report "$work/report.json"
    python3 - "$work/report.json" "$work/time" "$load" "$d" <<'PY' | tee -a "$work/rows$k"
import json, sys
r = json.load(open(sys.argv[1]))
wall, user, sys_, rss_kb, faults = open(sys.argv[2]).read().split()
compute = sum(n["compute_seconds"] for n in r["nodes"] if n["type"] == "FrameAssembly")
print(f"{wall} {float(user) + float(sys_):.2f} {compute:.3f} {float(rss_kb) / 1024:.1f} {faults} {sys.argv[3]} {sys.argv[4]}")
PY
  done
done
python3 - "$work/rows0" "$work/rows1" <<'PY'
import statistics, sys
names = ["process s", "CPU s", "FrameAssembly compute s", "peak MB", "page faults"]
medians = []
for path in sys.argv[1:]:
    rows = [l.split() for l in open(path)]
    cols = list(zip(*[[float(x) for x in r[:5]] for r in rows]))
    medians.append([statistics.median(c) for c in cols])
    print(rows[0][6] + ": " + ", ".join(f"{n} {m:g}" for n, m in zip(names, medians[-1])))
print("NEW / OLD (medians): " + ", ".join(f"{n} {a / b:.2f}" for n, a, b in zip(names, *medians) if b > 0))
PY
echo "== load $(cut -d' ' -f1-3 /proc/loadavg) at the end"
