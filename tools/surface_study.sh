#!/usr/bin/env bash
# The surface accuracy study of docs/validation.md ("Surface accuracy against run time"):
# builds bench/surface_accuracy.cpp, runs it (a sphere and a box of particles at rest,
# meshed by MarchingCubes' mesh_particles at voxel sizes r/2, r, 2r and kernel radii
# 2r, 3r, 4r, 6r, against their analytic surface), writes the CSV and draws the plot
# with tools/plot_surface_study.py, which also prints the Markdown table.
#
# Not part of the test suite (a few seconds of meshing). From the repository root:
#
#   bash tools/surface_study.sh [BUILD_DIR]      # default BUILD_DIR: build
#
# Environment: THREADS (default 2), REPEATS (default 7; the time is the median),
# CSV (default docs/data/surface_accuracy.csv), PLOT (default
# docs/images/surface_accuracy.png), PYTHON (one with matplotlib), NO_BUILD=1 to use
# BUILD_DIR/bin/surface_accuracy as it is.
set -euo pipefail
cd "$(dirname "$0")/.."

BUILD=${1:-build}
THREADS=${THREADS:-2}
REPEATS=${REPEATS:-7}
CSV=${CSV:-docs/data/surface_accuracy.csv}
PLOT=${PLOT:-docs/images/surface_accuracy.png}

if [[ -z "${NO_BUILD:-}" ]]; then
  cmake --build "$BUILD" --target surface_accuracy -j"$(nproc)"
fi
mkdir -p "$(dirname "$CSV")" "$(dirname "$PLOT")"
{
  echo "# surface_accuracy: $THREADS threads, median of $REPEATS, $(nproc) cores, $(uname -srm), load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%Y-%m-%dT%H:%MZ)"
  "$BUILD/bin/surface_accuracy" "$THREADS" "$REPEATS"
} > "$CSV.tmp"
mv "$CSV.tmp" "$CSV"
echo "surface_study: wrote $CSV" >&2

# A Python with matplotlib (a pyenv python3 may lack the Debian python3-matplotlib).
PYTHON=${PYTHON:-python3}
"$PYTHON" -c "import matplotlib" 2>/dev/null || PYTHON=/usr/bin/python3
"$PYTHON" tools/plot_surface_study.py --out "$PLOT" "$CSV"
