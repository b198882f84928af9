#!/usr/bin/env bash
# Checks that the Writer's sequences open in Blender and ParaView as docs/formats.md says
# ("Opening a frame-numbered sequence"): installs Debian 12's Blender 3.4.1, ParaView 5.11.0
# and pvpython when missing (about 1 GB; not part of the set-up), writes three endless river
# frames in every format (tools/viewers/viewers.yaml; run tools/run-example.sh first for the
# database), then imports them headless and prints what each program loaded (ParaView: the reader,
# the series' time values, points, cells and point arrays of each kind of file).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v blender >/dev/null || ! command -v pvpython >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends blender paraview python3-paraview >/dev/null
fi
out=tools/viewers/out
rm -rf "$out"
build/bin/spillway run tools/viewers/viewers.yaml --quiet --cache off
blender --version | head -1
blender -b --factory-startup --python tools/viewers/blender_check.py -- "$PWD/$out" 2>&1 | grep BLENDER_RESULT
# Which way is up after Blender's own importers: the PLY as written (Z-up) and the OBJ written Y-up stand upright.
blender -b --factory-startup --python tools/viewers/blender_axes.py -- "$out/surface.0001.ply" \
  "$out/particles.0001.ply" "$out/surface_y_up.0001.obj" "$out/surface.0001.obj" 2>&1 | grep BLENDER_AXES
pvpython --version 2>/dev/null || echo "pvpython $(dpkg-query -W -f='${Version}' python3-paraview)"
# The river's own .h5 frames too: ParaView has no reader for them (docs/formats.md says what to open).
pvpython tools/viewers/paraview_check.py "$PWD/$out" "$PWD/graphs/out/river" 2>&1 | grep PV_RESULT
