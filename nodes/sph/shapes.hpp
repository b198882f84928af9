// Boundary geometry sampled as shells of boundary particles (Akinci et al. 2012,
// "Versatile rigid-fluid coupling for incompressible SPH", ACM TOG 31(4)).
//
// The solver gives each boundary particle the volume psi_b = min(rho0 / sum_k W_bk,
// m), so a wall must be sampled as a shell at least a kernel support (two particle
// spacings) thick, or fluid particles near it see too little boundary. Every
// function here samples a band on the SOLID side of a surface, `layers * spacing`
// thick, on one cubic lattice:
//
//     x = origin + (i + 0.5) * spacing   (integer i, per axis)
//
// so that shells line up with fluid blocks sampled from the same origin: a box
// whose faces lie on origin + n * spacing puts boundary particles half a spacing
// outside its faces and fluid particles half a spacing inside them.
//
// Conventions, for every function below:
//  - lengths are metres, angles degrees; positions are returned as N*3
//    interleaved xyz doubles, in lattice raster order (z slowest, then y, then x),
//    so two calls with the same arguments return identical vectors;
//  - a signed distance `sdf` is positive inside the SOLID and negative in the
//    fluid; a lattice point p is sampled when 0 < sdf(p) <= layers * spacing;
//  - invalid input throws std::invalid_argument with a message that names the
//    shape and the bad value: a non-finite number, a non-positive size, spacing
//    <= 0, layers outside [1, 8], or more than `max_particles` samples (checked
//    while sampling, so no more than max_particles points are ever held).
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <vector>

#include "boundary.hpp"  // Aabb

namespace spillway::sph {

/// The cubic lattice boundary particles are placed on, and the shell thickness.
struct LatticeSpec {
  /// Lattice points are origin + (i + 0.5) * spacing per axis (metres).
  std::array<double, 3> origin{0.0, 0.0, 0.0};
  /// Particle spacing d in metres (> 0).
  double spacing = 0.02;
  /// Shell thickness in spacings, in [1, 8]; 2 is one kernel support of the solver.
  int layers = 2;
  /// The most samples a call may return; more throws std::invalid_argument.
  std::size_t max_particles = 50'000'000;
};

/// A signed distance in metres, positive inside the solid. Called concurrently
/// from several threads, so it must be safe to call that way (no shared mutable state).
using SignedDistance = std::function<double(const std::array<double, 3>&)>;

/// Samples every lattice point p inside `bounds` (inclusive) with
/// 0 < sdf(p) <= layers * spacing: the band on the solid side of the surface
/// sdf = 0. `sdf` need not be a true distance (it is evaluated at every lattice
/// point of `bounds`, nothing is skipped), but the band is only `layers * spacing`
/// thick where it is one. `bounds` also clips the band, which is how open ends
/// and open tops are made. Returns N*3 interleaved xyz in raster order.
/// Throws std::invalid_argument on an invalid lattice, non-finite or inverted
/// bounds, a lattice of more than 1e11 points in `bounds`, or more than
/// max_particles samples; rethrows what `sdf` throws.
std::vector<double> sample_solid_band(const SignedDistance& sdf, const Aabb& bounds, const LatticeSpec& lattice);

/// Boundary particles of a box container with an open top (+z up): the band
/// within layers * spacing (Euclidean) outside the fluid region `inner`
/// extended upwards, cut at z = inner.upper[2]: a floor below inner.lower[2]
/// and four walls outside the x and y faces, up to inner.upper[2]. Outer edges
/// and corners are rounded (points farther than the band from the fluid are
/// left out; they are beyond a kernel support from every fluid particle).
/// Returns N*3 xyz. Throws std::invalid_argument on a non-finite or empty
/// `inner` (upper <= lower on an axis) or an invalid lattice.
std::vector<double> sample_box_container_open_top(const Aabb& inner, const LatticeSpec& lattice);

/// Boundary particles of an open channel along +x: a floor below
/// inner.lower[2] and two side walls outside y = inner.lower[1] and
/// y = inner.upper[1], up to inner.upper[2], for x in [inner.lower[0],
/// inner.upper[0]]; open at both x ends and at the top. Returns N*3 xyz.
/// Throws std::invalid_argument on a non-finite or empty `inner` or an invalid lattice.
std::vector<double> sample_open_channel(const Aabb& inner, const LatticeSpec& lattice);

/// Boundary particles of a channel along +x whose floor steps down by `drop`
/// metres at x = ledge_x (a waterfall): the floor is at inner.lower[2] for
/// x < ledge_x and at inner.lower[2] - drop beyond, with the vertical step face
/// at x = ledge_x; the side walls reach from the lower floor of each part up to
/// inner.upper[2]. Open at both x ends and at the top. Returns N*3 xyz.
/// Throws std::invalid_argument on a non-finite or empty `inner`, ledge_x not
/// strictly inside (inner.lower[0], inner.upper[0]), drop <= 0 or non-finite,
/// or an invalid lattice.
std::vector<double> sample_ledge(const Aabb& inner, double ledge_x, double drop, const LatticeSpec& lattice);

/// Boundary particles of a straight pipe wall from `a` to `b`: the points at
/// distance in (radius, radius + layers * spacing] from the axis whose
/// projection onto the axis lies within the segment [a, b]. The fluid is
/// inside the radius; both ends are open (no caps). Returns N*3 xyz. Throws
/// std::invalid_argument on non-finite input, a != b violated (zero length),
/// radius <= 0, or an invalid lattice.
std::vector<double> sample_pipe(const std::array<double, 3>& a, const std::array<double, 3>& b, double radius,
                                const LatticeSpec& lattice);

/// Boundary particles of a pipe bent along a circular arc: the arc has centre
/// `centre`, lies in the plane normal to `axis`, radius `bend_radius`, starts at
/// centre + bend_radius * start_dir (start_dir projected onto that plane) and
/// sweeps `angle_degrees` counter-clockwise about `axis` (right-hand rule).
/// The shell is the points at distance in (radius, radius + layers * spacing]
/// from the arc whose angle about `axis` is within the sweep (the ends are open,
/// cut perpendicular to the arc). Returns N*3 xyz. Throws
/// std::invalid_argument on non-finite input, a zero `axis`, a start_dir
/// parallel to `axis`, radius <= 0, bend_radius <= radius, angle_degrees
/// outside (0, 360], or an invalid lattice.
std::vector<double> sample_curved_pipe(const std::array<double, 3>& centre, const std::array<double, 3>& axis,
                                       const std::array<double, 3>& start_dir, double bend_radius,
                                       double angle_degrees, double radius, const LatticeSpec& lattice);

/// Boundary particles of a solid box obstacle: the points inside `box` within
/// layers * spacing of its surface (a hollow shell; the core is not sampled).
/// Returns N*3 xyz. Throws std::invalid_argument on a non-finite or empty box
/// or an invalid lattice.
std::vector<double> sample_box_obstacle(const Aabb& box, const LatticeSpec& lattice);

/// Boundary particles of a solid sphere obstacle of centre `c` and radius `r`:
/// the points at distance in [r - layers * spacing, r) from `c`. Returns N*3 xyz.
/// Throws std::invalid_argument on non-finite input, r <= 0, or an invalid lattice.
std::vector<double> sample_sphere_obstacle(const std::array<double, 3>& c, double r, const LatticeSpec& lattice);

/// Boundary particles of a solid capped cylinder obstacle with axis from `a`
/// to `b` and radius `r`: the points inside it within layers * spacing of its
/// mantle or of either flat cap. Returns N*3 xyz. Throws std::invalid_argument
/// on non-finite input, a == b (zero length), r <= 0, or an invalid lattice.
std::vector<double> sample_cylinder_obstacle(const std::array<double, 3>& a, const std::array<double, 3>& b, double r,
                                             const LatticeSpec& lattice);

/// Whether p lies in the closed box: lower <= p <= upper on every axis (exact
/// comparisons). The SPHSolver's test for water inside a box obstacle.
bool box_contains(const Aabb& box, const std::array<double, 3>& p);

/// Whether p lies in the closed ball of centre `c` and radius `r`: |p - c|^2 <=
/// r^2, squares summed x, y, z. The SPHSolver's test for water inside a sphere obstacle.
bool sphere_contains(const std::array<double, 3>& c, double r, const std::array<double, 3>& p);

/// Whether p lies in the closed capped cylinder of axis a to b and radius r: its
/// projection t onto the unit axis within [0, |b - a|] and its squared distance
/// from the axis <= r^2. The SPHSolver's test for water inside a cylinder obstacle.
bool cylinder_contains(const std::array<double, 3>& a, const std::array<double, 3>& b, double r,
                       const std::array<double, 3>& p);

namespace detail {

/// The lattice index range [lo, hi] of the points inside [lower, upper] on each axis.
struct LatticeBox {
  std::array<long long, 3> lo{0, 0, 0};
  std::array<long long, 3> hi{-1, -1, -1};
  bool empty() const { return hi[0] < lo[0] || hi[1] < lo[1] || hi[2] < lo[2]; }
  /// Number of lattice points as a double (no overflow).
  double count() const;
};

/// Checks a LatticeSpec; `what` names the shape in the message.
void check_lattice(const LatticeSpec& lattice, const char* what);

/// The lattice points of `lattice` inside `bounds` (inclusive, with a tolerance of
/// 1e-9 spacings). Throws std::invalid_argument on non-finite or inverted bounds.
LatticeBox lattice_box(const Aabb& bounds, const LatticeSpec& lattice, const char* what);

/// The lattice point of indices (i, j, k).
inline std::array<double, 3> lattice_point(const LatticeSpec& l, long long i, long long j, long long k) {
  return {l.origin[0] + (static_cast<double>(i) + 0.5) * l.spacing,
          l.origin[1] + (static_cast<double>(j) + 0.5) * l.spacing,
          l.origin[2] + (static_cast<double>(k) + 0.5) * l.spacing};
}

/// The band sampler shared by the primitives and the mesh sampler. For each
/// lattice point p of `box` in raster order it keeps p when keep(p) is true.
/// When `cull` is given it is called once per block of 8^3 lattice points with
/// the block's centre and half-diagonal (metres); a false return skips the
/// block (keep() is then not called for its points). The z layers run in
/// parallel (oneTBB); the output order is deterministic. Throws
/// std::invalid_argument "<what>: more than max_particles ..." as soon as the
/// count passes lattice.max_particles.
std::vector<double> sample_lattice_filtered(const LatticeBox& box, const LatticeSpec& lattice,
                                            const std::function<bool(const std::array<double, 3>&)>& keep,
                                            const std::function<bool(const std::array<double, 3>&, double)>& cull,
                                            const char* what);

}  // namespace detail

}  // namespace spillway::sph
