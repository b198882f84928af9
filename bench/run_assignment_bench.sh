#!/usr/bin/env bash
# Our exact linear-assignment solver (nodes/database/assignment.hpp) against SciPy's
# linear_sum_assignment, in the same run, on the same matrix files: squared distances
# between random clouds in a unit cube (n = 566 ... 5000) and lattice-like clouds
# (566 ... 5000; see bench/bench_assignment.cpp), ours with the default method and the dense one.
# The matrices are generated once with fixed
# seeds and written to files; both sides read the same files and time the solve only.
# Ours: Google Benchmark, median of REPS repetitions. SciPy: time.perf_counter around
# linear_sum_assignment, median of REPS (tests/scipy_assignment.py). Run it on an
# otherwise idle machine: the figures are wall-clock.
#
# Usage: bench/run_assignment_bench.sh [extra Google Benchmark flags...]
# Environment:
#   SPILLWAY_BENCH_BUILD  build folder         (default: <repo>/build-bench)
#   REPS                  repetitions per side (default: 5)
#   JOBS                  ninja -j             (default: 2)
# Results: <build>/bench-results/assignment/ (the matrices, assignment.json, summary.txt).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
build=${SPILLWAY_BENCH_BUILD:-$root/build-bench}
results=$build/bench-results/assignment
reps=${REPS:-5}
python=/usr/bin/python3

if ! "$python" -c 'import scipy.optimize' 2>/dev/null; then
  echo "error: $python with SciPy is needed: run tools/setup.sh (it installs python3-scipy)" >&2
  exit 1
fi
if [[ ! -f $build/build.ninja ]]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
ninja -C "$build" -j"${JOBS:-2}" bench_assignment
mkdir -p "$results"

echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== SciPy $("$python" -c 'import scipy; print(scipy.__version__)'), NumPy $("$python" -c 'import numpy; print(numpy.__version__)')"

"$build/bin/bench_assignment" --generate="$results" >/dev/null
"$build/bin/bench_assignment" --matrices="$results" \
  --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
  --benchmark_out="$results/assignment.json" --benchmark_out_format=json "$@"

for f in "$results"/*.bin; do
  "$python" "$root/tests/scipy_assignment.py" "$f" "${f%.bin}.scipy" --repeat "$reps"
done

"$python" - "$results" <<'PY' | tee "$results/summary.txt"
import json, os, struct, sys

results = sys.argv[1]
data = json.load(open(os.path.join(results, "assignment.json")))
ours, dense = {}, {}
for b in data["benchmarks"]:
    if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
        continue  # with REPS > 1 the median; with REPS = 1 the single run
    kind, name = b["run_name"].split("/")[:2]
    scale = {"ms": 1.0, "us": 1e-3, "ns": 1e-6, "s": 1e3}[b["time_unit"]]
    (dense if kind == "BM_AssignmentDense" else ours)[name] = b["real_time"] * scale
order = ["random_566", "random_1000", "random_1500", "random_2000", "random_3000", "random_5000",
         "lattice_566", "lattice_1000", "lattice_2000", "lattice_5000"]
print()
print("%-14s %6s %11s %11s %11s %8s %8s  %s" % ("case", "n", "ours (ms)", "dense (ms)", "SciPy (ms)", "speedup",
      "ratio", "same cost"))
all_faster = True
ratios = []
for name in order:
    if name not in ours:
        continue
    raw = open(os.path.join(results, name + ".scipy"), "rb").read(32)
    n, scipy_cost, scipy_s = struct.unpack("<Qdd", raw[8:32])
    our_cost = float(open(os.path.join(results, name + ".ours")).read())
    same = abs(our_cost - scipy_cost) <= 1e-9 * abs(scipy_cost)
    speedup = scipy_s * 1e3 / ours[name]
    all_faster &= speedup > 1.0
    ratios.append(1.0 / speedup)
    print("%-14s %6d %11.2f %11.2f %11.2f %7.1fx %8.3f  %s" % (name, n, ours[name], dense.get(name, float("nan")),
          scipy_s * 1e3, speedup, 1.0 / speedup, "yes" if same else
          "NO (ours %.17g, SciPy %.17g)" % (our_cost, scipy_cost)))
import math
print("\nfaster than SciPy at every size: %s" % ("yes" if all_faster else "NO"))
if ratios:
    print("ours / SciPy, geometric mean over the cases: %.3f (aim <= 0.2)" % math.exp(sum(map(math.log, ratios)) / len(ratios)))
PY
