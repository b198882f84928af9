// The frozen baseline (see plain_surface.hpp): do not tune.
#include "plain_surface.hpp"

#include <openvdb/tools/Composite.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <numbers>

namespace plain_surface {

Result mesh(std::span<const float> positions, double kernel_radius, double voxel, double spacing, double iso) {
  openvdb::initialize();
  using Grid = openvdb::FloatGrid;
  const std::size_t n = positions.size() / 3;
  const double h = kernel_radius, h2 = h * h;
  const double c = std::pow(spacing, 3) * 315.0 / (64.0 * std::numbers::pi * std::pow(h, 9));

  // The splat: each thread into its own grid, through a value accessor.
  tbb::enumerable_thread_specific<Grid::Ptr> local([] { return Grid::create(0.0f); });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const tbb::blocked_range<std::size_t>& r) {
    Grid::Ptr& grid = local.local();
    auto acc = grid->getAccessor();
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const double px = positions[3 * i], py = positions[3 * i + 1], pz = positions[3 * i + 2];
      // The voxels within h of the particle: its support's bounding box in index space.
      const int x0 = static_cast<int>(std::ceil((px - h) / voxel)), x1 = static_cast<int>(std::floor((px + h) / voxel));
      const int y0 = static_cast<int>(std::ceil((py - h) / voxel)), y1 = static_cast<int>(std::floor((py + h) / voxel));
      const int z0 = static_cast<int>(std::ceil((pz - h) / voxel)), z1 = static_cast<int>(std::floor((pz + h) / voxel));
      for (int x = x0; x <= x1; ++x)
        for (int y = y0; y <= y1; ++y)
          for (int z = z0; z <= z1; ++z) {
            const double dx = x * voxel - px, dy = y * voxel - py, dz = z * voxel - pz;
            const double r2 = dx * dx + dy * dy + dz * dz;
            if (r2 >= h2) continue;
            const double q = h2 - r2;
            const float w = static_cast<float>(c * q * q * q);
            acc.modifyValue(openvdb::Coord(x, y, z), [w](float& v) { v += w; });
          }
    }
  });
  Grid::Ptr grid = Grid::create(0.0f);
  for (Grid::Ptr& g : local) openvdb::tools::compSum(*grid, *g);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(voxel));

  // The surface.
  Result result;
  openvdb::tools::volumeToMesh(*grid, result.points, result.triangles, result.quads, iso, 0.0);
  return result;
}

}  // namespace plain_surface
