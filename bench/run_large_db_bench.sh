#!/usr/bin/env bash
# Large databases: a synthetic database of 200 groups of 2,000 particles
# (bench/make_synthetic_db 200 2000 1); the approximate similarity methods on all of it, and
# the exact method on a subset, with error against run time and memory (docs/distributed.md,
# "Large databases").
#
# The exact matrix of 200 x 2000 is 19,900 assignment problems of 2000 x 2000: hours of
# CPU on this 2-core machine, too long to run here. So:
#   - approximate methods on the full database (representatives k = 64 and 256, sliced with
#     16 directions): wall clock, max RSS (/usr/bin/time -f %M), output size (the Writer's .h5)
#     and the Similarity node's own time (the report);
#   - the exact method on the first SUBSET groups (default 30: 435 pairs) with mpirun -n RANKS
#     (default 2) at --threads 1: the same particles (make_synthetic_db seeds each group from
#     SEED and its index, so the first 30 groups of the 200-group file are the 30-group file's);
#   - the error of each approximation on those pairs: its 200 x 200 D restricted to the first
#     SUBSET groups against the exact D of the subset (relative RMS over the pairs, the largest
#     relative error of one pair, and the share of groups whose most similar group is the
#     exact one's); each approximation is also run on the subset to check that its block is
#     the same (representatives and sliced are computed per group and per pair);
#   - the exact full-matrix time, extrapolated from the measured time per pair (printed with
#     its arithmetic), and the memory of the exact output (the correspondences).
#
# Usage: bench/run_large_db_bench.sh
# Environment: SPILLWAY_BUILD (default <repo>/build), SPILLWAY_BENCH_DIR (default
#   <build>/bench-large), DB_GROUPS (200), PARTICLES (2000), SEED (1), SUBSET (30), RANKS (2),
#   THREADS (threads of the approximate runs; default: all cores).
# Results: <work>/large.csv and <work>/summary.txt.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
build=${SPILLWAY_BUILD:-$root/build}
work=${SPILLWAY_BENCH_DIR:-$build/bench-large}
groups=${DB_GROUPS:-200}   # not GROUPS: bash sets that one
particles=${PARTICLES:-2000}
seed=${SEED:-1}
subset=${SUBSET:-30}
ranks=${RANKS:-2}
threads=${THREADS:-$(nproc)}
spillway=$build/bin/spillway
graph=$here/graphs/mpi_similarity.yaml
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mkdir -p "$work"
summary=$work/summary.txt
csv=$work/large.csv

full=$work/db_${groups}x${particles}.h5
sub=$work/db_${subset}x${particles}.h5
[[ -f $full ]] || "$build/bin/make_synthetic_db" "$groups" "$particles" "$seed" "$full"
[[ -f $sub ]] || "$build/bin/make_synthetic_db" "$subset" "$particles" "$seed" "$sub"

{
  echo "== $(date -u '+%Y-%m-%d %H:%M UTC'): $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //')"
  echo "== uptime: $(uptime)"
  echo "== database $full: $(stat -c %s "$full") bytes; subset $sub: $(stat -c %s "$sub") bytes"
} | tee -a "$summary"
# SKIP_EXACT=1 keeps the exact subset run of the last time (its row and D file), which takes minutes.
prev_exact=$(grep '^sub,exact' "$csv" 2>/dev/null | tail -1 || true)
echo "database,method,k,ranks,threads,wall_s,cpu_s,similarity_s,max_rss_kb,output_bytes,load1" >"$csv"

# approx DB NAME METHOD K: one run, fresh cache, one process.
approx() {
  local db=$1 name=$2 method=$3 k=$4 l t0 t1 rss
  rm -rf "$work/cache" "$work"/rss*
  l=$(cut -d' ' -f1 /proc/loadavg)
  echo "== $name $method k=$k: $(uptime)" | tee -a "$summary"
  t0=$(date +%s.%N)
  /usr/bin/time -f "%M %U %S" -o "$work/rss" "$spillway" run "$graph" --quiet --threads "$threads" --cache-dir "$work/cache" \
    --set "db.file=$db" --set "similarity.method=$method" --set "similarity.representatives=$k" \
    --set "similarity.directions=$k" --set "write.path=$work/D_${name}_${method}_$k.h5" --report "$work/report.json"
  t1=$(date +%s.%N)
  rss=$(tail -1 "$work/rss" | cut -d' ' -f1)
  echo "$name,$method,$k,1,$threads,$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }'),$(cpu_seconds),$(sim_seconds),$rss,$(stat -c %s "$work/D_${name}_${method}_$k.h5"),$l" |
    tee -a "$csv"
}
cpu_seconds() {  # user + sys of every rss* file (one per process)
  cat "$work"/rss* | awk '{ s += $2 + $3 } END { printf "%.2f", s }'
}
sim_seconds() {
  python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); print("%.3f" % [n for n in r["nodes"] if n["name"]=="similarity"][0]["metrics"]["seconds"]["max"])' "$work/report.json"
}

for spec in "representatives 64" "representatives 256" "sliced 16"; do
  set -- $spec
  approx "$full" full "$1" "$2"
  approx "$sub" sub "$1" "$2"
done

# The exact method on the subset, RANKS ranks at one thread each; max RSS per rank.
rm -rf "$work/cache"
l=$(cut -d' ' -f1 /proc/loadavg)
if [[ "${SKIP_EXACT:-0}" == 1 && -n "$prev_exact" && -f "$work/D_sub_exact_0.h5" ]]; then
  echo "== sub exact: kept from the last run (SKIP_EXACT=1)" | tee -a "$summary"
  echo "$prev_exact" >>"$csv"
else
echo "== sub exact, $ranks ranks: $(uptime)" | tee -a "$summary"
over=()
(( ranks > $(nproc) )) && over=(--oversubscribe)
t0=$(date +%s.%N)
rm -f "$work"/rss*
mpirun -n "$ranks" "${over[@]}" sh -c '/usr/bin/time -f "%M %U %S" -o "$0/rss_$OMPI_COMM_WORLD_RANK" "$@"' "$work" \
  "$spillway" run "$graph" --quiet --threads 1 --cache-dir "$work/cache" --set "db.file=$sub" \
  --set "similarity.method=exact" --set "write.path=$work/D_sub_exact_0.h5" --report "$work/report.json"
t1=$(date +%s.%N)
rss=$(cut -d' ' -f1 "$work"/rss_* | sort -n | tail -1)
echo "sub,exact,0,$ranks,1,$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }'),$(cpu_seconds),$(sim_seconds),$rss,$(stat -c %s "$work/D_sub_exact_0.h5"),$l" |
  tee -a "$csv"
rm -rf "$work/cache" "$work"/rss_*
fi

python3 - "$work" "$groups" "$particles" "$subset" "$(nproc)" <<'EOF' | tee -a "$summary"
import csv, math, os, re, subprocess, sys
work, G, N, S, cores = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])

def read_d(path):
    text = subprocess.run(["h5dump", "-d", "/D", "-m", "%.17g", "-y", "-w", "0", path],
                          capture_output=True, text=True, check=True).stdout
    body = text[text.index("DATA {") + 6:]
    body = body[:body.index("}")]
    vals = [float(v) for v in re.split(r"[,\s]+", body.strip()) if v]
    m = int(round(math.sqrt(len(vals))))
    assert m * m == len(vals)
    return [vals[i * m:(i + 1) * m] for i in range(m)]

def errors(a, e):
    m = len(e)
    se = ref = worst = 0.0
    same = 0
    for i in range(m):
        others = [j for j in range(m) if j != i]
        same += min(others, key=lambda j: a[i][j]) == min(others, key=lambda j: e[i][j])
        for j in range(i + 1, m):
            se += (a[i][j] - e[i][j]) ** 2
            ref += e[i][j] ** 2
            worst = max(worst, abs(a[i][j] - e[i][j]) / e[i][j])
    return math.sqrt(se / ref), worst, same / m

rows = list(csv.DictReader(open(os.path.join(work, "large.csv"))))
exact = read_d(os.path.join(work, "D_sub_exact_0.h5"))
ex = [r for r in rows if r["method"] == "exact"][-1]
pairs_sub, pairs_full = S * (S - 1) // 2, G * (G - 1) // 2
print(f"\n{'method':<22}{'database':<14}{'wall s':>8}{'CPU s':>8}{'Similarity s':>14}{'max RSS MB':>12}{'output MB':>11}"
      f"{'rel. RMS err':>14}{'max pair err':>14}{'same nearest':>14}")
for r in rows:
    label = f"{r['method']}" + (f" k={r['k']}" if r["method"] != "exact" else f" ({r['ranks']} ranks)")
    db = f"{G}x{N}" if r["database"] == "full" else f"{S}x{N}"
    err = ""
    if r["method"] != "exact":
        d = read_d(os.path.join(work, f"D_{r['database']}_{r['method']}_{r['k']}.h5"))
        block = [row[:S] for row in d[:S]]
        rms, worst, same = errors(block, exact)
        err = f"{100 * rms:>13.1f}%{100 * worst:>13.1f}%{100 * same:>13.0f}%"
        if r["database"] == "full":
            sd = read_d(os.path.join(work, f"D_sub_{r['method']}_{r['k']}.h5"))
            if sd != block:
                err += "  (the subset run's D differs from the full run's block!)"
    else:
        err = f"{0:>13.1f}%{0:>13.1f}%{100:>13.0f}%"
    print(f"{label:<22}{db:<14}{float(r['wall_s']):>8.2f}{float(r['cpu_s']):>8.1f}{float(r['similarity_s']):>14.2f}"
          f"{int(r['max_rss_kb']) / 1024:>12.1f}{int(r['output_bytes']) / 1e6:>11.2f}{err}")
ranks = int(ex["ranks"])
per_pair = float(ex["similarity_s"]) * ranks / pairs_sub   # wall of the node x ranks: includes waiting under load
per_pair_cpu = float(ex["cpu_s"]) / pairs_sub               # CPU of every rank, whole process: load-independent
print(f"\n(errors: each approximation's D on the first {S} groups against the exact D of those {S} groups, "
      f"{pairs_sub} pairs; the approximations' subset runs gave the same block)")
print(f"\nexact, measured: {pairs_sub} pairs of {N} x {N} in {float(ex['similarity_s']):.1f} s (Similarity) / "
      f"{float(ex['wall_s']):.1f} s (whole mpirun) on {ranks} ranks x 1 thread")
print(f"  per pair, from the node's wall clock: {float(ex['similarity_s']):.1f} s x {ranks} ranks / {pairs_sub} pairs = {per_pair:.3f} core-seconds")
print(f"  per pair, from CPU time: {float(ex['cpu_s']):.1f} CPU-s (user + sys, all ranks, whole processes) / {pairs_sub} pairs = {per_pair_cpu:.3f} core-seconds")
for name, pp in (("CPU time", per_pair_cpu), ("wall clock", per_pair)):
    print(f"exact, EXTRAPOLATED ({name}) to the full {G} x {N} matrix: {pairs_full} pairs x {pp:.3f} s = "
          f"{pairs_full * pp:.0f} core-seconds = {pairs_full * pp / 3600:.2f} core-hours; on {cores} cores: "
          f"{pairs_full * pp / cores / 60:.0f} min; on 100 nodes x 16 cores: {pairs_full * pp / 1600:.1f} s of matching")
match_bytes = pairs_full * N * 4
print(f"exact output memory: D {G}^2 x 8 B = {G * G * 8 / 1e3:.0f} kB; correspondences {pairs_full} pairs x {N} x int32 = "
      f"{match_bytes / 1e6:.1f} MB ({match_bytes / 2**20:.1f} MiB); offsets {(pairs_full + 1) * 8 / 1e3:.0f} kB; "
      f"the {S}-group subset's file: {int(ex['output_bytes']) / 1e6:.2f} MB")
EOF
