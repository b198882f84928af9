#!/usr/bin/env bash
# The SPH figures of docs/performance.md: solver cost per particle-step (dam break,
# DFSPH and WCSPH, ~20k and ~100k particles) and the river scene end to end
# (graphs/river.yaml: 200 frames at 30 fps, cache off, PLY frames written).
# Run on an otherwise idle machine: the figures are wall-clock. SPlisHSPlasH's own dam-break
# scene, against its stored figures: bench/run_splishsplash_scene.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
cmake --build "$build" --target bench_sph spillway >/dev/null
"$build/bin/bench_sph" --benchmark_filter=Solver --benchmark_repetitions=${REPS:-3} \
  --benchmark_report_aggregates_only=true
for i in $(seq 1 "${RIVER_REPS:-1}"); do
  /usr/bin/time -f "river run $i: %e s wall, %M KiB max RSS" \
    "$build/bin/spillway" run graphs/river.yaml --cache off --report /tmp/spillway-river-report.json >/dev/null
  python3 - <<'PY'
import json
r = json.load(open("/tmp/spillway-river-report.json"))
for n in r["nodes"]:
    if n["name"] == "sim":
        m = {k: v["last"] for k, v in n["metrics"].items()}
        print("river sim: %.1f s simulating, %d steps, %.2f us/particle-step, %d emitted, %d alive at the end, "
              "%d removed, %d lost" % (m["simulation_seconds"], m["steps"], m["us_per_particle_step"],
                                       m["particles_emitted"], m["particles_alive"], m["particles_removed"],
                                       m["particles_lost"]))
PY
done
