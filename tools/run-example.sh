#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the river example
# (graphs/river.yaml: the SPH simulation of an open channel with an inflow and a
# terminal boundary, once; the particle database captured from it; a Markov
# schedule of its groups; 300 endless frames written as PLY and HDF5, their
# water surfaces meshed and written as PLY, PNG previews of frames 0, 150, 299 and a film of all 300).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh --program   # the program only: the tests and benchmarks are built by tools/test.sh
mkdir -p graphs/out/river
build/bin/spillway run graphs/river.yaml --report graphs/out/river/report.json "$@"
echo "endless particle frames in graphs/out/river/endless.NNNN.ply (and .h5), surfaces in surface.NNNN.ply,"
echo "previews (PNG pictures of frames 0, 150 and 299) in graphs/out/river/preview.NNNN.png, a film in river.mp4"
echo "(open the sequences in ParaView or Blender),"
echo "the database in graphs/out/river/database.h5; any other range: add --frames A:B (e.g. 1000000:1000299);"
echo "report: graphs/out/river/report.json; a rerun reuses the cache in graphs/.spillway/cache"
