// The baseline of the surface benchmark (issue 16): "a plain TBB poly6 splat + OpenVDB
// volumeToMesh", written as one would write it first, with no tuning. FROZEN: the figures in
// docs/performance.md are ratios to this code as it is; do not optimise it (that would move
// the bar). Spillway's MarchingCubes is measured against it by bench/run_surface_bench.sh.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <span>
#include <vector>

namespace plain_surface {

struct Result {
  std::vector<openvdb::Vec3s> points;  ///< in metres, relative to the particles' frame
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
};

/// Splats the normalised poly6 kernel of each particle (x y z triples, metres) times the
/// rest volume spacing^3 into a FloatGrid of `voxel` metres (one grid per thread, summed),
/// then meshes its `iso` surface with openvdb::tools::volumeToMesh.
Result mesh(std::span<const float> positions, double kernel_radius, double voxel, double spacing, double iso);

}  // namespace plain_surface
