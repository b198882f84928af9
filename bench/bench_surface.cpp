// bench_surface: one frame's surface, Spillway's (MarchingCubes' mesh_particles) against a
// plain TBB poly6 splat + OpenVDB volumeToMesh (bench/plain_surface.cpp, frozen: the bar of
// issue 16) or against OpenVDB's own pipeline (ParticlesToLevelSet with spheres of radius 2r,
// then volumeToMesh), on a jittered-lattice slab, h = 4r, voxel = r = 0.01 m.
//
//   bench_surface MODE PARTICLES [threads=2] [repeats=7]
//     MODE spillway | simple | plain | ptls: one line, "MODE PARTICLES first_ms median_ms
//       triangles first_faults last_faults [first_splat_ms first_mesh_ms splat_ms mesh_ms]"
//       (faults: minor page faults during the call, each a first touch of memory): the first call in this
//       process (OpenVDB's initialisation and the thread pool's start included), then the
//       median of `repeats` more (the phases: of the first call and of the last); `simple` is
//       MarchingCubes' simple path (SurfaceSettings::simple), which the fast one must equal;
//     MODE check: both once, and how far apart their surfaces are (the largest distance from a
//       vertex of either mesh to the nearest vertex of the other, in voxels; the enclosed volumes).
//   PARTICLES 20000 (40 x 25 x 20), 200000 (100 x 50 x 40) or 1000000 (200 x 125 x 40).
//   bench_surface wide | wide-simple: bench/cancel_latency.sh's frame, its phases (see wide()).
//
// bench/run_surface_bench.sh runs the modes in separate processes, interleaved, and prints the ratio.
#include <openvdb/openvdb.h>
#include <openvdb/tools/ParticlesToLevelSet.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <sys/resource.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "plain_surface.hpp"
#include "spillway/surface/density_grid.hpp"

namespace {

using namespace spillway;
constexpr double kR = 0.01;  // particle radius; the voxel

std::shared_ptr<Particles> slab(int nx, int ny, int nz) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> jitter(-0.2 * kR, 0.2 * kR);
  ParticlesBuilder b;
  b.origin({0, 0, 0});
  std::uint64_t id = 0;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nz; ++k)
        b.add(id++, {2 * kR * i + jitter(rng), 2 * kR * j + jitter(rng), 2 * kR * k + jitter(rng)}, {0, 0, 0});
  return std::make_shared<Particles>(std::move(b).build());
}

surface::SurfaceSettings settings() {
  surface::SurfaceSettings s;
  s.kernel_radius = 4 * kR;
  s.voxel_size = kR;
  s.particle_spacing = 2 * kR;
  return s;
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

/// A triangle soup: vertices (metres) and indices.
struct Soup {
  std::vector<openvdb::Vec3d> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

Soup soup_of(const Mesh& m) {
  Soup s;
  const auto v = m.vertices();
  const auto t = m.triangles();
  for (std::size_t i = 0; i < v.size(); i += 3) s.points.emplace_back(v[i], v[i + 1], v[i + 2]);
  for (std::size_t i = 0; i < t.size(); i += 3) s.triangles.push_back({t[i], t[i + 1], t[i + 2]});
  return s;
}

Soup soup_of(const plain_surface::Result& r) {
  Soup s;
  for (const auto& p : r.points) s.points.emplace_back(p.x(), p.y(), p.z());
  for (const auto& q : r.quads) {
    s.triangles.push_back({q[0], q[1], q[2]});
    s.triangles.push_back({q[0], q[2], q[3]});
  }
  for (const auto& t : r.triangles) s.triangles.push_back({t[0], t[1], t[2]});
  return s;
}

double enclosed_volume(const Soup& s) {
  double v = 0.0;
  for (const auto& t : s.triangles) v += s.points[t[0]].dot(s.points[t[1]].cross(s.points[t[2]])) / 6.0;
  return std::fabs(v);
}

/// The largest distance from a point of `a` to the nearest point of `b`, in voxels.
double farthest_vertex(const Soup& a, const Soup& b) {
  auto key = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    return (x * 73856093) ^ (y * 19349663) ^ (z * 83492791);
  };
  std::unordered_multimap<std::int64_t, std::size_t> cells;
  auto cell = [](double x) { return static_cast<std::int64_t>(std::floor(x / kR)); };
  for (std::size_t i = 0; i < b.points.size(); ++i)
    cells.emplace(key(cell(b.points[i].x()), cell(b.points[i].y()), cell(b.points[i].z())), i);
  double worst = 0.0;
  for (const auto& p : a.points) {
    double best = 1e30;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto range = cells.equal_range(key(cell(p.x()) + dx, cell(p.y()) + dy, cell(p.z()) + dz));
          for (auto it = range.first; it != range.second; ++it)
            best = std::min(best, (b.points[it->second] - p).length());
        }
    worst = std::max(worst, best / kR);
  }
  return worst;
}

/// Minor page faults so far: the first touches of memory the process got from the kernel.
long faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// The frame of bench/cancel_latency.sh in one process: a 0.4 m block of water (40^3 particles
/// at 1 cm, jittered) on a 1 mm grid with a 3 cm kernel (R = 4 leaves): how long each phase
/// runs, and volumeToMesh's share, the one stretch without a cancellation check.
int wide(bool simple) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> jitter(-0.001, 0.001);
  ParticlesBuilder b;
  b.origin({0, 0, 0});
  std::uint64_t id = 0;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      for (int k = 0; k < 40; ++k)
        b.add(id++, {0.01 * i + jitter(rng), 0.01 * j + jitter(rng), 0.01 * k + jitter(rng)}, {0, 0, 0});
  const Particles particles = std::move(b).build();
  surface::SurfaceSettings s;
  s.voxel_size = 0.001;
  s.kernel_radius = 0.03;
  s.particle_spacing = 0.01;
  s.memory_limit_mb = 100000;
  s.simple = simple;
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = surface::mesh_particles(particles, s);
  std::printf(
      "%s: %.2f s: splat %.2f s, mesh %.2f s of which volumeToMesh %.2f s; %zu leaves, the mesher's %zu; "
      "%zu triangles\n",
      simple ? "wide-simple" : "wide", ms_since(t0) / 1e3, r.splat_seconds, r.mesh_seconds, r.mesher_seconds, r.leaves,
      r.band_leaves, r.mesh->triangle_count());
  return 0;
}

/// `check`: our mesh against the plain baseline's (counts, farthest vertex, enclosed volume).
int check(long n, const Particles& particles, const surface::SurfaceSettings& s) {
  const auto ours = surface::mesh_particles(particles, s);
  const auto theirs =
      plain_surface::mesh(particles.positions(), s.kernel_radius, s.voxel_size, s.particle_spacing, s.iso);
  const Soup a = soup_of(*ours.mesh), b = soup_of(theirs);
  const double va = enclosed_volume(a), vb = enclosed_volume(b);
  std::printf(
      "check %ld vertices %zu/%zu triangles %zu/%zu farthest_vertex_voxels %.3g volume_m3 %.6f/%.6f "
      "volume_rel_diff %.3g\n",
      n, a.points.size(), b.points.size(), a.triangles.size(), b.triangles.size(),
      std::max(farthest_vertex(a, b), farthest_vertex(b, a)), va, vb, std::fabs(va - vb) / vb);
  return 0;
}

/// One call of a mode's pipeline, returning its triangle count; ours also sets its phase times (ms).
std::function<std::size_t()> pipeline(const std::string& mode, const Particles& particles,
                                      const surface::SurfaceSettings& s, double& splat_ms, double& mesh_ms) {
  if (mode == "spillway" || mode == "simple") {
    return [&, simple = mode == "simple"] {
      auto s2 = s;
      s2.simple = simple;
      const auto r = surface::mesh_particles(particles, s2);
      splat_ms = r.splat_seconds * 1e3;
      mesh_ms = r.mesh_seconds * 1e3;
      return r.mesh->triangle_count();
    };
  }
  if (mode == "plain") {
    return [&] {
      const auto r =
          plain_surface::mesh(particles.positions(), s.kernel_radius, s.voxel_size, s.particle_spacing, s.iso);
      return r.triangles.size() + 2 * r.quads.size();
    };
  }
  if (mode == "ptls") {
    return [&] {
      openvdb::initialize();
      auto grid = openvdb::createLevelSet<openvdb::FloatGrid>(kR, 3.0);
      openvdb::tools::ParticlesToLevelSet<openvdb::FloatGrid> raster(*grid);
      ParticleList list{&particles, 2 * kR};
      raster.rasterizeSpheres(list);
      raster.finalize(true);
      std::vector<openvdb::Vec3s> points;
      std::vector<openvdb::Vec3I> tris;
      std::vector<openvdb::Vec4I> quads;
      openvdb::tools::volumeToMesh(*grid, points, tris, quads, 0.0, 0.0);
      return tris.size() + 2 * quads.size();
    };
  }
  return {};
}

/// Times the first call and the median of `repeats` later ones, with the page faults of each.
int time_calls(const std::string& mode, long n, const Particles& particles,
               const surface::SurfaceSettings& s, int repeats) {
  double splat_ms = 0, mesh_ms = 0;
  const std::function<std::size_t()> run = pipeline(mode, particles, s, splat_ms, mesh_ms);
  if (!run) {
    std::fprintf(stderr, "bench_surface: unknown mode '%s'\n", mode.c_str());
    return 2;
  }
  long f0 = faults();
  auto t0 = std::chrono::steady_clock::now();
  std::size_t triangles = run();
  const double first = ms_since(t0);
  const long first_faults = faults() - f0;
  long later_faults = 0;
  const double first_splat = splat_ms, first_mesh = mesh_ms;
  std::vector<double> ms;
  for (int k = 0; k < repeats; ++k) {
    f0 = faults();
    t0 = std::chrono::steady_clock::now();
    triangles = run();
    ms.push_back(ms_since(t0));
    later_faults = faults() - f0;
  }
  std::sort(ms.begin(), ms.end());
  const double median = ms.empty() ? first : ms[ms.size() / 2];
  std::printf("%s %ld %.2f %.2f %zu %ld %ld", mode.c_str(), n, first, median, triangles, first_faults, later_faults);
  if (mode == "spillway" || mode == "simple")
    std::printf(" %.2f %.2f %.2f %.2f", first_splat, first_mesh, splat_ms, mesh_ms);
  std::printf("\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && (std::strcmp(argv[1], "wide") == 0 || std::strcmp(argv[1], "wide-simple") == 0))
    return wide(std::strcmp(argv[1], "wide-simple") == 0);
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: bench_surface spillway|simple|plain|ptls|check PARTICLES [threads=2] [repeats=7], or "
                 "wide|wide-simple\n");
    return 2;
  }
  const std::string mode = argv[1];
  const long n = std::atol(argv[2]);
  const int threads = argc > 3 ? std::atoi(argv[3]) : 2;
  const int repeats = argc > 4 ? std::atoi(argv[4]) : 7;
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  std::array<int, 3> dims{};
  if (n == 20000)
    dims = {40, 25, 20};
  else if (n == 200000)
    dims = {100, 50, 40};
  else if (n == 1000000)
    dims = {200, 125, 40};
  else {
    std::fprintf(stderr, "bench_surface: PARTICLES is 20000, 200000 or 1000000\n");
    return 2;
  }
  const auto particles = slab(dims[0], dims[1], dims[2]);
  const auto s = settings();
  return mode == "check" ? check(n, *particles, s) : time_calls(mode, n, *particles, s, repeats);
}
