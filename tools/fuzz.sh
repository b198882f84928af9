#!/usr/bin/env bash
# Fuzzes the graph loader with libFuzzer for a bounded time.
#
#   tools/fuzz.sh                      # 60 s
#   SPILLWAY_FUZZ_SECONDS=600 tools/fuzz.sh
#
# Configures its own build folder (build-fuzz, or $SPILLWAY_FUZZ_BUILD_DIR) with clang,
# the engine instrumented for coverage and built with AddressSanitizer and
# UndefinedBehaviorSanitizer, builds only the fuzzer, and runs it on a copy of the
# seed corpus in a temporary folder (the checked-in corpus is never written).
# Exits non-zero on any crash, leak, timeout or sanitizer report; the input that
# caused it is kept under $BUILD/fuzz-artifacts. Needs clang and libclang-rt-14-dev
# (tools/setup.sh installs both).
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_TO_RUN=${SPILLWAY_FUZZ_SECONDS:-60}
BUILD=${SPILLWAY_FUZZ_BUILD_DIR:-build-fuzz}
for tool in clang clang++ cmake ninja; do
  command -v "$tool" >/dev/null || { echo "fuzz.sh: '$tool' not found; run tools/setup.sh" >&2; exit 2; }
done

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
cmake --build "$BUILD" --target fuzz_graph_loader -j"$(nproc)"

work=$(mktemp -d "${TMPDIR:-/tmp}/spillway-fuzz.XXXXXX")
trap 'rm -rf "$work"' EXIT
cp -r tests/fuzz/corpus "$work/corpus"
mkdir -p "$work/artifacts"
# The fuzzer resolves relative input-file parameters against its working folder: run it
# in the temporary folder, so nothing it might touch is in the checkout.
fuzzer=$(realpath "$BUILD/bin/fuzz_graph_loader")
dict=$(realpath tests/fuzz/yaml.dict)
log="$work/fuzz.log"

echo "fuzz.sh: fuzzing the graph loader for ${SECONDS_TO_RUN}s" >&2
set +e
(
  cd "$work"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:detect_stack_use_after_return=1:quarantine_size_mb=64 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$fuzzer" corpus -dict="$dict" -max_total_time="$SECONDS_TO_RUN" -max_len=8192 -timeout=10 \
      -rss_limit_mb=2048 -artifact_prefix="$work/artifacts/" -print_final_stats=1
) >"$log" 2>&1
rc=$?
set -e

tail -n 25 "$log" >&2
reports=$(grep -cE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|SUMMARY: ' "$log" || true)
if [[ $rc -ne 0 || $reports -ne 0 || -n $(ls -A "$work/artifacts") ]]; then
  mkdir -p "$BUILD/fuzz-artifacts"
  cp -r "$work/artifacts/." "$BUILD/fuzz-artifacts/" 2>/dev/null || true
  cp "$log" "$BUILD/fuzz-artifacts/fuzz.log"
  echo "fuzz.sh: FAILED (exit $rc, $reports sanitizer/fuzzer report line(s)); inputs and log in $BUILD/fuzz-artifacts" >&2
  echo "fuzz.sh: reproduce with: $fuzzer $BUILD/fuzz-artifacts/<crash-file>" >&2
  exit 1
fi
echo "fuzz.sh: ok, $(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -oE '[0-9]+$') executions, no findings" >&2
