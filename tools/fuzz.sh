#!/usr/bin/env bash
# Fuzzes the graph loader and the file readers with libFuzzer, each for a bounded time.
#
#   tools/fuzz.sh                                   # 60 s in all, split across the targets
#   SPILLWAY_FUZZ_SECONDS=600 tools/fuzz.sh
#   SPILLWAY_FUZZ_TARGETS="mesh_reader" SPILLWAY_FUZZ_SECONDS=120 tools/fuzz.sh
#
# The targets (tests/fuzz/fuzz_<name>.cpp, seeds in tests/fuzz/corpus/<name>/):
#   graph_loader     YAML graph files (parse_graph, with --set overrides)
#   group_db         a GroupDB .h5 file (h5::File::open + GroupDB::load, as the GroupDB node)
#   mesh_reader      an .obj/.ply/.off mesh (inspect_mesh, as MeshBoundary reads its file)
#   ply_read         a particle .ply (read_ply_vertices, as ParticleReader)
#   cache_manifest   a cache entry's manifest.json (DiskCache::probe and list)
#   cache_stamp      a cache entry's verification stamp, data.h5.verified (a made-up one is never trusted)
# SPILLWAY_FUZZ_SECONDS (default 60) is the total, split evenly across the targets run
# (at least 1 s each); SPILLWAY_FUZZ_TARGETS picks some of them. The default is all but
# group_db: HDF5 1.10.8 itself loops forever on some corrupt files (in H5HG_read, reading a
# variable-length string attribute; tests/fuzz/known/ holds one), which the fuzzer finds within
# a minute, so that target would fail every run until that is dealt with (docs/performance.md,
# "Fuzzing the file readers"). Run it by name: SPILLWAY_FUZZ_TARGETS=group_db.
#
# Configures its own build folder (build-fuzz, or $SPILLWAY_FUZZ_BUILD_DIR) with clang,
# the engine instrumented for coverage and built with AddressSanitizer and
# UndefinedBehaviorSanitizer, builds only the fuzzers, and runs each on a copy of its
# seed corpus in a temporary folder (the checked-in corpus is never written).
# Exits non-zero on any crash, leak, timeout, sanitizer report or allocation past the
# limit below; the input that caused it is kept under $BUILD/fuzz-artifacts/<target>.
# Needs clang and libclang-rt-14-dev (tools/setup.sh installs both).
set -euo pipefail
cd "$(dirname "$0")/.."

TOTAL_SECONDS=${SPILLWAY_FUZZ_SECONDS:-60}
BUILD=${SPILLWAY_FUZZ_BUILD_DIR:-build-fuzz}
read -r -a TARGETS <<<"${SPILLWAY_FUZZ_TARGETS:-graph_loader mesh_reader ply_read cache_manifest cache_stamp}"
for tool in clang clang++ cmake ninja; do
  command -v "$tool" >/dev/null || { echo "fuzz.sh: '$tool' not found; run tools/setup.sh" >&2; exit 2; }
done
for t in "${TARGETS[@]}"; do
  [[ -f tests/fuzz/fuzz_$t.cpp ]] || { echo "fuzz.sh: no fuzz target '$t' (tests/fuzz/fuzz_$t.cpp)" >&2; exit 2; }
done
PER_TARGET=$(( TOTAL_SECONDS / ${#TARGETS[@]} ))
(( PER_TARGET >= 1 )) || PER_TARGET=1

# -fsanitize=fuzzer-no-link instruments everything for coverage; the fuzzer target
# itself adds -fsanitize=fuzzer (libFuzzer's main). _GLIBCXX_ASSERTIONS checks
# std::vector/string indexing. Warnings are not errors here: the project's warning
# set is tuned for GCC.
SAN_FLAGS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1 -D_GLIBCXX_ASSERTIONS"
CC=clang CXX=clang++ cmake -S . -B "$BUILD" -G Ninja \
  -DCMAKE_BUILD_TYPE=Debug \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_CXX_FLAGS="$SAN_FLAGS" \
  -DSPILLWAY_FUZZ=ON -DSPILLWAY_FUZZ_ONLY=ON \
  -DSPILLWAY_BUILD_TESTS=ON -DSPILLWAY_BUILD_BENCH=OFF -DSPILLWAY_WERROR=OFF >/dev/null
cmake --build "$BUILD" -j"$(nproc)" --target "${TARGETS[@]/#/fuzz_}"

work=$(mktemp -d "${TMPDIR:-/tmp}/spillway-fuzz.XXXXXX")
trap 'rm -rf "$work"' EXIT
failed=()

# fuzz_one NAME: runs one target for PER_TARGET seconds; prints its figures; records a finding.
fuzz_one() {
  local name=$1 dir="$work/$1"
  mkdir -p "$dir/artifacts"
  cp -r "tests/fuzz/corpus/$name" "$dir/corpus"
  local fuzzer supp
  fuzzer=$(realpath "$BUILD/bin/fuzz_$name")
  supp=$(realpath tests/fuzz/lsan.supp)  # leaks inside the HDF5 library only (see the file)
  # Inputs a few KB long (a graph, a mesh, a manifest; a GroupDB file's metadata is larger). A
  # reader that allocates more than 512 MB at once for such an input trusts a size it should
  # have checked: libFuzzer reports it (-malloc_limit_mb) as it does a crash.
  local opts=(-max_total_time="$PER_TARGET" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
              -artifact_prefix="$dir/artifacts/")
  case $name in
    graph_loader) opts+=(-dict="$(realpath tests/fuzz/yaml.dict)" -max_len=8192) ;;
    group_db) opts+=(-max_len=32768 -malloc_limit_mb=512) ;;
    *) opts+=(-max_len=8192 -malloc_limit_mb=512) ;;
  esac
  echo "fuzz.sh: fuzzing $name for ${PER_TARGET}s" >&2
  local rc
  set +e
  # The graph fuzzer resolves relative input-file parameters against its working folder: each
  # runs in its temporary folder, so nothing it might touch is in the checkout. TMPDIR too: the
  # readers' input files (tests/fuzz/fuzz_file.hpp) outlive a process that crashed.
  (
    cd "$dir"
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:detect_stack_use_after_return=1:quarantine_size_mb=64 \
    LSAN_OPTIONS=suppressions="$supp" TMPDIR="$dir" \
    UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
      "$fuzzer" corpus "${opts[@]}"
  ) >"$dir/fuzz.log" 2>&1
  rc=$?
  set -e
  local reports execs cov ft  # -a: a log quotes the inputs, which may be any bytes
  reports=$(grep -acE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|SUMMARY: ' "$dir/fuzz.log" || true)
  execs=$(grep -aoE 'stat::number_of_executed_units: *[0-9]+' "$dir/fuzz.log" | grep -oE '[0-9]+$' || echo 0)
  cov=$(grep -aoE 'cov: [0-9]+' "$dir/fuzz.log" | tail -n 1 | grep -oE '[0-9]+' || echo 0)
  ft=$(grep -aoE 'ft: [0-9]+' "$dir/fuzz.log" | tail -n 1 | grep -oE '[0-9]+' || echo 0)
  if [[ $rc -ne 0 || $reports -ne 0 || -n $(ls -A "$dir/artifacts") ]]; then
    tail -n 40 "$dir/fuzz.log" >&2
    mkdir -p "$BUILD/fuzz-artifacts/$name"
    cp -r "$dir/artifacts/." "$BUILD/fuzz-artifacts/$name/" 2>/dev/null || true
    cp "$dir/fuzz.log" "$BUILD/fuzz-artifacts/$name/fuzz.log"
    echo "fuzz.sh: $name FAILED (exit $rc, $reports sanitizer/fuzzer report line(s)); inputs and log in" \
         "$BUILD/fuzz-artifacts/$name; reproduce with: $fuzzer $BUILD/fuzz-artifacts/$name/<crash-file>" >&2
    failed+=("$name")
  else
    echo "fuzz.sh: $name ok, ${execs:-0} executions, cov ${cov:-0}, ft ${ft:-0}, no findings" >&2
  fi
}

for t in "${TARGETS[@]}"; do fuzz_one "$t"; done
if (( ${#failed[@]} )); then
  echo "fuzz.sh: FAILED: ${failed[*]}" >&2
  exit 1
fi
echo "fuzz.sh: ok, ${#TARGETS[@]} target(s), no findings" >&2
