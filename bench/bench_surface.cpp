// bench_surface: one frame's surface, ours (MarchingCubes: a deterministic per-leaf
// poly6 splat into a FloatGrid, h = 4r, then OpenVDB's volumeToMesh) against
// OpenVDB's own pipeline (ParticlesToLevelSet with spheres of radius 2r, then
// volumeToMesh) on the same particles, in the same run, at voxel = r.
//
//   build-mc/bin/bench_surface [threads=2] [repeats=7]
//
// Particles: a jittered block of water at spacing 2r (r = 0.01 m), 20,000 and
// 200,000 particles. Times are the median of `repeats` runs, in milliseconds.
#include <openvdb/openvdb.h>
#include <openvdb/tools/ParticlesToLevelSet.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <vector>

#include "spillway/surface/density_grid.hpp"

namespace {

using namespace spillway;
constexpr double kR = 0.01;  // particle radius

std::shared_ptr<Particles> block(int nx, int ny, int nz) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> jitter(-0.2 * kR, 0.2 * kR);
  ParticlesBuilder b;
  std::uint64_t id = 0;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k)
        b.add(id++, {2 * kR * i + jitter(rng), 2 * kR * j + jitter(rng), 2 * kR * k + jitter(rng)}, {0, 0, 0});
  return std::make_shared<Particles>(std::move(b).build());
}

/// OpenVDB's ParticleList concept over our float offsets.
struct ParticleList {
  using PosType = openvdb::Vec3R;
  const Particles* p;
  double radius;
  size_t size() const { return p->size(); }
  void getPos(size_t i, openvdb::Vec3R& x) const {
    const auto q = p->positions();
    x = openvdb::Vec3R(q[3 * i], q[3 * i + 1], q[3 * i + 2]);
  }
  void getPosRad(size_t i, openvdb::Vec3R& x, openvdb::Real& r) const {
    getPos(i, x);
    r = radius;
  }
};

double median_ms(int repeats, const std::function<std::size_t()>& run, std::size_t& triangles) {
  std::vector<double> ms;
  for (int k = 0; k < repeats; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    triangles = run();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const int threads = argc > 1 ? std::atoi(argv[1]) : 2;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 7;
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  openvdb::initialize();
  std::printf("bench_surface: %d threads, voxel = r = %.3f m, median of %d runs\n", threads, kR, repeats);
  std::printf("%10s  %28s  %36s  %8s\n", "particles", "ours (poly6 h=4r + mesher)", "OpenVDB (PTLS spheres 2r + mesher)",
              "speed-up");
  for (auto [nx, ny, nz] : {std::array<int, 3>{40, 25, 20}, std::array<int, 3>{100, 50, 40}}) {
    const auto particles = block(nx, ny, nz);
    surface::SurfaceSettings s;
    s.kernel_radius = 4 * kR;
    s.voxel_size = kR;
    s.particle_spacing = 2 * kR;
    std::size_t ours_tris = 0, vdb_tris = 0;
    double splat = 0, mesh = 0;
    const double ours = median_ms(repeats, [&] {
      const auto r = surface::mesh_particles(*particles, s);
      splat = r.splat_seconds * 1e3;
      mesh = r.mesh_seconds * 1e3;
      return r.mesh->triangle_count();
    }, ours_tris);
    const double theirs = median_ms(repeats, [&] {
      auto grid = openvdb::createLevelSet<openvdb::FloatGrid>(kR, 3.0);
      openvdb::tools::ParticlesToLevelSet<openvdb::FloatGrid> raster(*grid);
      ParticleList list{particles.get(), 2 * kR};
      raster.rasterizeSpheres(list);
      raster.finalize(true);
      std::vector<openvdb::Vec3s> points;
      std::vector<openvdb::Vec3I> tris;
      std::vector<openvdb::Vec4I> quads;
      openvdb::tools::volumeToMesh(*grid, points, tris, quads, 0.0, 0.0);
      return tris.size() + 2 * quads.size();
    }, vdb_tris);
    std::printf("%10zu  %9.1f ms (%7zu tris)      %9.1f ms (%7zu tris)               %6.2fx   [ours: splat %.1f ms, mesh %.1f ms, last run]\n",
                particles->size(), ours, ours_tris, theirs, vdb_tris, theirs / ours, splat, mesh);
  }
  return 0;
}
