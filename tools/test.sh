#!/usr/bin/env bash
# Builds Spillway and runs the whole test suite, then the fuzzers (graph loader and file
# readers, tools/fuzz.sh) for a bounded time. Installs what is missing first
# (tools/setup.sh), so it works on a fresh Debian 12 machine as root.
#   SPILLWAY_FUZZ_SECONDS=N   fuzzing time (default 60; 0 skips fuzzing)
set -euo pipefail
cd "$(dirname "$0")/.."

bash tools/setup.sh
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 600

if [[ "${SPILLWAY_FUZZ_SECONDS:-60}" != "0" ]]; then
  bash tools/fuzz.sh
fi
