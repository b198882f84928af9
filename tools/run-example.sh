#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the river example
# (graphs/river.yaml: the SPH simulation of an open channel with an inflow and a
# terminal boundary, 200 frames at 30 fps written as PLY). The database,
# sequencing and surface stages join this graph with their issues.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
mkdir -p graphs/out/river
build/bin/spillway run graphs/river.yaml --report graphs/out/river/report.json "$@"
echo "particle frames in graphs/out/river/particles.NNNN.ply (open them in ParaView or Blender);"
echo "report: graphs/out/river/report.json; a rerun reuses the cache in graphs/.spillway/cache"
