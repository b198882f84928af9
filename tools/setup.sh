#!/usr/bin/env bash
# Installs the Debian 12 packages Spillway needs, then configures and builds: with --program only
# what the main job needs (the program), otherwise everything the tests need as well.
# Idempotent: packages already present are not reinstalled, and apt is quiet then.
# Usage: tools/setup.sh [--no-build | --program]   (as root on Debian 12)
#   --program: build only the spillway program (what the main job needs), not the tests and benchmarks
set -euo pipefail
cd "$(dirname "$0")/.."

# What the main job (tools/run-example.sh: the spillway program and the river) needs.
PROGRAM_PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev
  libopenvdb-dev libboost-iostreams-dev libblosc-dev
  libhdf5-dev
  libcgal-dev libgmp-dev libmpfr-dev
  libyaml-cpp-dev
  libtbb-dev
  libxxhash-dev nlohmann-json3-dev
  libpng-dev                        # the Writer's .png (Preview images)
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev   # the Movie node (the river's film)
)
# What only the test command needs on top: test and benchmark libraries, the fuzzer's compiler,
# Open MPI (the MPI module and its tests), Python for baselines, plots and file checks, and the
# viewers whose readers the tests check (Blender, ParaView with pvpython).
TEST_PACKAGES=(
  ccache git                        # rebuilds from a cache (CI's clean clones); git for working on it
  clang libclang-rt-14-dev          # libFuzzer target for the graph loader
  hdf5-tools
  libgtest-dev libgmock-dev googletest
  libbenchmark-dev
  libopenmpi-dev openmpi-bin
  python3 python3-numpy python3-scipy python3-matplotlib   # baselines and plots
  python3-h5py                      # tools/measure_seams.py reads the written HDF5 frames (and its test)
  blender paraview python3-paraview # viewer checks: what Blender and ParaView read of the outputs
  ffmpeg                            # ffprobe: the Movie tests read the films back
)
PACKAGES=("${PROGRAM_PACKAGES[@]}")
if [[ "${1:-}" != "--program" ]]; then PACKAGES+=("${TEST_PACKAGES[@]}"); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  if [[ $(id -u) -ne 0 ]]; then
    echo "setup.sh: missing packages (${missing[*]}); run as root to install them" >&2
    exit 1
  fi
  echo "setup.sh: installing ${#missing[@]} package(s): ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [[ "${1:-}" == "--no-build" ]]; then exit 0; fi

BUILD_TYPE=${SPILLWAY_BUILD_TYPE:-Release}
if [[ "${1:-}" == "--program" ]]; then
  # Tests and benchmarks off: CMake then needs neither GoogleTest nor Google Benchmark. A new build
  # folder is built once: without ccache (SPILLWAY_CCACHE in CMakeLists.txt); one configured before
  # keeps its setting, so that its objects are not all rebuilt for a changed compiler launcher.
  once=()
  if [[ ! -f build/CMakeCache.txt ]]; then once=(-DSPILLWAY_CCACHE=OFF); fi
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" -DSPILLWAY_BUILD_TESTS=OFF \
    -DSPILLWAY_BUILD_BENCH=OFF "${once[@]}" ${SPILLWAY_CMAKE_ARGS:-} >/dev/null
  cmake --build build --target spillway -j"$(nproc)"
else
  # -U MPI_*: a build dir first configured by the main job, before Open MPI was installed, looks again.
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" -DSPILLWAY_BUILD_TESTS=ON \
    -DSPILLWAY_BUILD_BENCH=ON -U 'MPI_*' ${SPILLWAY_CMAKE_ARGS:-} >/dev/null
  cmake --build build -j"$(nproc)"
fi
