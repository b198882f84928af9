#!/usr/bin/env bash
# Times two builds of Spillway side by side, interleaved in one run, on the same machine state:
# an old one (e.g. the commit before a redesign) and a new one. For each figure both run in turn,
# old first, then new, REPS times; the medians are printed side by side.
#
#   bench/compare_programs.sh OLD_DIR NEW_DIR [OUT_DIR]
#
# Each DIR holds bin/ (spillway, bench_engine, bench_blend) and lib/ (the libspillway_*.so) of a
# Release build, and plugins/libspillway_testnodes.so built against it. Copy them out of the build
# folders first (cp -a build/bin build/lib build/plugins DIR/), so that no rebuild changes them
# while they are timed. What is timed:
#   - process start: `spillway --version`, and `spillway nodes` (loads every family);
#   - the engine: bench_engine's load, plan, run and cache-hit benchmarks (1,000-node graphs);
#   - blending: bench_blend (566 x 566 particles);
#   - the main job: graphs/river.yaml whole, into a fresh cache, with outputs compared byte for byte.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
old=$(realpath "$1"); new=$(realpath "$2")
out=${3:-$(mktemp -d)}
reps=${REPS:-3}
mkdir -p "$out"
echo "== $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)" | tee "$out/machine.txt"

run_in() {  # run_in DIR CMD...: with DIR's libraries
  local dir=$1; shift
  LD_LIBRARY_PATH="$dir/lib" SPILLWAY_BENCH_PLUGIN="$dir/plugins/libspillway_testnodes.so" "$@"
}

engine_filter='^BM_Load/|^BM_Plan/.*/cache_full|^BM_Run_Cold_CacheOff/|^BM_Run_Warm_Disk/|^BM_CacheHit100MB_Run(/|$)'
for ((r = 0; r < reps; ++r)); do
  for side in old new; do
    dir=${!side}
    run_in "$dir" "$dir/bin/bench_engine" --benchmark_filter="$engine_filter" --benchmark_repetitions=1 \
      --benchmark_format=json > "$out/engine-$side-$r.json" 2> /dev/null
    run_in "$dir" "$dir/bin/bench_blend" --benchmark_repetitions=1 --benchmark_format=json \
      > "$out/blend-$side-$r.json" 2> /dev/null
  done
done

/usr/bin/python3 - "$out" "$old" "$new" "$reps" "$root" << 'PY'
import json, os, statistics, subprocess, sys, time, shutil, tempfile
out, old, new, reps, root = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
sides = {"old": old, "new": new}

def env(d):
    e = dict(os.environ); e["LD_LIBRARY_PATH"] = d + "/lib"; return e

def timed(d, args, cwd=None):
    t0 = time.perf_counter()
    subprocess.run([d + "/bin/spillway"] + args, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, env=env(d), cwd=cwd)
    return time.perf_counter() - t0

rows = []
def bench_rows(prefix):
    times = {s: {} for s in sides}
    for s in sides:
        for r in range(reps):
            for b in json.load(open(f"{out}/{prefix}-{s}-{r}.json"))["benchmarks"]:
                scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
                times[s].setdefault(b["run_name"].replace("/real_time", ""), []).append(b["real_time"] * scale)
    for name in times["old"]:
        rows.append((name, statistics.median(times["old"][name]), statistics.median(times["new"].get(name, [float("nan")]))))
bench_rows("engine")
bench_rows("blend")

for label, args in [("process: spillway --version", ["--version"]), ("process: spillway nodes", ["nodes"])]:
    t = {s: [] for s in sides}
    for _ in range(10):
        for s, d in sides.items():
            t[s].append(timed(d, args))
    rows.append((label, statistics.median(t["old"]) * 1e3, statistics.median(t["new"]) * 1e3))

river = {}
for s, d in sides.items():
    work = os.path.join(out, "river-" + s)
    shutil.rmtree(work, ignore_errors=True); os.makedirs(work)
    for g in ("river.yaml",):
        shutil.copy(os.path.join(root, "graphs", g), work)
    river[s] = timed(d, ["run", "river.yaml", "--cache-dir", os.path.join(work, "cache"), "--quiet"], cwd=work)
rows.append(("graphs/river.yaml whole, fresh cache (one run each)", river["old"] * 1e3, river["new"] * 1e3))
differ = subprocess.run(["diff", "-rq", os.path.join(out, "river-old", "out"), os.path.join(out, "river-new", "out")],
                        capture_output=True, text=True).stdout
print(f"{'figure':58} {'old (ms)':>12} {'new (ms)':>12} {'new/old':>8}")
for name, a, b in rows:
    print(f"{name:58} {a:12.3f} {b:12.3f} {b / a:8.2f}")
print("river outputs:", "identical, byte for byte" if not differ else "DIFFER:\n" + differ)
PY
