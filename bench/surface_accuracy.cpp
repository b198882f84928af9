// surface_accuracy: the surface accuracy study of docs/validation.md ("Surface accuracy
// against run time"). A sphere and a box of particles at rest on a cubic lattice
// (spacing d = 0.02 m, particle radius r = 0.01 m), meshed by MarchingCubes' library
// function (mesh_particles, iso 0.5, no smoothing) at every voxel size in {r/2, r, 2r}
// and kernel radius in {2r, 3r, 4r, 6r} with voxel <= kernel radius, against the
// analytic surface of the water the particles stand for. Prints CSV on stdout.
//
//   build/bin/surface_accuracy [threads=2] [repeats=5] > surface_accuracy.csv
//   (tools/surface_study.sh runs it, writes docs/data/ and plots)
//
// The true surface. A particle at lattice point x stands for the cell of side d centred
// at x (its rest volume d^3, the volume MarchingCubes' field gives it), so the water is
// the union of the cells:
//  - box: particles at -L/2 + (i + 1/2) d fill the box L = 0.40 x 0.30 x 0.20 m exactly
//    (20 x 15 x 10 cells): the true surface is that box, half a spacing beyond the outer
//    particle centres;
//  - sphere: the particles of the cell-centred lattice inside R0 = 0.20 m; the union of
//    their cells is a staircase, so the true surface is the sphere of the same volume,
//    radius R = (3 N d^3 / 4 pi)^(1/3) (the staircase's best smooth stand-in: it lies
//    within about d/2 of every cell corner).
// Errors: the mesh's enclosed volume against the true volume (%); the distance of every
// mesh vertex to the true surface (analytic: | |x| - R | for the sphere, the exact
// Euclidean distance to the box, inside or out), its mean, its maximum, and the mean
// signed distance (negative: the mesh lies inside, i.e. it shrinks the water).
// Time: the median over `repeats` runs of mesh_particles (splat + mesher) on `threads`
// threads, seconds.
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

#include "spillway/surface/density_grid.hpp"

namespace {

using namespace spillway;
constexpr double kR = 0.01;          // particle radius
constexpr double kSpacing = 2 * kR;  // d
constexpr double kSphereR0 = 0.20;   // lattice points inside this radius
constexpr double kBox[3] = {0.40, 0.30, 0.20};

struct Shape {
  std::string name;
  std::shared_ptr<Particles> particles;
  double volume;                                                 // true volume, m^3
  std::function<double(const std::array<double, 3>&)> distance;  // signed distance to the true surface
};

Shape sphere() {
  ParticlesBuilder b;
  std::uint64_t id = 0;
  const int n = static_cast<int>(std::ceil(kSphereR0 / kSpacing)) + 1;
  for (int i = -n; i < n; ++i)
    for (int j = -n; j < n; ++j)
      for (int k = -n; k < n; ++k) {
        const double x = (i + 0.5) * kSpacing, y = (j + 0.5) * kSpacing, z = (k + 0.5) * kSpacing;
        if (x * x + y * y + z * z < kSphereR0 * kSphereR0) b.add(id++, {x, y, z}, {0, 0, 0});
      }
  auto p = std::make_shared<Particles>(std::move(b).build());
  const double volume = static_cast<double>(p->size()) * std::pow(kSpacing, 3);
  const double radius = std::cbrt(3.0 * volume / (4.0 * std::numbers::pi));
  return {"sphere", p, volume,
          [radius](const std::array<double, 3>& x) { return std::hypot(x[0], x[1], x[2]) - radius; }};
}

Shape box() {
  ParticlesBuilder b;
  std::uint64_t id = 0;
  int n[3];
  for (int a = 0; a < 3; ++a) n[a] = static_cast<int>(std::lround(kBox[a] / kSpacing));
  for (int i = 0; i < n[0]; ++i)
    for (int j = 0; j < n[1]; ++j)
      for (int k = 0; k < n[2]; ++k)
        b.add(id++,
              {-kBox[0] / 2 + (i + 0.5) * kSpacing, -kBox[1] / 2 + (j + 0.5) * kSpacing,
               -kBox[2] / 2 + (k + 0.5) * kSpacing},
              {0, 0, 0});
  auto p = std::make_shared<Particles>(std::move(b).build());
  return {"box", p, kBox[0] * kBox[1] * kBox[2], [](const std::array<double, 3>& x) {
            double q[3], outside = 0.0, inside = -1e300;
            for (int a = 0; a < 3; ++a) {
              q[a] = std::fabs(x[a]) - kBox[a] / 2;
              outside += std::max(q[a], 0.0) * std::max(q[a], 0.0);
              inside = std::max(inside, q[a]);
            }
            return outside > 0.0 ? std::sqrt(outside) : inside;
          }};
}

}  // namespace

int main(int argc, char** argv) {
  const int threads = argc > 1 ? std::atoi(argv[1]) : 2;
  const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 5;
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const double voxels[] = {kR / 2, kR, 2 * kR};
  const double kernels[] = {2 * kR, 3 * kR, 4 * kR, 6 * kR};

  std::printf(
      "shape,particles,voxel_size,kernel_radius,volume_error_percent,mean_abs_distance,max_abs_distance,"
      "mean_signed_distance,vertices,triangles,open_edges,seconds\n");
  for (const Shape& shape : {sphere(), box()}) {
    for (double h : kernels) {
      for (double v : voxels) {
        if (v > h) continue;
        surface::SurfaceSettings s;
        s.kernel_radius = h;
        s.voxel_size = v;
        s.particle_spacing = kSpacing;
        s.iso = 0.5;
        std::vector<double> seconds;
        surface::SurfaceResult r;
        for (int k = 0; k < repeats; ++k) {
          const auto t0 = std::chrono::steady_clock::now();
          r = surface::mesh_particles(*shape.particles, s);
          seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        }
        std::sort(seconds.begin(), seconds.end());
        const auto& m = *r.mesh;
        double sum_abs = 0.0, sum = 0.0, worst = 0.0;
        for (std::size_t i = 0; i < m.vertex_count(); ++i) {
          const double d = shape.distance(m.absolute_vertex(i));
          sum_abs += std::fabs(d);
          sum += d;
          worst = std::max(worst, std::fabs(d));
        }
        const double n = static_cast<double>(std::max<std::size_t>(1, m.vertex_count()));
        std::printf("%s,%zu,%g,%g,%.4f,%.6g,%.6g,%.6g,%zu,%zu,%zu,%.6g\n", shape.name.c_str(), shape.particles->size(),
                    v, h, 100.0 * (m.signed_volume() / shape.volume - 1.0), sum_abs / n, worst, sum / n,
                    m.vertex_count(), m.triangle_count(), m.open_edges(), seconds[seconds.size() / 2]);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
