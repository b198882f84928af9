// Boundary shells (nodes/sph/shapes.hpp) and mesh boundaries (nodes/sph/mesh_boundary.hpp).
//
// Every primitive is checked against the test's own formula for its solid side:
// each returned point is a lattice point on the solid side within the band, and
// a brute-force scan of the lattice with that formula finds exactly the same
// points (so block culling drops nothing). Points within 1e-9 m of a decision
// boundary of the test's formula may go either way.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "spillway/sph/mesh_boundary.hpp"
#include "spillway/sph/shapes.hpp"
#include "test_util.hpp"

namespace sph = spillway::sph;
using V3 = std::array<double, 3>;
using Index = std::tuple<long long, long long, long long>;

namespace {

constexpr double kEps = 1e-9;

double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double len(const V3& a) { return std::sqrt(dot(a, a)); }
V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

std::vector<V3> as_points(const std::vector<double>& xyz) {
  EXPECT_EQ(xyz.size() % 3, 0u);
  std::vector<V3> out(xyz.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
  return out;
}

sph::LatticeSpec lattice(double spacing, int layers = 2, V3 origin = {0, 0, 0}) {
  sph::LatticeSpec l;
  l.origin = origin;
  l.spacing = spacing;
  l.layers = layers;
  return l;
}

/// The lattice indices of p; fails the test when p is not a lattice point.
Index index_of(const V3& p, const sph::LatticeSpec& l) {
  std::array<long long, 3> ijk{};
  for (int a = 0; a < 3; ++a) {
    const double f = (p[a] - l.origin[a]) / l.spacing - 0.5;
    const double r = std::round(f);
    EXPECT_NEAR(f, r, 1e-7) << "not a lattice point: axis " << a << " value " << p[a];
    ijk[a] = static_cast<long long>(r);
  }
  return {ijk[0], ijk[1], ijk[2]};
}

/// A classification by the test's own formula: in the band, out of it, or too
/// close to call (within kEps of a decision boundary).
enum class Class { in, out, borderline };

/// In when lo < value <= hi, with the borderline cases around lo and hi.
Class in_half_open(double value, double lo, double hi) {
  if (std::abs(value - lo) < kEps || std::abs(value - hi) < kEps) return Class::borderline;
  return value > lo && value <= hi ? Class::in : Class::out;
}

/// In when lo <= value <= hi, with the borderline cases around lo and hi.
Class in_closed(double value, double lo, double hi) {
  if (std::abs(value - lo) < kEps || std::abs(value - hi) < kEps) return Class::borderline;
  return value >= lo && value <= hi ? Class::in : Class::out;
}

Class both(Class a, Class b) {
  if (a == Class::out || b == Class::out) return Class::out;
  if (a == Class::borderline || b == Class::borderline) return Class::borderline;
  return Class::in;
}

/// Checks `xyz` against `classify` over the lattice points in [lo, hi]: every
/// returned point is a lattice point classified in (or borderline) and inside the
/// scan box, and every point classified in was returned. Returns the point count.
std::size_t expect_band(const std::vector<double>& xyz, const sph::LatticeSpec& l, const V3& lo, const V3& hi,
                        const std::function<Class(const V3&)>& classify) {
  const auto pts = as_points(xyz);
  std::set<Index> got;
  for (const V3& p : pts) {
    for (int a = 0; a < 3; ++a) {
      EXPECT_GE(p[a], lo[a]) << "outside the test's scan box";
      EXPECT_LE(p[a], hi[a]) << "outside the test's scan box";
    }
    const Class c = classify(p);
    EXPECT_NE(c, Class::out) << "point (" << p[0] << ", " << p[1] << ", " << p[2] << ") is not in the solid band";
    EXPECT_TRUE(got.insert(index_of(p, l)).second) << "duplicate point";
  }
  std::size_t expected = 0, missing = 0;
  std::array<long long, 3> ilo{}, ihi{};
  for (int a = 0; a < 3; ++a) {
    ilo[a] = static_cast<long long>(std::floor((lo[a] - l.origin[a]) / l.spacing - 0.5)) - 1;
    ihi[a] = static_cast<long long>(std::ceil((hi[a] - l.origin[a]) / l.spacing - 0.5)) + 1;
  }
  for (long long k = ilo[2]; k <= ihi[2]; ++k) {
    for (long long j = ilo[1]; j <= ihi[1]; ++j) {
      for (long long i = ilo[0]; i <= ihi[0]; ++i) {
        const V3 p{l.origin[0] + (i + 0.5) * l.spacing, l.origin[1] + (j + 0.5) * l.spacing,
                   l.origin[2] + (k + 0.5) * l.spacing};
        if (classify(p) != Class::in) continue;
        ++expected;
        if (!got.count({i, j, k})) ++missing;
      }
    }
  }
  EXPECT_EQ(missing, 0u) << "lattice points in the band that were not returned";
  EXPECT_GT(expected, 0u);
  return pts.size();
}

/// Raster order: z slowest, then y, then x.
void expect_raster_order(const std::vector<double>& xyz) {
  const auto pts = as_points(xyz);
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const auto key = [](const V3& p) { return std::make_tuple(p[2], p[1], p[0]); };
    ASSERT_LT(key(pts[i - 1]), key(pts[i])) << "at point " << i;
  }
}

/// The message of the std::invalid_argument that f throws ("" and a failure if none).
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw something other than std::invalid_argument: " << e.what();
    return {};
  }
  ADD_FAILURE() << "did not throw";
  return {};
}

#define EXPECT_CONTAINS(msg, text) \
  EXPECT_NE(std::string(msg).find(text), std::string::npos) << "message: " << (msg) << "\nexpected: " << (text)

double clamp(double x, double lo, double hi) { return std::min(std::max(x, lo), hi); }

}  // namespace

// ---------------------------------------------------------------------------
// The generic band sampler.

TEST(SolidBand, HalfSpaceGivesExactlyLayersOfPoints) {
  const auto l = lattice(0.1, 2);
  // Solid below z = 0.3: the band is z in [0.1, 0.3) -> lattice z = 0.15, 0.25.
  const auto xyz = sph::sample_solid_band([](const V3& p) { return 0.3 - p[2]; }, {{0, 0, 0}, {1, 1, 1}}, l);
  const auto pts = as_points(xyz);
  EXPECT_EQ(pts.size(), 10u * 10u * 2u);
  for (const V3& p : pts) {
    EXPECT_TRUE(std::abs(p[2] - 0.15) < 1e-12 || std::abs(p[2] - 0.25) < 1e-12) << p[2];
  }
  expect_raster_order(xyz);
}

TEST(SolidBand, EvaluatesEveryPointEvenForAnSdfThatIsNotADistance) {
  const auto l = lattice(0.1, 2);
  // sdf scaled down 1000x: every point below z = 0.3 has 0 < sdf <= 0.2.
  const auto xyz = sph::sample_solid_band([](const V3& p) { return 1e-3 * (0.3 - p[2]); }, {{0, 0, 0}, {1, 1, 1}}, l);
  EXPECT_EQ(xyz.size() / 3, 10u * 10u * 3u);
}

TEST(SolidBand, BoundsAreInclusiveAndClip) {
  const auto l = lattice(0.1, 1);
  // Bounds exactly on lattice points x = 0.05 and 0.25: 3 columns in x, 1 in y.
  const auto xyz = sph::sample_solid_band([](const V3& p) { return 0.1 - p[2]; }, {{0.05, 0.05, 0}, {0.25, 0.05, 1}}, l);
  EXPECT_EQ(xyz.size() / 3, 3u);
}

TEST(SolidBand, Errors) {
  const auto sdf = [](const V3& p) { return -p[2]; };
  auto l = lattice(0.0);
  EXPECT_CONTAINS(error_of([&] { sph::sample_solid_band(sdf, {{0, 0, 0}, {1, 1, 1}}, l); }), "spacing");
  l = lattice(0.1);
  EXPECT_CONTAINS(error_of([&] { sph::sample_solid_band(sdf, {{0, 0, 0}, {1, -1, 1}}, l); }), "upper >= lower");
  EXPECT_CONTAINS(error_of([&] { sph::sample_solid_band({}, {{0, 0, 0}, {1, 1, 1}}, l); }), "no signed distance");
  l.max_particles = 5;
  EXPECT_CONTAINS(error_of([&] { sph::sample_solid_band([](const V3&) { return 0.1; }, {{0, 0, 0}, {1, 1, 1}}, l); }),
                  "more than max_particles = 5");
}

// ---------------------------------------------------------------------------
// Containers.

TEST(BoxContainer, ShellOutsideTheFluidWithOpenTop) {
  const sph::Aabb inner{{0, 0, 0}, {1.0, 0.6, 0.8}};
  const auto l = lattice(0.1, 2);
  const double band = 0.2;
  const auto xyz = sph::sample_box_container_open_top(inner, l);
  // Test formula: distance to the fluid region (inner box extended upwards) by clamping.
  const auto classify = [&](const V3& p) {
    const V3 q{clamp(p[0], 0, 1.0), clamp(p[1], 0, 0.6), std::max(p[2], 0.0)};
    return both(in_half_open(len(sub(p, q)), 0.0, band), in_closed(p[2], -1e9, 0.8));  // open top at z = 0.8
  };
  const std::size_t n = expect_band(xyz, l, {-0.3, -0.3, -0.3}, {1.3, 0.9, 1.2}, classify);
  EXPECT_GT(n, 0u);
  double min_x = 1e9, max_x = -1e9, min_y = 1e9, max_y = -1e9, min_z = 1e9, max_z = -1e9;
  for (const V3& p : as_points(xyz)) {
    EXPECT_FALSE(p[0] > 0 && p[0] < 1.0 && p[1] > 0 && p[1] < 0.6 && p[2] > 0) << "inside the fluid";
    min_x = std::min(min_x, p[0]), max_x = std::max(max_x, p[0]);
    min_y = std::min(min_y, p[1]), max_y = std::max(max_y, p[1]);
    min_z = std::min(min_z, p[2]), max_z = std::max(max_z, p[2]);
  }
  // The outermost layer is at 1.5 spacings outside each face, none beyond; the top is open.
  EXPECT_NEAR(min_x, -0.15, 1e-12);
  EXPECT_NEAR(max_x, 1.15, 1e-12);
  EXPECT_NEAR(min_y, -0.15, 1e-12);
  EXPECT_NEAR(max_y, 0.75, 1e-12);
  EXPECT_NEAR(min_z, -0.15, 1e-12);
  EXPECT_NEAR(max_z, 0.75, 1e-12);  // the last lattice z below the top at 0.8
  expect_raster_order(xyz);
  EXPECT_EQ(xyz, sph::sample_box_container_open_top(inner, l));  // deterministic
}

TEST(BoxContainer, ThicknessFollowsLayers) {
  const sph::Aabb inner{{0, 0, 0}, {0.5, 0.5, 0.5}};
  for (int layers : {1, 3}) {
    const auto pts = as_points(sph::sample_box_container_open_top(inner, lattice(0.1, layers)));
    double min_z = 1e9;
    for (const V3& p : pts) min_z = std::min(min_z, p[2]);
    EXPECT_NEAR(min_z, -(layers - 0.5) * 0.1, 1e-12) << layers;
  }
}

TEST(OpenChannel, FloorAndSideWallsOpenAtTheEnds) {
  const sph::Aabb inner{{0, 0, 0}, {2.0, 0.5, 0.4}};
  const auto l = lattice(0.05, 2, {0.0, 0.0, 0.0});
  const double band = 0.1;
  const auto xyz = sph::sample_open_channel(inner, l);
  const auto classify = [&](const V3& p) {
    const double dy = p[1] - clamp(p[1], 0, 0.5), dz = p[2] - std::max(p[2], 0.0);
    Class c = in_half_open(std::sqrt(dy * dy + dz * dz), 0.0, band);
    c = both(c, in_closed(p[0], 0.0, 2.0));       // open x ends
    return both(c, in_closed(p[2], -1e9, 0.4));  // up to the top
  };
  expect_band(xyz, l, {-0.2, -0.2, -0.2}, {2.2, 0.7, 0.6}, classify);
  bool floor = false, wall_lo = false, wall_hi = false;
  for (const V3& p : as_points(xyz)) {
    EXPECT_FALSE(p[1] > 0 && p[1] < 0.5 && p[2] > 0) << "inside the fluid";
    floor |= p[2] < 0 && p[1] > 0 && p[1] < 0.5;
    wall_lo |= p[1] < 0 && p[2] > 0.3;
    wall_hi |= p[1] > 0.5 && p[2] > 0.3;
  }
  EXPECT_TRUE(floor && wall_lo && wall_hi);
  EXPECT_EQ(xyz, sph::sample_open_channel(inner, l));
}

TEST(Ledge, FloorStepsDownAtTheLedge) {
  const sph::Aabb inner{{0, 0, 0}, {2.0, 0.5, 0.6}};
  const double ledge_x = 1.0, drop = 0.3, band = 0.1;
  const auto l = lattice(0.05, 2);
  const auto xyz = sph::sample_ledge(inner, ledge_x, drop, l);
  const auto classify = [&](const V3& p) {
    const double y = clamp(p[1], 0, 0.5);
    const V3 q1{std::min(p[0], ledge_x), y, std::max(p[2], 0.0)};     // nearest upstream fluid point
    const V3 q2{std::max(p[0], ledge_x), y, std::max(p[2], -drop)};   // nearest downstream fluid point
    Class c = in_half_open(std::min(len(sub(p, q1)), len(sub(p, q2))), 0.0, band);
    c = both(c, in_closed(p[0], 0.0, 2.0));
    return both(c, in_closed(p[2], -1e9, 0.6));
  };
  expect_band(xyz, l, {-0.2, -0.2, -0.6}, {2.2, 0.7, 0.8}, classify);
  bool upper_floor = false, lower_floor = false, step_face = false, deep_wall = false;
  for (const V3& p : as_points(xyz)) {
    const bool in_fluid = p[1] > 0 && p[1] < 0.5 && ((p[0] < ledge_x && p[2] > 0) || (p[0] > ledge_x && p[2] > -drop));
    EXPECT_FALSE(in_fluid) << "inside the fluid at (" << p[0] << ", " << p[1] << ", " << p[2] << ")";
    upper_floor |= p[0] < ledge_x - band && p[2] < 0 && p[2] > -band;
    lower_floor |= p[0] > ledge_x && p[2] < -drop;
    step_face |= p[0] < ledge_x && p[0] > ledge_x - band && p[2] < -band && p[2] > -drop;
    deep_wall |= p[0] > ledge_x && p[1] < 0 && p[2] < -0.2;
  }
  EXPECT_TRUE(upper_floor);
  EXPECT_TRUE(lower_floor);
  EXPECT_TRUE(step_face);
  EXPECT_TRUE(deep_wall);
  EXPECT_EQ(xyz, sph::sample_ledge(inner, ledge_x, drop, l));
}

// ---------------------------------------------------------------------------
// Pipes.

TEST(Pipe, ShellOutsideTheRadiusOpenEnds) {
  const V3 a{0.1, 0.2, 0.3}, b{1.2, 0.9, 0.5};
  const double r = 0.15;
  const auto l = lattice(0.05, 2, {0.01, 0.02, 0.03});
  const double band = 0.1;
  const auto xyz = sph::sample_pipe(a, b, r, l);
  const double length = len(sub(b, a));
  const V3 u{(b[0] - a[0]) / length, (b[1] - a[1]) / length, (b[2] - a[2]) / length};
  const auto classify = [&](const V3& p) {
    const V3 q = sub(p, a);
    const double radial = len(cross(q, u));  // distance from the axis line
    const double t = dot(q, u);
    return both(in_half_open(radial, r, r + band), in_closed(t, 0.0, length));
  };
  expect_band(xyz, l, {-0.4, -0.3, -0.2}, {1.7, 1.4, 1.0}, classify);
  for (const V3& p : as_points(xyz)) {
    const double radial = len(cross(sub(p, a), u));
    EXPECT_GT(radial, r);
    EXPECT_LE(radial, r + band + 1e-12);
    const double t = dot(sub(p, a), u);
    EXPECT_GE(t, 0.0);
    EXPECT_LE(t, length);
  }
  EXPECT_EQ(xyz, sph::sample_pipe(a, b, r, l));
}

TEST(CurvedPipe, ShellAroundTheArc) {
  const V3 c{0, 0, 0}, axis{0, 0, 1}, start{1, 0, 0};
  const double R = 0.5, r = 0.1, angle = 90.0, band = 0.05;
  const auto l = lattice(0.025, 2);
  const auto xyz = sph::sample_curved_pipe(c, axis, start, R, angle, r, l);
  // Test formula: the distance to a fine polyline along the arc.
  constexpr int kSegments = 4000;
  std::vector<V3> arc(kSegments + 1);
  for (int s = 0; s <= kSegments; ++s) {
    const double phi = angle * std::numbers::pi / 180.0 * s / kSegments;
    arc[s] = {R * std::cos(phi), R * std::sin(phi), 0.0};
  }
  const auto arc_distance = [&](const V3& p) {
    double best = 1e9;
    for (int s = 0; s < kSegments; ++s) {
      const V3 e = sub(arc[s + 1], arc[s]);
      const double t = clamp(dot(sub(p, arc[s]), e) / dot(e, e), 0.0, 1.0);
      best = std::min(best, len(sub(p, {arc[s][0] + t * e[0], arc[s][1] + t * e[1], arc[s][2] + t * e[2]})));
    }
    return best;
  };
  const auto pts = as_points(xyz);
  ASSERT_GT(pts.size(), 0u);
  for (const V3& p : pts) {
    const double dist = arc_distance(p);
    EXPECT_GT(dist, r - 1e-6);
    EXPECT_LE(dist, r + band + 1e-6);
    EXPECT_GE(p[0], -1e-12);  // within the sweep from +x to +y: open ends, nothing beyond them
    EXPECT_GE(p[1], -1e-12);
  }
  // Completeness with an exact formula of its own: the angle by acos, the distance to the circle.
  const auto classify = [&](const V3& p) {
    const double rho = std::hypot(p[0], p[1]);
    const double phi = p[1] >= 0 ? std::acos(p[0] / rho) : 2 * std::numbers::pi - std::acos(p[0] / rho);
    const Class in_sweep = in_closed(phi, 0.0, std::numbers::pi / 2);
    return both(in_half_open(std::hypot(rho - R, p[2]), r, r + band), in_sweep);
  };
  expect_band(xyz, l, {-0.2, -0.2, -0.2}, {0.7, 0.7, 0.2}, classify);
  EXPECT_EQ(xyz, sph::sample_curved_pipe(c, axis, start, R, angle, r, l));
}

TEST(CurvedPipe, TiltedAxisAndFullCircle) {
  const V3 c{0.1, -0.2, 0.3}, axis{1, 1, 0}, start{0, 0, 2};
  const auto l = lattice(0.04, 2);
  const auto pts = as_points(sph::sample_curved_pipe(c, axis, start, 0.4, 360.0, 0.08, l));
  ASSERT_GT(pts.size(), 0u);
  const V3 n{1 / std::sqrt(2.0), 1 / std::sqrt(2.0), 0};
  for (const V3& p : pts) {
    const V3 q = sub(p, c);
    const double h = dot(q, n);
    const double rho = len(cross(q, n));
    const double dist = std::hypot(rho - 0.4, h);
    EXPECT_GT(dist, 0.08);
    EXPECT_LE(dist, 0.08 + 0.08 + 1e-12);
  }
}

// ---------------------------------------------------------------------------
// Obstacles.

TEST(BoxObstacle, HollowShellInside) {
  const sph::Aabb box{{0.2, 0.1, 0.0}, {1.1, 0.7, 0.5}};
  const auto l = lattice(0.1, 2);
  const auto xyz = sph::sample_box_obstacle(box, l);
  const auto classify = [&](const V3& p) {
    double inside = 1e9;
    for (int a = 0; a < 3; ++a) inside = std::min({inside, p[a] - box.lower[a], box.upper[a] - p[a]});
    return in_half_open(inside, 0.0, 0.2);
  };
  expect_band(xyz, l, {0.0, -0.1, -0.2}, {1.3, 0.9, 0.7}, classify);
  EXPECT_EQ(xyz, sph::sample_box_obstacle(box, l));
  // A box at most 4 spacings thick is sampled solid: 9 x 6 x 5 lattice points minus the core.
  EXPECT_EQ(xyz.size() / 3, 9u * 6u * 5u - 5u * 2u * 1u);
}

TEST(SphereObstacle, ShellInsideTheSurface) {
  const V3 c{0.3, 0.2, 0.1};
  const double r = 0.4;
  const auto l = lattice(0.05, 2);
  const auto xyz = sph::sample_sphere_obstacle(c, r, l);
  const auto classify = [&](const V3& p) { return in_half_open(r - len(sub(p, c)), 0.0, 0.1); };
  expect_band(xyz, l, {-0.2, -0.3, -0.4}, {0.8, 0.7, 0.6}, classify);
  for (const V3& p : as_points(xyz)) {
    EXPECT_LT(len(sub(p, c)), r);
    EXPECT_GE(len(sub(p, c)), r - 0.1 - 1e-12);
  }
  EXPECT_EQ(xyz, sph::sample_sphere_obstacle(c, r, l));
}

TEST(CylinderObstacle, CappedShellInside) {
  const V3 a{0, 0, 0}, b{0.3, 0.4, 0.6};
  const double r = 0.2, band = 0.1;
  const auto l = lattice(0.05, 2, {0.013, 0.007, 0.021});
  const auto xyz = sph::sample_cylinder_obstacle(a, b, r, l);
  const double length = len(b);
  const V3 u{b[0] / length, b[1] / length, b[2] / length};
  const auto classify = [&](const V3& p) {
    const double t = dot(p, u), radial = len(cross(p, u));
    return in_half_open(std::min({r - radial, t, length - t}), 0.0, band);
  };
  expect_band(xyz, l, {-0.3, -0.3, -0.3}, {0.6, 0.7, 0.9}, classify);
  bool cap_a = false, cap_b = false, mantle = false;
  for (const V3& p : as_points(xyz)) {
    const double t = dot(p, u), radial = len(cross(p, u));
    cap_a |= t < band && radial < r - band;
    cap_b |= t > length - band && radial < r - band;
    mantle |= radial > r - band && t > band && t < length - band;
  }
  EXPECT_TRUE(cap_a && cap_b && mantle);
  EXPECT_EQ(xyz, sph::sample_cylinder_obstacle(a, b, r, l));
}

// ---------------------------------------------------------------------------
// Errors of the primitives.

TEST(ShapeErrors, InvalidInputNamesTheShapeAndTheValue) {
  const sph::Aabb box{{0, 0, 0}, {1, 1, 1}};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto l = lattice(0.0);
  std::string msg = error_of([&] { sph::sample_box_container_open_top(box, l); });
  EXPECT_CONTAINS(msg, "box container");
  EXPECT_CONTAINS(msg, "spacing must be positive and finite (got 0)");
  l = lattice(-0.1);
  EXPECT_CONTAINS(error_of([&] { sph::sample_sphere_obstacle({0, 0, 0}, 1, l); }), "spacing");
  l = lattice(nan);
  EXPECT_CONTAINS(error_of([&] { sph::sample_box_obstacle(box, l); }), "spacing");
  l = lattice(0.1, 0);
  EXPECT_CONTAINS(error_of([&] { sph::sample_open_channel(box, l); }), "layers must be in [1, 8] (got 0)");
  l = lattice(0.1, 9);
  EXPECT_CONTAINS(error_of([&] { sph::sample_open_channel(box, l); }), "layers must be in [1, 8] (got 9)");
  l = lattice(0.1, 2, {nan, 0, 0});
  EXPECT_CONTAINS(error_of([&] { sph::sample_box_obstacle(box, l); }), "lattice origin must be finite");
  l = lattice(0.1);

  msg = error_of([&] { sph::sample_pipe({0, 0, 0}, {1, 0, 0}, -0.1, l); });
  EXPECT_CONTAINS(msg, "pipe: radius must be positive and finite (got -0.1)");
  EXPECT_CONTAINS(error_of([&] { sph::sample_pipe({0, 0, 0}, {0, 0, 0}, 0.1, l); }), "must differ");
  EXPECT_CONTAINS(error_of([&] { sph::sample_pipe({0, nan, 0}, {1, 0, 0}, 0.1, l); }), "end a must be finite");
  EXPECT_CONTAINS(error_of([&] { sph::sample_sphere_obstacle({0, 0, 0}, -1.0, l); }), "sphere obstacle: radius");
  EXPECT_CONTAINS(error_of([&] { sph::sample_sphere_obstacle({nan, 0, 0}, 1.0, l); }), "centre must be finite");
  EXPECT_CONTAINS(error_of([&] { sph::sample_cylinder_obstacle({0, 0, 0}, {0, 0, 1}, 0.0, l); }),
                  "cylinder obstacle: radius");

  msg = error_of([&] { sph::sample_curved_pipe({0, 0, 0}, {0, 0, 1}, {1, 0, 0}, 0.1, 90, 0.1, l); });
  EXPECT_CONTAINS(msg, "curved pipe");
  EXPECT_CONTAINS(msg, "bend_radius must be greater than the pipe radius (got bend_radius 0.1, radius 0.1)");
  EXPECT_CONTAINS(error_of([&] { sph::sample_curved_pipe({0, 0, 0}, {0, 0, 1}, {1, 0, 0}, 0.05, 90, 0.1, l); }),
                  "bend_radius must be greater");
  EXPECT_CONTAINS(error_of([&] { sph::sample_curved_pipe({0, 0, 0}, {0, 0, 1}, {0, 0, 3}, 1, 90, 0.1, l); }),
                  "must not be parallel");
  EXPECT_CONTAINS(error_of([&] { sph::sample_curved_pipe({0, 0, 0}, {0, 0, 0}, {1, 0, 0}, 1, 90, 0.1, l); }),
                  "axis must be non-zero");
  EXPECT_CONTAINS(error_of([&] { sph::sample_curved_pipe({0, 0, 0}, {0, 0, 1}, {1, 0, 0}, 1, 400, 0.1, l); }),
                  "angle_degrees must be in (0, 360] (got 400)");
  EXPECT_CONTAINS(error_of([&] { sph::sample_curved_pipe({0, 0, 0}, {0, 0, 1}, {1, 0, 0}, 1, nan, 0.1, l); }),
                  "angle_degrees must be finite");

  msg = error_of([&] { sph::sample_box_container_open_top({{0, 0, 0}, {1, nan, 1}}, l); });
  EXPECT_CONTAINS(msg, "box container: inner box must be finite");
  EXPECT_CONTAINS(error_of([&] { sph::sample_box_obstacle({{0, 0, 0}, {1, 0, 1}}, l); }),
                  "box must have upper > lower");
  EXPECT_CONTAINS(error_of([&] { sph::sample_ledge(box, 1.5, 0.2, l); }), "ledge_x must lie strictly between");
  EXPECT_CONTAINS(error_of([&] { sph::sample_ledge(box, 0.5, 0.0, l); }), "ledge: drop must be positive");

  l.max_particles = 100;
  msg = error_of([&] { sph::sample_box_container_open_top(box, l); });
  EXPECT_CONTAINS(msg, "box container: more than max_particles = 100");
  EXPECT_CONTAINS(error_of([&] { sph::sample_sphere_obstacle({0, 0, 0}, 1.0, l); }), "more than max_particles");
  l = lattice(1e-9);
  EXPECT_CONTAINS(error_of([&] { sph::sample_box_obstacle(box, l); }), "more than 1e11");
}

// ---------------------------------------------------------------------------
// Meshes.

namespace {

std::string mesh_path(const std::string& name) {
  return (spillway::testing::source_dir() / "tests" / "data" / "meshes" / name).string();
}

sph::MeshBoundaryOptions mesh_options(const std::string& path, sph::MeshRole role, const sph::LatticeSpec& l) {
  sph::MeshBoundaryOptions o;
  o.path = path;
  o.role = role;
  o.lattice = l;
  return o;
}

/// The unit cube as a binary little-endian PLY; `nan_vertex` puts a NaN in vertex 6.
void write_binary_ply_cube(const std::filesystem::path& file, bool nan_vertex) {
  std::ofstream out(file, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
         "property float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n";
  const float v[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  for (int i = 0; i < 8; ++i) {
    for (int a = 0; a < 3; ++a) {
      const float x = nan_vertex && i == 6 && a == 1 ? std::numeric_limits<float>::quiet_NaN() : v[i][a];
      out.write(reinterpret_cast<const char*>(&x), sizeof x);
    }
  }
  const std::int32_t f[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 4, 7, 3}, {1, 2, 6, 5}};
  for (const auto& face : f) {
    const unsigned char n = 4;
    out.write(reinterpret_cast<const char*>(&n), 1);
    out.write(reinterpret_cast<const char*>(face), sizeof face);
  }
}

}  // namespace

TEST(MeshBoundary, CubeObstacleMatchesTheBoxObstacleExactly) {
  for (const V3 origin : {V3{0, 0, 0}, V3{0.03, -0.02, 0.01}}) {
    const auto l = lattice(0.1, 2, origin);
    const auto mesh = sph::sample_mesh_boundary(mesh_options(mesh_path("cube.obj"), sph::MeshRole::obstacle, l));
    const auto box = sph::sample_box_obstacle({{0, 0, 0}, {1, 1, 1}}, l);
    EXPECT_GT(box.size(), 0u);
    EXPECT_EQ(mesh, box) << "origin " << origin[0];  // same points, same (raster) order
  }
}

TEST(MeshBoundary, ScaleAndTranslatePlaceTheMesh) {
  const auto l = lattice(0.1, 3);
  auto o = mesh_options(mesh_path("cube.obj"), sph::MeshRole::obstacle, l);
  o.scale = 2.0;
  o.translate = {0.5, 0.0, -1.0};
  const auto info = sph::inspect_mesh(o);
  EXPECT_EQ(info.bounds.lower, (V3{0.5, 0.0, -1.0}));
  EXPECT_EQ(info.bounds.upper, (V3{2.5, 2.0, 1.0}));
  EXPECT_EQ(sph::sample_mesh_boundary(o), sph::sample_box_obstacle({{0.5, 0, -1}, {2.5, 2, 1}}, l));
}

TEST(MeshBoundary, CubeContainerIsOutsideOnly) {
  const auto l = lattice(0.1, 2, {0.02, 0.0, -0.03});
  const auto o = mesh_options(mesh_path("cube.obj"), sph::MeshRole::container, l);
  const auto xyz = sph::sample_mesh_boundary(o);
  const auto classify = [&](const V3& p) {
    const V3 q{clamp(p[0], 0, 1), clamp(p[1], 0, 1), clamp(p[2], 0, 1)};
    return in_half_open(len(sub(p, q)), 0.0, 0.2);  // outside (distance > 0) within the band
  };
  expect_band(xyz, l, {-0.4, -0.4, -0.4}, {1.4, 1.4, 1.4}, classify);
  for (const V3& p : as_points(xyz)) {
    EXPECT_FALSE(p[0] > 0 && p[0] < 1 && p[1] > 0 && p[1] < 1 && p[2] > 0 && p[2] < 1) << "inside the cube";
  }
  expect_raster_order(xyz);
  EXPECT_EQ(xyz, sph::sample_mesh_boundary(o));  // deterministic
}

TEST(MeshBoundary, IcosahedronObstacleAgainstItsFacePlanes) {
  const auto l = lattice(0.05, 2, {0.011, 0.017, 0.005});
  const auto o = mesh_options(mesh_path("icosahedron.off"), sph::MeshRole::obstacle, l);
  const auto info = sph::inspect_mesh(o);
  EXPECT_EQ(info.vertices, 12u);
  EXPECT_EQ(info.faces, 20u);
  EXPECT_TRUE(info.closed);
  // The face planes, from the file read independently: inside a convex polytope, the
  // distance to the surface is the smallest distance to a face plane.
  std::ifstream in(o.path);
  std::string line;
  std::getline(in, line);  // OFF
  std::getline(in, line);  // comment
  int nv = 0, nf = 0, ne = 0;
  in >> nv >> nf >> ne;
  std::vector<V3> v(nv);
  for (auto& p : v) in >> p[0] >> p[1] >> p[2];
  std::vector<std::pair<V3, double>> planes;  // outward unit normal, offset
  for (int f = 0; f < nf; ++f) {
    int n = 0, a = 0, b = 0, c = 0;
    in >> n >> a >> b >> c;
    V3 nrm = cross(sub(v[b], v[a]), sub(v[c], v[a]));
    const double s = len(nrm);
    nrm = {nrm[0] / s, nrm[1] / s, nrm[2] / s};
    planes.push_back({nrm, dot(nrm, v[a])});
  }
  ASSERT_EQ(planes.size(), 20u);
  const auto classify = [&](const V3& p) {
    double inside = 1e9;
    for (const auto& [nrm, off] : planes) inside = std::min(inside, off - dot(nrm, p));
    return in_half_open(inside, 0.0, 0.1);
  };
  expect_band(sph::sample_mesh_boundary(o), l, {-1.1, -1.1, -1.1}, {1.1, 1.1, 1.1}, classify);
}

TEST(MeshBoundary, ObjPlyOffAndBinaryPlyLoadTheSameCube) {
  const auto l = lattice(0.1, 2);
  spillway::testing::TempDir tmp;
  const auto binary = (tmp / "cube_binary.PLY").string();  // upper-case extension too
  write_binary_ply_cube(binary, false);
  const auto ref = sph::sample_mesh_boundary(mesh_options(mesh_path("cube.obj"), sph::MeshRole::obstacle, l));
  for (const std::string& path : {mesh_path("cube.obj"), mesh_path("cube.ply"), mesh_path("cube.off"), binary}) {
    const auto o = mesh_options(path, sph::MeshRole::obstacle, l);
    const auto info = sph::inspect_mesh(o);
    EXPECT_EQ(info.vertices, 8u) << path;
    EXPECT_EQ(info.faces, 6u) << path;
    EXPECT_TRUE(info.closed) << path;
    EXPECT_EQ(info.bounds.lower, (V3{0, 0, 0})) << path;
    EXPECT_EQ(info.bounds.upper, (V3{1, 1, 1})) << path;
    EXPECT_EQ(sph::sample_mesh_boundary(o), ref) << path;
  }
}

TEST(MeshBoundary, OpenAndNonManifoldMeshesAreReportedByInspect) {
  const auto l = lattice(0.1);
  const auto open = sph::inspect_mesh(mesh_options(mesh_path("open_cube.obj"), sph::MeshRole::obstacle, l));
  EXPECT_FALSE(open.closed);
  EXPECT_EQ(open.faces, 5u);
  const auto nm = sph::inspect_mesh(mesh_options(mesh_path("nonmanifold.off"), sph::MeshRole::container, l));
  EXPECT_FALSE(nm.closed);
  EXPECT_EQ(nm.vertices, 6u);
  EXPECT_EQ(nm.faces, 8u);
}

TEST(MeshBoundary, ErrorsNameThePathAndSayWhatIsWrong) {
  const auto l = lattice(0.1);
  spillway::testing::TempDir tmp;
  const auto expect_error = [&](sph::MeshBoundaryOptions o, const std::string& phrase, bool inspect_too) {
    const std::string msg = error_of([&] { sph::sample_mesh_boundary(o); });
    EXPECT_EQ(msg.rfind("mesh '" + o.path + "': ", 0), 0u) << msg;
    EXPECT_CONTAINS(msg, phrase);
    if (inspect_too) {
      const std::string msg2 = error_of([&] { sph::inspect_mesh(o); });
      EXPECT_CONTAINS(msg2, o.path);
      EXPECT_CONTAINS(msg2, phrase);
    }
    return msg;
  };
  using sph::MeshRole;
  expect_error(mesh_options(mesh_path("no_such_mesh.obj"), MeshRole::obstacle, l), "file not found", true);
  expect_error(mesh_options(tmp.path().string(), MeshRole::obstacle, l), "not a regular file", true);

  const auto stl = tmp / "cube.stl";
  std::filesystem::copy_file(mesh_path("cube.obj"), stl);
  std::string msg = expect_error(mesh_options(stl.string(), MeshRole::obstacle, l), "unknown extension '.stl'", true);
  EXPECT_CONTAINS(msg, ".obj, .ply (ASCII or binary) and .off");

  expect_error(mesh_options(mesh_path("garbage.off"), MeshRole::obstacle, l), "could not be parsed as OFF", true);
  expect_error(mesh_options(mesh_path("empty.obj"), MeshRole::obstacle, l), "has no faces", true);
  const auto points_only = tmp / "points.obj";
  spillway::testing::write_text(points_only, "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  expect_error(mesh_options(points_only.string(), MeshRole::obstacle, l), "has no faces (3 vertices, 0 faces)", true);
  const auto bad_index = tmp / "bad_index.obj";
  spillway::testing::write_text(bad_index, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  expect_error(mesh_options(bad_index.string(), MeshRole::obstacle, l), "refers to vertex 3 but the file has only 3",
               true);

  msg = expect_error(mesh_options(mesh_path("open_cube.obj"), MeshRole::obstacle, l), "is not closed: 4 border edges",
                     false);
  EXPECT_CONTAINS(msg, "close the holes");
  expect_error(mesh_options(mesh_path("open_cube.obj"), MeshRole::container, l), "is not closed", false);
  msg = expect_error(mesh_options(mesh_path("nonmanifold.off"), MeshRole::container, l),
                     "is not 2-manifold: 1 non-manifold edge", false);
  EXPECT_CONTAINS(msg, "vertices 0 (0, 0, 0) and 1 (1, 0, 0)");

  // Two tetrahedra touching at one vertex: every edge has two faces, but the surface is pinched there.
  const auto pinched = tmp / "pinched.off";
  spillway::testing::write_text(pinched, "OFF\n7 8 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n-1 0 0\n0 -1 0\n0 0 -1\n"
                                         "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n3 0 4 5\n3 0 6 4\n3 0 5 6\n3 4 6 5\n");
  EXPECT_FALSE(sph::inspect_mesh(mesh_options(pinched.string(), MeshRole::obstacle, l)).closed);
  expect_error(mesh_options(pinched.string(), MeshRole::obstacle, l), "is not 2-manifold: 1 vertex where", false);

  auto far = mesh_options(mesh_path("cube.obj"), MeshRole::obstacle, l);
  far.domain = sph::Aabb{{10, 10, 10}, {11, 12, 13}};
  msg = expect_error(far, "far outside the domain", true);
  EXPECT_CONTAINS(msg, "(0, 0, 0) - (1, 1, 1)");
  EXPECT_CONTAINS(msg, "(10, 10, 10) - (11, 12, 13)");
  far.domain = sph::Aabb{{0.5, 0.5, 0.5}, {3, 3, 3}};  // overlapping: fine
  EXPECT_GT(sph::sample_mesh_boundary(far).size(), 0u);

  const auto nan_ply = tmp / "nan.ply";
  write_binary_ply_cube(nan_ply, true);
  expect_error(mesh_options(nan_ply.string(), MeshRole::obstacle, l), "vertex 6 is not finite", true);
  auto huge = mesh_options(mesh_path("cube.obj"), MeshRole::obstacle, l);
  huge.scale = 1e308;
  huge.translate = {1e308, 0, 0};
  expect_error(huge, "is not finite after scale and translate", true);
  auto bad_scale = mesh_options(mesh_path("cube.obj"), MeshRole::obstacle, l);
  bad_scale.scale = 0.0;
  expect_error(bad_scale, "scale must be positive", true);

  auto small = mesh_options(mesh_path("cube.obj"), MeshRole::obstacle, l);
  small.lattice.max_particles = 10;
  expect_error(small, "more than max_particles = 10", false);
  small.lattice.max_particles = 700;  // within the 2x estimate margin (1200): caught while sampling (784 points)
  expect_error(small, "more than max_particles = 700", false);
  small.lattice.max_particles = 784;  // exactly enough
  EXPECT_EQ(sph::sample_mesh_boundary(small).size(), 3u * 784u);
  auto bad_lattice = mesh_options(mesh_path("cube.obj"), MeshRole::obstacle, lattice(0.0));
  expect_error(bad_lattice, "spacing must be positive", false);
}

TEST(MeshBoundary, SolidContainsTellsInsideFromOutside) {
  const sph::LatticeSpec l;
  const std::vector<double> points = {0.5, 0.5, 0.5,  0.01, 0.99, 0.5,  1.5, 0.5, 0.5,  0.5, 0.5, -0.01};
  const auto obstacle = sph::mesh_solid_contains(mesh_options(mesh_path("cube.obj"), sph::MeshRole::obstacle, l), points);
  EXPECT_EQ(obstacle, (std::vector<std::uint8_t>{1, 1, 0, 0}));
  // A container's solid is outside the mesh.
  const auto container = sph::mesh_solid_contains(mesh_options(mesh_path("cube.obj"), sph::MeshRole::container, l), points);
  EXPECT_EQ(container, (std::vector<std::uint8_t>{0, 0, 1, 1}));
  // An open mesh has no inside: the same error as sampling it.
  EXPECT_THROW(sph::mesh_solid_contains(mesh_options(mesh_path("open_cube.obj"), sph::MeshRole::obstacle, l), points),
               std::invalid_argument);
}

// Found by tests/fuzz/fuzz_mesh_reader: CGAL's PLY reader adds a property to the last element
// without checking there is one, so a header with a property before any element (here the
// element line is damaged) read out of bounds. The header check refuses it first.
TEST(MeshBoundary, APlyPropertyBeforeAnyElementIsRefused) {
  spillway::testing::TempDir tmp;
  const auto file = tmp / "damaged.ply";
  spillway::testing::write_text(file, std::string("ply\nformat ascii 1.0\nelement") + '\0' +
                                          "vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                          "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                          "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  const auto o = mesh_options(file.string(), sph::MeshRole::obstacle, lattice(0.1));
  const std::string msg = error_of([&] { sph::inspect_mesh(o); });
  EXPECT_EQ(msg.rfind("mesh '" + o.path + "': ", 0), 0u) << msg;
  // "element\0vertex" is no keyword (the header's keywords are checked first, since CGAL reads on past
  // lines it does not know), so the property after it is refused as one before any element would be.
  EXPECT_CONTAINS(msg, "line 3 of the PLY header begins with 'element?vertex', which is no PLY keyword");
  // The same in a header whose last line has no newline (and no end_header follows).
  spillway::testing::write_text(file, "ply\nformat ascii 1.0\nelement\x1f vertex 4\nproperty float x");
  EXPECT_CONTAINS(error_of([&] { sph::inspect_mesh(o); }), "line 3 of the PLY header begins with 'element?', which is no PLY keyword");
  // A property before any element, the keywords right: CGAL's out-of-bounds read, refused.
  spillway::testing::write_text(file, "ply\nformat ascii 1.0\nproperty float x\nelement vertex 3\nproperty float y\n"
                                      "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n");
  EXPECT_CONTAINS(error_of([&] { sph::inspect_mesh(o); }), "the PLY header has a property before any element");
  // Also found by the fuzzer: end_header as the last line, without a newline, set the data's start
  // one byte past the end of the file, and the binary check read past it.
  spillway::testing::write_text(file, "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
                                      "property float y\nproperty float z\nelement face 2\n"
                                      "property list uchar int vertex_indices\nend_header");
  EXPECT_CONTAINS(error_of([&] { sph::inspect_mesh(o); }),
                  "the PLY header declares 4 vertex items of at least 12 bytes, but only 0 bytes follow the header");
}
