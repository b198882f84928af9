#!/usr/bin/env bash
# SPlisHSPlasH's dam-break scene (bench/graphs/splishsplash_dam_break.yaml) at both of
# its sizes, 6,859 particles (r = 0.025 m) and 54,872 (r = 0.0125 m), 2 s simulated
# each, and the SPHSolver's cost per particle-step against SPlisHSPlasH 2.16's, which
# is not packaged: its figures are stored references measured on this machine kind
# (2 threads, issue 16): 1.38 / 1.48 us per particle-step. Prints, per size, the
# particles, steps, us per particle-step (the steps' wall time, i.e. the sum of the
# solver's phases, over the sum over steps of the particles), wall seconds per
# simulated second, the actual mean compression after the step (density_error_mean)
# and the worst particle's (density_error_particle_max), and where the time went.
#
#   bench/run_splishsplash_scene.sh               # both sizes (the fine one takes minutes)
#   bench/run_splishsplash_scene.sh --coarse-only    # 6,859 particles only (--fine-only: the other)
#   SPILLWAY=/tmp/old/bin/spillway bench/run_splishsplash_scene.sh   # another build
# Extra arguments after the flags go to `spillway run` (e.g. --set sim.density_tolerance=0.1).
set -euo pipefail
cd "$(dirname "$0")/.."
spillway=${SPILLWAY:-build/bin/spillway}
sizes="0.025 0.0125"
case "${1:-}" in
  --coarse-only) sizes="0.025"; shift ;;
  --fine-only) sizes="0.0125"; shift ;;
esac
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for r in $sizes; do
  load=$(cut -d' ' -f1-3 /proc/loadavg)
  "$spillway" run bench/graphs/splishsplash_dam_break.yaml --cache off --set "sim.particle_radius=$r" \
    --report "$work/report.json" "$@" >/dev/null
  python3 - "$work/report.json" "$r" "$load" <<'PY'
import json, sys
report, radius, load = sys.argv[1], float(sys.argv[2]), sys.argv[3]
sim = next(n for n in json.load(open(report))["nodes"] if n["name"] == "sim")
m = {k: v["last"] for k, v in sim["metrics"].items()}
phases = ["seconds_neighbors", "seconds_density", "seconds_forces", "seconds_pressure_solve",
          "seconds_divergence_solve", "seconds_other"]
steps_wall = sum(m[p] for p in phases)
# No particle leaves this tank: every step has them all.
particle_steps = m["steps"] * m["particles_alive"]
us = 1e6 * steps_wall / particle_steps
reference = 1.38 if radius > 0.02 else 1.48   # SPlisHSPlasH 2.16, 2 threads (stored, issue 16)
print(f"r = {radius} m: {int(m['particles_alive'])} particles, {int(m['steps'])} steps, "
      f"{us:.3f} us per particle-step ({us / reference:.2f}x SPlisHSPlasH's {reference} us), "
      f"{steps_wall / 2.0:.2f} s wall per simulated second, load {load}")
print(f"  actual compression after the step: mean {100 * m['density_error_mean']:.4f}%, "
      f"worst step's mean {100 * m['density_error_max']:.4f}%, worst particle {100 * m['density_error_particle_max']:.3f}%; "
      f"density iterations {m['density_iterations_mean']:.2f} (max {int(m['density_iterations_max'])}), "
      f"divergence {m['divergence_iterations_mean']:.2f}; dt mean {1e3 * m['dt_mean']:.3f} ms")
print("  profile: " + ", ".join(f"{p[8:]} {m[p]:.2f} s ({100 * m[p] / steps_wall:.0f}%)" for p in phases))
PY
done
