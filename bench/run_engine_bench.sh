#!/usr/bin/env bash
# Engine overhead and cache throughput: builds bench_engine (and the spillway
# runner) if needed, runs every benchmark, and prints the figures that
# docs/performance.md reports, checked against the aims.
#
# Usage: bench/run_engine_bench.sh [extra Google Benchmark flags...]
#   e.g. bench/run_engine_bench.sh --benchmark_filter='100MB'
# Environment:
#   SPILLWAY_BENCH_BUILD  build folder            (default: <repo>/build-bench)
#   REPS                  repetitions per benchmark; the median is reported (default: 5)
#   JOBS                  ninja -j                (default: 2)
#   CLI_RUNS              runs of each whole-process timing (default: 10)
#
# Results (not committed; they live in the build folder):
#   <build>/bench-results/engine.json   Google Benchmark JSON (every repetition's aggregates)
#   <build>/bench-results/engine.txt    the console table
#   <build>/bench-results/cli.json      whole-process `spillway run` timings (and noise-report.json,
#                                       the last 100 MB hit's --report)
#   <build>/bench-results/summary.txt   what this script prints at the end
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
build=${SPILLWAY_BENCH_BUILD:-$root/build-bench}
results=$build/bench-results
reps=${REPS:-5}

if [[ ! -f $build/build.ninja ]]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
ninja -C "$build" -j"${JOBS:-2}" bench_engine spillway
mkdir -p "$results"

echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), load average $(cut -d' ' -f1-3 /proc/loadavg)"

"$build/bin/bench_engine" \
  --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
  --benchmark_format=console \
  --benchmark_out="$results/engine.json" --benchmark_out_format=json \
  "$@" | tee "$results/engine.txt"

# Whole-process timings of the runner on the same generated graphs, then the summary.
python3 - "$results" "$build/bin/spillway" "${CLI_RUNS:-10}" <<'PY' | tee "$results/summary.txt"
import json, os, shutil, statistics, subprocess, sys, time

results, spillway, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
data = json.load(open(os.path.join(results, "engine.json")))
ctx = data["context"]
work, plugin = ctx["spillway.work_dir"], ctx["spillway.plugin"]

def median_of(cmd, prepare=None):
    times = []
    for _ in range(runs):
        if prepare:
            prepare()
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)

cli = {}
if os.path.exists(os.path.join(work, "chain.yaml")):
    base = [spillway, "--plugin", plugin]
    cli["spillway --version (process start only)"] = median_of([spillway, "--version"])
    for shape in ("chain", "tree"):
        graph = os.path.join(work, shape + ".yaml")
        cache = os.path.join(work, "cli-cache-" + shape)
        fresh = lambda: shutil.rmtree(cache, ignore_errors=True)
        cli[f"spillway run {shape}.yaml --cache off"] = median_of(base + ["run", graph, "--cache", "off", "-q"])
        cli[f"spillway run {shape}.yaml, cache auto, fresh folder"] = median_of(
            base + ["run", graph, "--cache-dir", cache, "-q"], prepare=fresh)
        cli[f"spillway run {shape}.yaml, cache auto, all cached"] = median_of(
            base + ["run", graph, "--cache-dir", cache, "-q"])
        fresh()
noise_cache = os.path.join(work, "cache-noise")
single = []  # the 100 MB hit, once per new process: (process seconds, run() seconds from --report)
if os.path.isdir(noise_cache):
    report = os.path.join(results, "noise-report.json")
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([spillway, "--plugin", plugin, "run", os.path.join(work, "noise.yaml"), "--cache-dir",
                        noise_cache, "-q", "--report", report], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        elapsed = time.perf_counter() - t0
        r = json.load(open(report))
        if r["nodes"][0]["disk_hits"] != 1:
            sys.exit("noise.yaml was not a disk hit: " + json.dumps(r["nodes"][0]))
        single.append((elapsed, r["wall_seconds"]))
    cli["spillway run noise.yaml, 100 MB cache hit"] = statistics.median(e for e, _ in single)
if cli:
    json.dump({"medians_s": cli, "noise_hit_runs_s": single}, open(os.path.join(results, "cli.json"), "w"), indent=2)

med = {}
for b in data["benchmarks"]:
    if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
        continue
    name = b["run_name"].replace("/real_time", "").replace("/iterations:5", "")
    med[name] = b

def ms(b):
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
    return b["real_time"] * scale

print()
print(f"== summary: medians of {data['benchmarks'][0].get('repetitions', 1)} repetitions, "
      f"{ctx['num_cpus']} CPUs, load average at start {', '.join(f'{x:.2f}' for x in ctx['load_avg'])}")
print(f"{'benchmark':44} {'time':>11} {'per node':>11} {'throughput':>12}")
for name, b in med.items():
    per = f"{b['per_node'] * 1e6:8.2f} us" if "per_node" in b else ""
    bps = f"{b['bytes_per_second'] / 1e9:7.2f} GB/s" if "bytes_per_second" in b else ""
    t = ms(b)
    tt = f"{t:8.2f} ms" if t >= 0.1 else f"{t * 1e3:8.2f} us"
    print(f"{name:44} {tt:>11} {per:>11} {bps:>12}")
if cli:
    print()
    print("whole process (median of %d runs)" % runs)
    for k, v in cli.items():
        print(f"  {k:54} {v * 1e3:8.1f} ms")
if single:
    runs_ms = sorted(w * 1e3 for _, w in single)
    print(f"  100 MB hit, run() as its report gives it, one per process: median {statistics.median(runs_ms):.1f} ms "
          f"({100 / statistics.median(runs_ms):.2f} GB/s), range {runs_ms[0]:.1f}-{runs_ms[-1]:.1f} ms")

print()
print("== aims")
def aim_ms(label, key, limit=50.0):
    if key in med:
        t = ms(med[key])
        print(f"  {label:58} {t:8.2f} ms  {'meets' if t < limit else 'MISSES'} < {limit:g} ms")
for shape in ("chain", "tree"):
    aim_ms(f"plan+run, {shape}, cache off (cold)", f"BM_Run_Cold_CacheOff/{shape}")
    aim_ms(f"plan+run, {shape}, cache auto into a fresh folder (cold)", f"BM_Run_Cold_CacheAuto/{shape}")
    aim_ms(f"  same, all but the output `cache: memory`", f"BM_Run_Cold_CacheAuto_MemoryPolicy/{shape}")
    aim_ms(f"plan+run, {shape}, all on disk (warm)", f"BM_Run_Warm_Disk/{shape}")
    aim_ms(f"  same, all but the output `cache: memory`", f"BM_Run_Warm_Disk_MemoryPolicy/{shape}")
    aim_ms(f"plan+run, {shape}, shared MemoryStore (warm)", f"BM_Run_Warm_Memory/{shape}")
    aim_ms(f"load+plan+run, {shape}, cache off", f"BM_LoadAndRun_CacheOff/{shape}")
key = "BM_CacheHit100MB_Run"
if key in med:
    g = med[key]["bytes_per_second"] / 1e9
    print(f"  {'cache hit of 100 MB, whole run() (page cache warm)':58} {g:8.2f} GB/s {'meets' if g >= 1 else 'MISSES'} >= 1 GB/s")
if single:
    g = 0.1 / statistics.median(w for _, w in single)
    print(f"  {'  same, once per new spillway process (median)':58} {g:8.2f} GB/s {'meets' if g >= 1 else 'MISSES'} >= 1 GB/s")
PY
