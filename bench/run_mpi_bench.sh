#!/usr/bin/env bash
# Distributed runs: how the wall clock of a whole `mpirun ... spillway run` scales with the
# number of ranks (docs/distributed.md has the tables and how to read them).
#
# (a) mesh: per-frame meshing of 200 endless frames of the river (bench/graphs/mpi_mesh.yaml:
#     GroupDB from graphs/out/river/database.h5 -> Similarity -> MarkovSequencer ->
#     FrameAssembly -> MarchingCubes -> Writer, `cache: {per_frame: memory}`), the static stages
#     from a warm cache (one untimed run first), so every timed run recomputes the 200 frames.
#     Configurations: one process without mpirun at --threads 1 and --threads 2 (the
#     baselines), then mpirun -n 1, 2, 4 at --threads 1 per rank (ranks are the only
#     parallelism). Each repetition runs every configuration once, in turn, so that load from
#     other work falls on all of them alike.
# (b) similarity: the exact Similarity matrix of a synthetic 100-group database (566 particles
#     a group, bench/make_synthetic_db) with mpirun -n 1, 2, 4 at --threads 1, a fresh
#     --cache-dir per run so that the matrix is computed; the outputs are compared with h5diff
#     (they must be identical to the one-rank run's).
#
# Usage: bench/run_mpi_bench.sh [mesh] [similarity]      (default: both)
# Environment:
#   SPILLWAY_BUILD      build folder with bin/spillway, bin/make_synthetic_db (default: <repo>/build)
#   SPILLWAY_BENCH_DIR  work folder (caches, databases, outputs, results; default: <build>/bench-mpi)
#   REPS                repetitions of (a) (default 3) ; SIM_REPS: of (b) (default 1)
#   RANKS               rank counts (default "1 2 4"); more ranks than cores get --oversubscribe
#   WAIT_QUIET=1        before each timed run, wait until no other process is runnable
#                       (at most WAIT_MAX seconds, default 300): for a shared machine
# Results: <work>/mesh.csv, <work>/similarity.csv (one line per run: wall seconds, CPU
# seconds, the 1-minute load average before it, the mean runnable processes during it) and
# <work>/summary.txt (medians, speedup, efficiency).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
build=${SPILLWAY_BUILD:-$root/build}
work=${SPILLWAY_BENCH_DIR:-$build/bench-mpi}
reps=${REPS:-3}
sim_reps=${SIM_REPS:-1}
ranks_list=${RANKS:-1 2 4}
spillway=$build/bin/spillway
cores=$(nproc)
parts=("$@")
[[ ${#parts[@]} -eq 0 ]] && parts=(mesh similarity)

export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1   # harmless when not root
mkdir -p "$work"
summary=$work/summary.txt

load1() { cut -d' ' -f1 /proc/loadavg; }
now() { date +%s.%N; }
mpirun_for() {  # mpirun_for N: the launcher line for N ranks
  local n=$1 extra=()
  ((n > cores)) && extra=(--oversubscribe)
  echo mpirun -n "$n" "${extra[@]}"
}
# wait_quiet: with WAIT_QUIET=1, wait (up to WAIT_MAX seconds, default 300) until no other
# process is runnable for 3 s (procs_running of /proc/stat, sampled every 0.5 s, is 1: the
# sampler itself), so that a timing is not one of other work's. Off by default.
wait_quiet() {
  [[ ${WAIT_QUIET:-0} == 1 ]] || return 0
  local t0=$SECONDS quiet=0 line
  while ((SECONDS - t0 < ${WAIT_MAX:-300})); do
    line=$(grep procs_running /proc/stat)
    if ((${line#procs_running } <= 1)); then ((++quiet >= 6)) && return 0; else quiet=0; fi
    sleep 0.5
  done
  echo "   (the machine did not become quiet within ${WAIT_MAX:-300} s)" >&2
}
# sample_runnable FILE: appends procs_running every 0.5 s until killed (the run's load).
sample_runnable() {
  while :; do grep procs_running /proc/stat | cut -d' ' -f2 >>"$1"; sleep 0.5; done
}
# timed LABEL CSV REP COMMAND...: runs COMMAND; appends to CSV the wall clock, the CPU time
# of the command and its children (user + sys, /usr/bin/time), the 1-minute load average
# before it and the mean number of runnable processes during it (ours included: a run of
# R ranks x T threads accounts for up to R x T of it; the rest is other work).
timed() {
  local label=$1 csv=$2 rep=$3
  shift 3
  wait_quiet
  local l sampler
  l=$(load1)
  : >"$work/runnable"
  sample_runnable "$work/runnable" &
  sampler=$!
  /usr/bin/time -f "%e %U %S" -o "$work/time" "$@" >"$work/last.log" 2>&1 ||
    { kill "$sampler"; cat "$work/last.log" >&2; echo "error: $label failed" >&2; exit 1; }
  kill "$sampler"
  wait "$sampler" 2>/dev/null || true
  echo "$label,$rep,$(awk '{ printf "%.3f,%.3f", $1, $2 + $3 }' "$work/time"),$l,$(awk '{ s += $1; n++ } END { printf "%.2f", n ? s / n : 0 }' "$work/runnable")" >>"$csv"
  tail -1 "$csv"
}

{
  echo "== $(date -u '+%Y-%m-%d %H:%M UTC'): $cores cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(free -g | awk '/Mem:/ {print $2}') GiB"
  echo "== uptime: $(uptime)"
  echo "== $(mpirun --version 2>&1 | head -1); spillway $("$spillway" --version | cut -d' ' -f2); libspillway_core.so md5 $(md5sum "$build/lib/libspillway_core.so" | cut -c1-12)"
} | tee -a "$summary"

for part in "${parts[@]}"; do
  case $part in
  mesh)
    db=$root/graphs/out/river/database.h5
    if [[ ! -f $db ]]; then
      echo "== building the river's database (graphs/river.yaml --target write_db, ~45 s)"
      "$spillway" run "$root/graphs/river.yaml" --target write_db --quiet
    fi
    graph=$here/graphs/mpi_mesh.yaml
    cache=$work/cache-mesh
    out=(--cache-dir "$cache" --set "write_surface.path=$work/mesh/surface.{frame:04d}.ply" --quiet)
    echo "== mesh: warm-up run (static stages into $cache)" | tee -a "$summary"
    "$spillway" run "$graph" "${out[@]}"
    csv=$work/mesh.csv
    echo "config,rep,wall_s,cpu_s,load1,runnable" >"$csv"
    for ((rep = 1; rep <= reps; ++rep)); do
      echo "== mesh rep $rep: $(uptime)" | tee -a "$summary"
      timed "process threads=1" "$csv" "$rep" "$spillway" run "$graph" "${out[@]}" --threads 1
      timed "process threads=2" "$csv" "$rep" "$spillway" run "$graph" "${out[@]}" --threads 2
      for n in $ranks_list; do
        # shellcheck disable=SC2046
        timed "mpirun -n $n threads=1" "$csv" "$rep" $(mpirun_for "$n") "$spillway" run "$graph" "${out[@]}" --threads 1 \
          --report "$work/mesh_r$n.json"
      done
    done
    ;;
  similarity)
    db=$work/db_100x566.h5
    [[ -f $db ]] || "$build/bin/make_synthetic_db" 100 566 1 "$db"
    graph=$here/graphs/mpi_similarity.yaml
    csv=$work/similarity.csv
    echo "config,rep,wall_s,cpu_s,load1,runnable" >"$csv"
    for ((rep = 1; rep <= sim_reps; ++rep)); do
      for n in $ranks_list; do
        echo "== similarity rep $rep, $n ranks: $(uptime)" | tee -a "$summary"
        rm -rf "$work/cache-sim"
        # shellcheck disable=SC2046
        timed "mpirun -n $n threads=1" "$csv" "$rep" $(mpirun_for "$n") "$spillway" run "$graph" --quiet --threads 1 \
          --cache-dir "$work/cache-sim" --set "db.file=$db" --set "write.path=$work/similarity_r$n.h5" \
          --report "$work/similarity_r$n.json"
      done
      first=$(echo "$ranks_list" | awk '{print $1}')
      for n in $ranks_list; do
        if h5diff "$work/similarity_r$first.h5" "$work/similarity_r$n.h5" >/dev/null; then
          echo "   similarity with $n ranks: identical to $first rank(s) (h5diff)" | tee -a "$summary"
        else
          echo "   similarity with $n ranks: DIFFERS from $first rank(s) (h5diff)" | tee -a "$summary"
        fi
      done
    done
    rm -rf "$work/cache-sim"
    ;;
  *) echo "unknown part '$part' (mesh, similarity)" >&2; exit 2 ;;
  esac
done

# Medians, speedup against the one-process --threads 1 run (or mpirun -n 1 for (b)), and
# efficiency = speedup / cores used (ranks x threads), capped cores shown for oversubscription.
python3 - "$work" "$cores" <<'EOF' | tee -a "$summary"
import csv, os, statistics, sys
work, cores = sys.argv[1], int(sys.argv[2])
for name, base in (("mesh", "process threads=1"), ("similarity", "mpirun -n 1 threads=1")):
    path = os.path.join(work, name + ".csv")
    if not os.path.exists(path):
        continue
    rows = list(csv.DictReader(open(path)))
    configs = list(dict.fromkeys(r["config"] for r in rows))
    med = {c: statistics.median(float(r["wall_s"]) for r in rows if r["config"] == c) for c in configs}
    print(f"\n{name}: median wall clock of the whole command over {max(int(r['rep']) for r in rows)} rep(s)")
    print(f"{'configuration':<26}{'wall s':>9}{'min..max':>16}{'CPU s':>8}{'load1 before':>18}{'runnable':>16}{'speedup':>9}{'eff.':>7}")
    for c in configs:
        w = [float(r["wall_s"]) for r in rows if r["config"] == c]
        loads = [r["load1"] for r in rows if r["config"] == c]
        runnable = [r["runnable"] for r in rows if r["config"] == c]
        cpu = statistics.median(float(r["cpu_s"]) for r in rows if r["config"] == c)
        n = int(c.split("-n ")[1].split()[0]) if "-n " in c else 1
        t = int(c.split("threads=")[1])
        used = n * t
        s = med[base] / med[c] if base in med else float("nan")
        over = " (oversubscribed)" if used > cores else ""
        print(f"{c:<26}{med[c]:>9.2f}{min(w):>8.2f}..{max(w):<7.2f}{cpu:>8.1f}{'/'.join(loads):>18}{'/'.join(runnable):>16}{s:>8.2f}x{s / used:>7.2f}{over}")
EOF
