#!/usr/bin/env bash
# Process start of the program (issue 16: "≤ 50 ms as a whole process"), for one build or two side by
# side (interleaved, so both see the same machine state), with the shared libraries each start loads.
#
#   bench/run_start_bench.sh DIR [OLD_DIR]     # REPS=21 by default
#
# A DIR holds bin/spillway and lib/ of a Release build (cp -a build/bin build/lib DIR/, so that no
# rebuild changes them while they are timed). Timed, each as a whole process, wall clock:
#   --version                     the start alone (every family library loaded and registered)
#   validate graphs/river.yaml    start, the graph parsed, checked and resolved
#   run graphs/... --cache off    start plus a run of 1,000 trivial nodes (bench/graphs/chain_1000.yaml)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
reps=${REPS:-21}
dirs=("$(realpath "$1")")
[[ $# -ge 2 ]] && dirs+=("$(realpath "$2")")
echo "== $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ), $reps runs each, medians"

chain=$root/bench/graphs/chain_1000.yaml
figures=("--version" "validate $root/graphs/river.yaml")
[[ -f $chain ]] && figures+=("run $chain --cache off --quiet")

ms() {  # ms DIR ARGS...: one run's wall time in ms
  local dir=$1; shift
  local t0 t1
  t0=$(date +%s%N)
  LD_LIBRARY_PATH="$dir/lib" "$dir/bin/spillway" "$@" > /dev/null 2>&1 || true
  t1=$(date +%s%N)
  echo $(((t1 - t0) / 1000))
}
median() { sort -n | awk '{a[NR]=$1} END {printf "%.1f", a[int((NR+1)/2)]/1000}'; }

printf '%-40s' "figure"
for d in "${dirs[@]}"; do printf '%14s' "$(basename "$d")"; done
echo
for what in --version nodes; do  # nodes loads every family
  printf '%-40s' "shared libraries loaded ($what)"
  for d in "${dirs[@]}"; do
    printf '%14s' "$(LD_DEBUG=libs LD_LIBRARY_PATH="$d/lib" "$d/bin/spillway" $what 2>&1 >/dev/null | grep -c 'calling init')"
  done
  echo
done
for f in "${figures[@]}"; do
  read -r -a args <<< "$f"
  declare -A times=()
  for ((r = 0; r < reps; ++r)); do
    for i in "${!dirs[@]}"; do times[$i]+="$(ms "${dirs[$i]}" "${args[@]}") "; done
  done
  printf '%-40s' "${f/$root\//} (ms)"
  for i in "${!dirs[@]}"; do printf '%14s' "$(tr ' ' '\n' <<< "${times[$i]}" | grep . | median)"; done
  echo
  unset times
done
