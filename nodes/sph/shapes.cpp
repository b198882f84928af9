// Boundary shells on a lattice (see shapes.hpp).
#include "shapes.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

namespace spillway::sph {

namespace {

using Vec3 = std::array<double, 3>;

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

std::string vec(const Vec3& v) { return "(" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + ")"; }

[[noreturn]] void fail(const char* what, const std::string& msg) {
  throw std::invalid_argument(std::string(what) + ": " + msg);
}

void check_finite(const char* what, const char* name, double v) {
  if (!std::isfinite(v)) fail(what, std::string(name) + " must be finite (got " + num(v) + ")");
}

void check_finite(const char* what, const char* name, const Vec3& v) {
  for (double x : v) {
    if (!std::isfinite(x)) fail(what, std::string(name) + " must be finite (got " + vec(v) + ")");
  }
}

void check_positive(const char* what, const char* name, double v) {
  if (!(v > 0.0) || !std::isfinite(v)) fail(what, std::string(name) + " must be positive and finite (got " + num(v) + ")");
}

/// A box with finite bounds and upper > lower on every axis.
void check_box(const char* what, const char* name, const Aabb& b) {
  check_finite(what, name, b.lower);
  check_finite(what, name, b.upper);
  for (int a = 0; a < 3; ++a) {
    if (!(b.upper[a] > b.lower[a])) {
      fail(what, std::string(name) + " must have upper > lower on every axis (got lower " + vec(b.lower) + ", upper " +
                     vec(b.upper) + ")");
    }
  }
}

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

/// Samples the band 0 < sdf <= layers * spacing over `bounds`, with block culling
/// valid for a 1-Lipschitz `sdf` (|sdf(p) - sdf(q)| <= |p - q|), and an optional
/// extra pointwise clip (open ends) that the culling ignores.
template <class Sdf, class Clip>
std::vector<double> lipschitz_band(const Sdf& sdf, const Clip& clip, const Aabb& bounds, const LatticeSpec& lattice,
                                   const char* what) {
  const double band = lattice.layers * lattice.spacing;
  const double tol = 1e-9 * lattice.spacing;
  const detail::LatticeBox box = detail::lattice_box(bounds, lattice, what);
  return detail::sample_lattice_filtered(
      box, lattice,
      [&](const Vec3& p) {
        const double s = sdf(p);
        return s > 0.0 && s <= band && clip(p);
      },
      [&](const Vec3& c, double half_diagonal) {
        const double s = sdf(c);
        return s - half_diagonal <= band + tol && s + half_diagonal > -tol;
      },
      what);
}

constexpr auto no_clip = [](const Vec3&) { return true; };

/// Exterior distance from x to the interval [lo, hi] (0 inside).
double gap(double x, double lo, double hi) { return std::max({lo - x, 0.0, x - hi}); }

/// Per-axis half-extent of a cylinder of radius r around unit direction u: r * sqrt(1 - u_i^2).
Vec3 disc_extent(const Vec3& u, double r) {
  Vec3 e{};
  for (int a = 0; a < 3; ++a) e[a] = r * std::sqrt(std::max(0.0, 1.0 - u[a] * u[a]));
  return e;
}

/// The AABB of a cylinder of radius r around the segment [a, b] with unit direction u.
Aabb segment_cylinder_bounds(const Vec3& a, const Vec3& b, const Vec3& u, double r) {
  const Vec3 e = disc_extent(u, r);
  Aabb out;
  for (int i = 0; i < 3; ++i) {
    out.lower[i] = std::min(a[i], b[i]) - e[i];
    out.upper[i] = std::max(a[i], b[i]) + e[i];
  }
  return out;
}

/// The axis of a pipe or cylinder from a to b: its unit direction and length.
struct Axis {
  Vec3 u;
  double length;
};

/// Checks the lattice, the ends and the radius of a pipe or cylinder, and returns its axis.
Axis checked_axis(const char* what, const Vec3& a, const Vec3& b, double radius, const LatticeSpec& lattice) {
  detail::check_lattice(lattice, what);
  check_finite(what, "end a", a);
  check_finite(what, "end b", b);
  check_positive(what, "radius", radius);
  const Vec3 ab = sub(b, a);
  const double length = norm(ab);
  if (!(length > 0.0)) fail(what, "the ends a and b must differ (both are " + vec(a) + ")");
  return {Vec3{ab[0] / length, ab[1] / length, ab[2] / length}, length};
}

}  // namespace

namespace detail {

double LatticeBox::count() const {
  if (empty()) return 0.0;
  double n = 1.0;
  for (int a = 0; a < 3; ++a) n *= static_cast<double>(hi[a] - lo[a] + 1);
  return n;
}

void check_lattice(const LatticeSpec& lattice, const char* what) {
  check_finite(what, "lattice origin", lattice.origin);
  if (!(lattice.spacing > 0.0) || !std::isfinite(lattice.spacing)) {
    fail(what, "lattice spacing must be positive and finite (got " + num(lattice.spacing) + ")");
  }
  if (lattice.layers < 1 || lattice.layers > 8) {
    fail(what, "layers must be in [1, 8] (got " + std::to_string(lattice.layers) + ")");
  }
}

LatticeBox lattice_box(const Aabb& bounds, const LatticeSpec& lattice, const char* what) {
  check_finite(what, "bounds", bounds.lower);
  check_finite(what, "bounds", bounds.upper);
  LatticeBox box;
  for (int a = 0; a < 3; ++a) {
    if (bounds.upper[a] < bounds.lower[a]) {
      fail(what, "bounds must have upper >= lower on every axis (got lower " + vec(bounds.lower) + ", upper " +
                     vec(bounds.upper) + ")");
    }
    const double lo = std::ceil((bounds.lower[a] - lattice.origin[a]) / lattice.spacing - 0.5 - 1e-9);
    const double hi = std::floor((bounds.upper[a] - lattice.origin[a]) / lattice.spacing - 0.5 + 1e-9);
    if (!(std::abs(lo) < 1e15) || !(std::abs(hi) < 1e15)) {
      fail(what, "bounds " + vec(bounds.lower) + " - " + vec(bounds.upper) + " are too far from the lattice origin " +
                     vec(lattice.origin) + " for spacing " + num(lattice.spacing));
    }
    box.lo[a] = static_cast<long long>(lo);
    box.hi[a] = static_cast<long long>(hi);
  }
  return box;
}

namespace {

constexpr long long kCullBlock = 8;  // culling block edge, in lattice points

/// The culling of one slab of kCullBlock z layers of `box`: for each of its bx x by
/// blocks of lattice points, whether cull(centre, half-diagonal) keeps it.
void cull_slab(const LatticeBox& box, const LatticeSpec& lattice, const std::function<bool(const Vec3&, double)>& cull,
               long long slab, long long bx, long long by, std::vector<char>& active) {
  constexpr long long B = kCullBlock;
  const double d = lattice.spacing;
  active.assign(static_cast<std::size_t>(bx * by), 0);
  const long long k0 = box.lo[2] + slab * B;
  const long long k1 = std::min(k0 + B - 1, box.hi[2]);
  for (long long bj = 0; bj < by; ++bj) {
    const long long j0 = box.lo[1] + bj * B;
    const long long j1 = std::min(j0 + B - 1, box.hi[1]);
    for (long long bi = 0; bi < bx; ++bi) {
      const long long i0 = box.lo[0] + bi * B;
      const long long i1 = std::min(i0 + B - 1, box.hi[0]);
      const Vec3 p0 = lattice_point(lattice, i0, j0, k0);
      const Vec3 p1 = lattice_point(lattice, i1, j1, k1);
      const Vec3 c{0.5 * (p0[0] + p1[0]), 0.5 * (p0[1] + p1[1]), 0.5 * (p0[2] + p1[2])};
      const double hx = 0.5 * static_cast<double>(i1 - i0) * d;
      const double hy = 0.5 * static_cast<double>(j1 - j0) * d;
      const double hz = 0.5 * static_cast<double>(k1 - k0) * d;
      const double half_diagonal = std::sqrt(hx * hx + hy * hy + hz * hz) * (1.0 + 1e-12);
      active[static_cast<std::size_t>(bj * bx + bi)] = cull(c, half_diagonal) ? 1 : 0;
    }
  }
}

}  // namespace

std::vector<double> sample_lattice_filtered(const LatticeBox& box, const LatticeSpec& lattice,
                                            const std::function<bool(const Vec3&)>& keep,
                                            const std::function<bool(const Vec3&, double)>& cull,
                                            const char* what) {
  if (box.empty()) return {};
  if (box.count() > 1e11) {
    fail(what, "the sampling box holds " + num(box.count()) + " lattice points (more than 1e11) at spacing " +
                   num(lattice.spacing) + "; increase the spacing or shrink the shape");
  }
  constexpr long long B = kCullBlock;
  const long long nx = box.hi[0] - box.lo[0] + 1;
  const long long ny = box.hi[1] - box.lo[1] + 1;
  const long long nz = box.hi[2] - box.lo[2] + 1;
  const long long bx = (nx + B - 1) / B;
  const long long by = (ny + B - 1) / B;
  const std::size_t max_points = lattice.max_particles;

  std::vector<std::vector<double>> layers(static_cast<std::size_t>(nz));
  std::atomic<std::size_t> total{0};
  std::atomic<bool> over{false};

  tbb::parallel_for(tbb::blocked_range<long long>(0, nz, 1), [&](const tbb::blocked_range<long long>& range) {
    std::vector<char> active;
    long long active_slab = -1;
    for (long long kk = range.begin(); kk < range.end(); ++kk) {
      if (over.load(std::memory_order_relaxed)) return;
      const long long k = box.lo[2] + kk;
      if (cull && kk / B != active_slab) {
        active_slab = kk / B;
        cull_slab(box, lattice, cull, active_slab, bx, by, active);
      }
      std::vector<double>& out = layers[static_cast<std::size_t>(kk)];
      for (long long jj = 0; jj < ny; ++jj) {
        const long long j = box.lo[1] + jj;
        std::size_t row = 0;
        for (long long ii = 0; ii < nx; ++ii) {
          if (cull && !active[static_cast<std::size_t>((jj / B) * bx + ii / B)]) {
            ii = (ii / B) * B + B - 1;  // skip the rest of this block's row
            continue;
          }
          const Vec3 p = lattice_point(lattice, box.lo[0] + ii, j, k);
          if (keep(p)) {
            out.insert(out.end(), p.begin(), p.end());
            ++row;
          }
        }
        if (row > 0 && total.fetch_add(row, std::memory_order_relaxed) + row > max_points) {
          over.store(true, std::memory_order_relaxed);
          return;
        }
      }
    }
  });
  if (over.load()) {
    fail(what, "more than max_particles = " + std::to_string(max_points) + " boundary particles at spacing " +
                   num(lattice.spacing) + " with " + std::to_string(lattice.layers) +
                   " layers; increase the spacing, use fewer layers or raise max_particles");
  }
  std::vector<double> result;
  result.reserve(3 * total.load());
  for (auto& layer : layers) {
    result.insert(result.end(), layer.begin(), layer.end());
    std::vector<double>().swap(layer);
  }
  return result;
}

}  // namespace detail

std::vector<double> sample_solid_band(const SignedDistance& sdf, const Aabb& bounds, const LatticeSpec& lattice) {
  constexpr const char* what = "solid band";
  detail::check_lattice(lattice, what);
  if (!sdf) fail(what, "no signed distance function given");
  const double band = lattice.layers * lattice.spacing;
  const detail::LatticeBox box = detail::lattice_box(bounds, lattice, what);
  return detail::sample_lattice_filtered(
      box, lattice,
      [&](const Vec3& p) {
        const double s = sdf(p);
        return s > 0.0 && s <= band;
      },
      {}, what);
}

std::vector<double> sample_box_container_open_top(const Aabb& inner, const LatticeSpec& lattice) {
  constexpr const char* what = "box container";
  detail::check_lattice(lattice, what);
  check_box(what, "inner box", inner);
  const double band = lattice.layers * lattice.spacing;
  // Distance to the fluid region: the inner box extended to z = +infinity.
  const auto sdf = [&](const Vec3& p) {
    const double dx = gap(p[0], inner.lower[0], inner.upper[0]);
    const double dy = gap(p[1], inner.lower[1], inner.upper[1]);
    const double dz = std::max(inner.lower[2] - p[2], 0.0);
    return std::sqrt(dx * dx + dy * dy + dz * dz);
  };
  Aabb bounds{{inner.lower[0] - band, inner.lower[1] - band, inner.lower[2] - band},
              {inner.upper[0] + band, inner.upper[1] + band, inner.upper[2]}};  // the top cut: open top
  return lipschitz_band(sdf, no_clip, bounds, lattice, what);
}

std::vector<double> sample_open_channel(const Aabb& inner, const LatticeSpec& lattice) {
  constexpr const char* what = "open channel";
  detail::check_lattice(lattice, what);
  check_box(what, "inner box", inner);
  const double band = lattice.layers * lattice.spacing;
  // Distance to the fluid region: y in [lower, upper], z >= lower, any x.
  const auto sdf = [&](const Vec3& p) {
    const double dy = gap(p[1], inner.lower[1], inner.upper[1]);
    const double dz = std::max(inner.lower[2] - p[2], 0.0);
    return std::sqrt(dy * dy + dz * dz);
  };
  Aabb bounds{{inner.lower[0], inner.lower[1] - band, inner.lower[2] - band},
              {inner.upper[0], inner.upper[1] + band, inner.upper[2]}};  // open x ends and top
  return lipschitz_band(sdf, no_clip, bounds, lattice, what);
}

std::vector<double> sample_ledge(const Aabb& inner, double ledge_x, double drop, const LatticeSpec& lattice) {
  constexpr const char* what = "ledge";
  detail::check_lattice(lattice, what);
  check_box(what, "inner box", inner);
  check_finite(what, "ledge_x", ledge_x);
  check_positive(what, "drop", drop);
  if (!(ledge_x > inner.lower[0] && ledge_x < inner.upper[0])) {
    fail(what, "ledge_x must lie strictly between inner.lower x = " + num(inner.lower[0]) + " and inner.upper x = " +
                   num(inner.upper[0]) + " (got " + num(ledge_x) + ")");
  }
  const double band = lattice.layers * lattice.spacing;
  const double low_floor = inner.lower[2] - drop;
  // Distance to the fluid region: upstream part (x <= ledge_x, z >= floor) union
  // downstream part (x >= ledge_x, z >= floor - drop), y in [lower, upper].
  const auto sdf = [&](const Vec3& p) {
    const double dy = gap(p[1], inner.lower[1], inner.upper[1]);
    const double dx1 = std::max(p[0] - ledge_x, 0.0);
    const double dz1 = std::max(inner.lower[2] - p[2], 0.0);
    const double dx2 = std::max(ledge_x - p[0], 0.0);
    const double dz2 = std::max(low_floor - p[2], 0.0);
    return std::sqrt(dy * dy + std::min(dx1 * dx1 + dz1 * dz1, dx2 * dx2 + dz2 * dz2));
  };
  Aabb bounds{{inner.lower[0], inner.lower[1] - band, low_floor - band},
              {inner.upper[0], inner.upper[1] + band, inner.upper[2]}};
  return lipschitz_band(sdf, no_clip, bounds, lattice, what);
}

std::vector<double> sample_pipe(const Vec3& a, const Vec3& b, double radius, const LatticeSpec& lattice) {
  constexpr const char* what = "pipe";
  const Axis axis = checked_axis(what, a, b, radius, lattice);
  const Vec3& u = axis.u;
  const double length = axis.length;
  const double band = lattice.layers * lattice.spacing;
  const auto axial = [&](const Vec3& p) { return dot(sub(p, a), u); };
  const auto sdf = [&](const Vec3& p) {  // distance to the axis line - radius
    const Vec3 q = sub(p, a);
    const double t = dot(q, u);
    const Vec3 r{q[0] - t * u[0], q[1] - t * u[1], q[2] - t * u[2]};
    return norm(r) - radius;
  };
  const auto clip = [&](const Vec3& p) {  // open ends: within the segment
    const double t = axial(p);
    return t >= 0.0 && t <= length;
  };
  return lipschitz_band(sdf, clip, segment_cylinder_bounds(a, b, u, radius + band), lattice, what);
}

std::vector<double> sample_curved_pipe(const Vec3& centre, const Vec3& axis, const Vec3& start_dir, double bend_radius,
                                       double angle_degrees, double radius, const LatticeSpec& lattice) {
  constexpr const char* what = "curved pipe";
  detail::check_lattice(lattice, what);
  check_finite(what, "centre", centre);
  check_finite(what, "axis", axis);
  check_finite(what, "start_dir", start_dir);
  check_finite(what, "angle_degrees", angle_degrees);
  check_positive(what, "radius", radius);
  check_positive(what, "bend_radius", bend_radius);
  if (!(bend_radius > radius)) {
    fail(what, "bend_radius must be greater than the pipe radius (got bend_radius " + num(bend_radius) +
                   ", radius " + num(radius) + ")");
  }
  if (!(angle_degrees > 0.0 && angle_degrees <= 360.0)) {
    fail(what, "angle_degrees must be in (0, 360] (got " + num(angle_degrees) + ")");
  }
  const double axis_len = norm(axis);
  if (!(axis_len > 0.0)) fail(what, "axis must be non-zero (got " + vec(axis) + ")");
  const Vec3 n{axis[0] / axis_len, axis[1] / axis_len, axis[2] / axis_len};
  const double sn = dot(start_dir, n);
  Vec3 e1{start_dir[0] - sn * n[0], start_dir[1] - sn * n[1], start_dir[2] - sn * n[2]};
  const double e1_len = norm(e1);
  if (!(e1_len > 1e-9 * std::max(norm(start_dir), 1e-300))) {
    fail(what, "start_dir " + vec(start_dir) + " must not be parallel to axis " + vec(axis));
  }
  for (double& x : e1) x /= e1_len;
  const Vec3 e2 = cross(n, e1);
  const double sweep = angle_degrees * std::numbers::pi / 180.0;
  const double band = lattice.layers * lattice.spacing;
  const auto sdf = [&](const Vec3& p) {  // distance to the full bend circle - radius
    const Vec3 q = sub(p, centre);
    const double h = dot(q, n);
    const double w1 = dot(q, e1);
    const double w2 = dot(q, e2);
    const double rho = std::sqrt(w1 * w1 + w2 * w2);
    return std::sqrt((rho - bend_radius) * (rho - bend_radius) + h * h) - radius;
  };
  const auto clip = [&](const Vec3& p) {  // open ends: the angle about the axis within the sweep
    const Vec3 q = sub(p, centre);
    double phi = std::atan2(dot(q, e2), dot(q, e1));
    if (phi < 0.0) phi += 2.0 * std::numbers::pi;
    return phi <= sweep;
  };
  const Vec3 ring = disc_extent(n, bend_radius);
  Aabb bounds;
  for (int i = 0; i < 3; ++i) {
    bounds.lower[i] = centre[i] - ring[i] - radius - band;
    bounds.upper[i] = centre[i] + ring[i] + radius + band;
  }
  return lipschitz_band(sdf, clip, bounds, lattice, what);
}

std::vector<double> sample_box_obstacle(const Aabb& box, const LatticeSpec& lattice) {
  constexpr const char* what = "box obstacle";
  detail::check_lattice(lattice, what);
  check_box(what, "box", box);
  const auto sdf = [&](const Vec3& p) {  // distance to the nearest face, positive inside
    double s = std::min(p[0] - box.lower[0], box.upper[0] - p[0]);
    s = std::min({s, p[1] - box.lower[1], box.upper[1] - p[1]});
    return std::min({s, p[2] - box.lower[2], box.upper[2] - p[2]});
  };
  return lipschitz_band(sdf, no_clip, box, lattice, what);
}

std::vector<double> sample_sphere_obstacle(const Vec3& c, double r, const LatticeSpec& lattice) {
  constexpr const char* what = "sphere obstacle";
  detail::check_lattice(lattice, what);
  check_finite(what, "centre", c);
  check_positive(what, "radius", r);
  const auto sdf = [&](const Vec3& p) { return r - norm(sub(p, c)); };
  const Aabb bounds{{c[0] - r, c[1] - r, c[2] - r}, {c[0] + r, c[1] + r, c[2] + r}};
  return lipschitz_band(sdf, no_clip, bounds, lattice, what);
}

std::vector<double> sample_cylinder_obstacle(const Vec3& a, const Vec3& b, double r, const LatticeSpec& lattice) {
  constexpr const char* what = "cylinder obstacle";
  const Axis axis = checked_axis(what, a, b, r, lattice);
  const Vec3& u = axis.u;
  const double length = axis.length;
  const auto sdf = [&](const Vec3& p) {  // min(distance to the mantle, to either cap), positive inside
    const Vec3 q = sub(p, a);
    const double t = dot(q, u);
    const Vec3 rr{q[0] - t * u[0], q[1] - t * u[1], q[2] - t * u[2]};
    return std::min({r - norm(rr), t, length - t});
  };
  return lipschitz_band(sdf, no_clip, segment_cylinder_bounds(a, b, u, r), lattice, what);
}

// The in-solid tests below compare squares and coordinates directly (no
// distance function): a point exactly on a surface counts as inside, as it
// always has for the solver's emission filter.

bool box_contains(const Aabb& box, const Vec3& p) {
  bool inside = true;
  for (int a = 0; a < 3; ++a) inside = inside && p[a] >= box.lower[a] && p[a] <= box.upper[a];
  return inside;
}

bool sphere_contains(const Vec3& c, double r, const Vec3& p) {
  double r2 = 0.0;
  for (int a = 0; a < 3; ++a) r2 += (p[a] - c[a]) * (p[a] - c[a]);
  return r2 <= r * r;
}

bool cylinder_contains(const Vec3& a, const Vec3& b, double r, const Vec3& p) {
  Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double len = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  for (double& c : u) c /= len;
  double t = 0.0, q2 = 0.0;
  for (int k = 0; k < 3; ++k) t += (p[k] - a[k]) * u[k];
  for (int k = 0; k < 3; ++k) {
    const double d = p[k] - a[k] - t * u[k];
    q2 += d * d;
  }
  return t >= 0.0 && t <= len && q2 <= r * r;
}

}  // namespace spillway::sph
