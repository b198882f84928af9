#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the example graph.
# Until the physics lands this is the engine's own example (graphs/engine_example.yaml,
# built from the test-node plugin); later issues make it the river.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
export SPILLWAY_PLUGIN_PATH="$PWD/build/plugins${SPILLWAY_PLUGIN_PATH:+:$SPILLWAY_PLUGIN_PATH}"
build/bin/spillway run graphs/engine_example.yaml --report graphs/out/engine/report.json "$@"
echo "outputs in graphs/out/engine/ (report: graphs/out/engine/report.json)"
