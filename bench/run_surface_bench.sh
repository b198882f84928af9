#!/usr/bin/env bash
# The Surfaces figure of docs/performance.md (issue 16): MarchingCubes' mesh_particles against
# the frozen plain baseline (bench/plain_surface.cpp: a TBB poly6 splat + OpenVDB volumeToMesh)
# on jittered-lattice slabs of 20k, 200k and 1M particles, h = 4r, voxel = r, in one run.
#
# First the surfaces are compared (bench_surface check: the farthest vertex of either mesh from
# the other's, in voxels, and the enclosed volumes). Then, per size, REPS pairs of processes,
# ours and the baseline's back to back, the order alternating, each timing its first call
# (OpenVDB's start, the thread pool's and the first touch of its memory included) and the
# median of REPEATS later calls. Printed: the medians over the pairs, and the median of the
# pairs' ratios (ours / baseline), for the first call and for the later ones; the load average
# before and after. The machine is shared: read the ratios, not the times.
#
#   bench/run_surface_bench.sh                 # REPS=5 REPEATS=5 THREADS=2 SIZES="20000 200000 1000000"
#   REPS=3 SIZES=200000 bench/run_surface_bench.sh
#   SIMPLE=1 bench/run_surface_bench.sh      # also MarchingCubes' simple path (the code before issue 16)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
reps=${REPS:-5}
repeats=${REPEATS:-5}
threads=${THREADS:-2}
sizes=${SIZES:-"20000 200000 1000000"}
[ -n "${NO_BUILD:-}" ] || cmake --build "$build" --target bench_surface >/dev/null
bin="$build/bin/bench_surface"
out=$(mktemp /tmp/spillway-surface-bench.XXXXXX)
trap 'rm -f "$out"' EXIT

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) cores), $threads threads"
for n in $sizes; do "$bin" check "$n"; done
for n in $sizes; do
  for r in $(seq 1 "$reps"); do
    if (( r % 2 )); then order="spillway plain"; else order="plain spillway"; fi
    [ -z "${SIMPLE:-}" ] || order="$order simple"
    for m in $order; do echo "$r $("$bin" "$m" "$n" "$threads" "$repeats")"; done
  done
done > "$out"
echo "load average after:  $(cut -d' ' -f1-3 /proc/loadavg)"

python3 - "$out" <<'PY'
import statistics, sys
from collections import defaultdict
runs = defaultdict(dict)  # (n, rep) -> mode -> (first, later, phases)
for line in open(sys.argv[1]):
    f = line.split()
    rep, mode, n, first, later = f[0], f[1], int(f[2]), float(f[3]), float(f[4])
    runs[(n, rep)][mode] = (first, later, f[8:], int(f[6]), int(f[7]))
med = statistics.median
print("%9s  %22s  %22s  %16s  %16s  %s" % ("particles", "ours first / later ms", "plain first / later ms",
                                           "ratio first", "ratio later", "ours' phases, first call: splat + mesh ms"))
for n in sorted({k[0] for k in runs}):
    pairs = [v for k, v in runs.items() if k[0] == n and "spillway" in v and "plain" in v]
    ours_f = [p["spillway"][0] for p in pairs]; ours_l = [p["spillway"][1] for p in pairs]
    base_f = [p["plain"][0] for p in pairs]; base_l = [p["plain"][1] for p in pairs]
    rf = [p["spillway"][0] / p["plain"][0] for p in pairs]
    rl = [p["spillway"][1] / p["plain"][1] for p in pairs]
    ph = [p["spillway"][2] for p in pairs]
    print("%9d  %10.1f / %9.1f  %10.1f / %9.1f  %5.2f (%.2f-%.2f)  %5.2f (%.2f-%.2f)  %s + %s" % (
        n, med(ours_f), med(ours_l), med(base_f), med(base_l), med(rf), min(rf), max(rf), med(rl), min(rl), max(rl),
        med(float(p[0]) for p in ph), med(float(p[1]) for p in ph)))
    for mode in ("spillway", "plain", "simple"):
        got = [p[mode] for p in pairs if mode in p]
        if got:
            print("%9s  %-8s page faults: first call %d, a later one %d" % ("", mode, med(g[3] for g in got),
                                                                           med(g[4] for g in got)))
    simple = [p for p in pairs if "simple" in p]
    if simple:
        print("%9s  simple path (the code before issue 16) / plain: first %.2f, later %.2f; ours / simple: first %.2f, "
              "later %.2f" % ("", med(p["simple"][0] / p["plain"][0] for p in simple),
                              med(p["simple"][1] / p["plain"][1] for p in simple),
                              med(p["spillway"][0] / p["simple"][0] for p in simple),
                              med(p["spillway"][1] / p["simple"][1] for p in simple)))
PY
