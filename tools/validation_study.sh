#!/usr/bin/env bash
# The error-against-run-time study of docs/validation.md: `spillway sweep` over
# the dam break (graphs/validation/dam_break.yaml, SurgeFront rms_error against
# Martin and Moyce 1952) and the hydrostatic tank (graphs/validation/hydrostatic.yaml,
# SPHSolver gauge_error against rho0 g H), for DFSPH and WCSPH at three particle
# radii each, then tools/plot_validation.py for the table and the plot.
#
# Not part of the test suite (about 16 minutes on a 2-core machine, 7 of them WCSPH at
# r = 2.5 mm). From the
# repository root:
#
#   bash tools/validation_study.sh [OUT_DIR]     # default OUT_DIR: build/validation-study
#
# Environment: SPILLWAY (the program, default build/bin/spillway), DAM_RADII and
# HYDRO_RADII (space-separated particle radii), METHODS (default "dfsph,wcsph"),
# PLOT (default docs/images/validation_error_vs_time.png), PYTHON (one with matplotlib).
set -euo pipefail
cd "$(dirname "$0")/.."

SPILLWAY=${SPILLWAY:-build/bin/spillway}
OUT=${1:-build/validation-study}
DAM_RADII=${DAM_RADII:-"0.005 0.0033333333 0.0025"}  # 2r divides a = 0.1 m
HYDRO_RADII=${HYDRO_RADII:-"0.02 0.0125 0.01"}
METHODS=${METHODS:-dfsph,wcsph}
PLOT=${PLOT:-docs/images/validation_error_vs_time.png}
mkdir -p "$OUT"

echo "validation study: $("$SPILLWAY" --version), $(nproc) cores, $(date -u +%Y-%m-%dT%H:%MZ)" | tee "$OUT/machine.txt"
uname -srm >> "$OUT/machine.txt"

# Dam break: SurgeFront's particle_radius must equal the solver's, so one sweep
# per radius (a --vary of both would make a grid of every pair) over the methods.
for r in $DAM_RADII; do
  "$SPILLWAY" sweep graphs/validation/dam_break.yaml --cache off --target front \
    --set sim.particle_radius="$r" --set front.particle_radius="$r" \
    --vary sim.method="$METHODS" --out "$OUT/dam_break.r$r"
done

# Hydrostatic tank (0.4 m box, 0.4 m deep): the graph's gauge (the floor under
# the centre, its area that of the boundary columns inside it) and rho0 g H hold
# at every radius. Radii whose spacing 2r divides 0.4 m, so the water is 0.4 m deep.
for r in $HYDRO_RADII; do
  "$SPILLWAY" sweep graphs/validation/hydrostatic.yaml --cache off --target sim \
    --set sim.particle_radius="$r" --vary sim.method="$METHODS" --out "$OUT/hydrostatic.r$r"
done

# A Python with matplotlib (a pyenv python3 may lack the Debian python3-matplotlib).
PYTHON=${PYTHON:-python3}
"$PYTHON" -c "import matplotlib" 2>/dev/null || PYTHON=/usr/bin/python3
"$PYTHON" tools/plot_validation.py --out "$PLOT" --table "$OUT/table.md" "$OUT"/dam_break.r*.csv "$OUT"/hydrostatic.r*.csv
