#!/usr/bin/env bash
# The Cancellation figures of docs/performance.md: how long a run takes to stop after Ctrl-C, and
# how much it grows meanwhile, in an OpenVDB-heavy graph on a loaded machine.
#
# The graph: a 68,000-particle block (SPHSolver, duration 0, replayed) meshed by MarchingCubes on a
# 1 mm grid with a 3 cm kernel, one frame of about 30 s on two cores (splatting, filtering, the
# level set, then OpenVDB's volumeToMesh). The particles are cached first, so each timed run is
# the surface alone. An uninterrupted run is timed once; then each repetition sends SIGINT at
# a fraction of that time (OFFSETS, spread over the phases) while LOAD busy loops compete for the
# cores, and prints the seconds from the signal to the exit, the growth of peak RSS after the
# signal (peak at exit, from /usr/bin/time, minus VmHWM when signalled) and the load average.
# Then one run gets two SIGINTs 20 ms apart and the time from the second to the exit is printed.
#
#   bench/cancel_latency.sh                 # OFFSETS="0.1 0.3 0.5 0.7 0.9 0.97" LOAD=2
#   LOAD=0 OFFSETS="0.5" bench/cancel_latency.sh
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
bin=$(realpath "$build/bin/spillway")
offsets=${OFFSETS:-"0.1 0.3 0.5 0.7 0.9 0.97"}
load=${LOAD:-2}
work=$(mktemp -d /tmp/spillway-cancel.XXXXXX)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
cat > "$work/g.yaml" <<'EOF'
spillway: 1
frames: 0:0
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.4, 0.4, 0.4]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params: {domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.5, 0.5, 0.5], duration: 0, particle_radius: 0.005}
  replay:
    type: Replay
    inputs: {frames: sim.frames}
  surface:
    type: MarchingCubes
    inputs: {particles: replay.particles}
    params: {voxel_size: 0.001, kernel_radius: 0.03, particle_spacing: 0.01, memory_limit_mb: 100000}
  write:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/s.{frame:04d}.ply"}
outputs: [write]
EOF
cd "$work"
"$bin" run g.yaml --target replay --cache-dir cache --quiet >/dev/null

now() { date +%s.%N; }
field() { awk -v k="$1:" '$1 == k { print $2 }' "/proc/$2/status" 2>/dev/null || echo 0; }

# LOAD busy loops, each ending by itself after `seconds` even if this script is killed.
start_load() {
  for _ in $(seq 1 "$load"); do timeout "$1" bash -c 'while :; do :; done' & done
}

# Runs the surface in the background under /usr/bin/time (extra options: $@); sets `pid` (spillway's) and `timer`.
start_run() {
  rm -rf out "$work/time.txt"
  /usr/bin/time -f "%M" -o "$work/time.txt" "$bin" run g.yaml --cache-dir cache --cache read-only --quiet "$@" \
    >/dev/null 2>"$work/err.txt" &
  timer=$!
  pid=""
  while [ -z "$pid" ]; do pid=$(pgrep -P "$timer" || true); sleep 0.01; done
}

echo "machine: $(nproc) cores; load: $load busy loops during each run"
start_load 600
t0=$(now); start_run --report full.json; wait "$timer"; full=$(echo "$(now) - $t0" | bc)
kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true
printf "uninterrupted: %.1f s, peak RSS %d MiB; " "$full" $(( $(cat time.txt | tail -1) / 1024 ))
# The surface's phases: the splatting (checked per chunk), then volumeToMesh and the mesh's
# assembly (one unchecked stretch), from the node's metrics.
python3 -c '
import json
n = [n for n in json.load(open("full.json"))["nodes"] if n["name"] == "surface"][0]
m = {k: v["last"] for k, v in n["metrics"].items()}
print("splatting %.1f s, volumeToMesh and mesh assembly %.2f s (unchecked)" % (m["splat_seconds"], m["mesh_seconds"]))'

for f in $offsets; do
  start_load 600
  start_run
  sleep "$(echo "$full * $f" | bc)"
  hwm=$(field VmHWM "$pid"); rss=$(field VmRSS "$pid"); loadavg=$(cut -d' ' -f1 /proc/loadavg)
  t=$(now)
  if ! kill -INT "$pid" 2>/dev/null; then
    echo "SIGINT at $f: the run had already ended (it ran faster than the uninterrupted one)"
    wait "$timer" || true; kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true; continue
  fi
  set +e; wait "$timer"; code=$?; set -e
  stop=$(echo "$(now) - $t" | bc)
  peak=$(tail -1 time.txt)
  kill $(jobs -p) 2>/dev/null || true; wait 2>/dev/null || true
  printf "SIGINT at %4.0f%% (%5.1f s): stopped in %5.2f s, exit %s, RSS %4d MiB at the signal, peak grew %3d MiB, load %s\n" \
    "$(echo "$f * 100" | bc)" "$(echo "$full * $f" | bc)" "$stop" "$code" $(( rss / 1024 )) \
    $(( (peak > hwm ? peak - hwm : 0) / 1024 )) "$loadavg"
done

# The second signal 20 ms after the first, in the unchecked mesh phase (at 90%), so that the
# first has not ended the run yet.
start_load 600
start_run
sleep "$(echo "$full * 0.9" | bc)"
kill -INT "$pid"; sleep 0.02; t=$(now)
if kill -INT "$pid" 2>/dev/null; then
  set +e; wait "$timer"; code=$?; set -e
  printf "second SIGINT: exited in %.3f s, exit %s: %s\n" "$(echo "$(now) - $t" | bc)" "$code" "$(tail -1 err.txt)"
else
  echo "second SIGINT: the first had already ended the run"
fi
