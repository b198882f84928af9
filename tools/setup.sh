#!/usr/bin/env bash
# Installs every Debian 12 package Spillway needs, then configures and builds.
# Idempotent: packages already present are not reinstalled, and apt is quiet then.
# Usage: tools/setup.sh [--no-build | --program]   (as root on Debian 12)
#   --program: build only the spillway program (what the main job needs), not the tests and benchmarks
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache git
  clang libclang-rt-14-dev          # libFuzzer target for the graph loader
  libeigen3-dev
  libopenvdb-dev libboost-iostreams-dev libblosc-dev
  libhdf5-dev hdf5-tools
  libcgal-dev libgmp-dev libmpfr-dev
  libyaml-cpp-dev
  libtbb-dev
  libgtest-dev libgmock-dev googletest
  libbenchmark-dev
  libopenmpi-dev openmpi-bin
  libxxhash-dev nlohmann-json3-dev
  libpng-dev                        # the Writer's .png (Preview images)
  python3 python3-numpy python3-scipy python3-matplotlib   # baselines and plots
  python3-h5py                      # tools/measure_seams.py reads the written HDF5 frames (and its test)
)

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
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" ${SPILLWAY_CMAKE_ARGS:-} >/dev/null
if [[ "${1:-}" == "--program" ]]; then
  cmake --build build --target spillway -j"$(nproc)"
else
  cmake --build build -j"$(nproc)"
fi
