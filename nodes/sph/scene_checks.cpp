// Scene checks and the start's relaxation (see scene_checks.hpp).
#include "scene_checks.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace spillway::sph {

namespace {

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 unit(Vec3 v) {
  const double n = std::sqrt(dot(v, v));
  for (double& c : v) c /= n;
  return v;
}
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

bool within(double x, double lo, double hi) { return x >= lo && x <= hi; }

/// What expected_max_speed does for DFSPH, for a warning.
std::string dfsph_role(const SolverParams& sp, double c) {
  if (sp.viscosity_model == ViscosityModel::physical && sp.speed_of_sound > 0.0) {
    return " (the speed of sound that DFSPH's artificial viscosity scales with is speed_of_sound, " + fmt(c) +
           " m/s, here)";
  }
  if (sp.viscosity_model == ViscosityModel::physical) {
    return " (with speed_of_sound 0 it sets the speed of sound, here " + fmt(c) +
           " m/s, that DFSPH's artificial viscosity scales with)";
  }
  return " (DFSPH with viscosity_model fixed uses it for nothing else)";
}

}  // namespace

std::optional<ContainerRegion> ContainerRegion::of(const BoundarySpec& b) {
  const std::string& s = b.shape;
  if (s == "box_container" || s == "open_channel" || s == "ledge") return ContainerRegion(b);
  if (s == "pipe") {
    ContainerRegion r(b);
    const Vec3 ab = sub(b.b, b.a);
    r.length_ = std::sqrt(dot(ab, ab));
    if (!(r.length_ > 0.0)) return std::nullopt;  // the sampler refuses it with a message
    r.u_ = unit(ab);
    return r;
  }
  if (s == "curved_pipe") {
    ContainerRegion r(b);
    if (!(dot(b.axis, b.axis) > 0.0)) return std::nullopt;
    r.n_ = unit(b.axis);
    const double sn = dot(b.start_direction, r.n_);
    Vec3 e1{b.start_direction[0] - sn * r.n_[0], b.start_direction[1] - sn * r.n_[1],
            b.start_direction[2] - sn * r.n_[2]};
    if (!(dot(e1, e1) > 0.0)) return std::nullopt;
    r.e1_ = unit(e1);
    r.e2_ = cross(r.n_, r.e1_);
    r.sweep_ = b.angle * std::numbers::pi / 180.0;
    return r;
  }
  return std::nullopt;
}

ContainerSide ContainerRegion::side(const Vec3& p) const {
  const BoundarySpec& b = spec_;
  const auto inside_if = [](bool in) { return in ? ContainerSide::inside : ContainerSide::outside; };
  if (b.shape == "box_container") {
    return inside_if(within(p[0], b.a[0], b.b[0]) && within(p[1], b.a[1], b.b[1]) && p[2] >= b.a[2]);
  }
  if (b.shape == "open_channel" || b.shape == "ledge") {
    if (!within(p[0], b.a[0], b.b[0])) return ContainerSide::beyond_open_end;
    bool floor_ok = p[2] >= b.a[2];
    if (b.shape == "ledge") floor_ok = floor_ok || (p[0] >= b.ledge_x && p[2] >= b.a[2] - b.drop);
    return inside_if(within(p[1], b.a[1], b.b[1]) && floor_ok);
  }
  if (b.shape == "pipe") {
    const Vec3 q = sub(p, b.a);
    const double t = dot(q, u_);
    if (t < 0.0 || t > length_) return ContainerSide::beyond_open_end;
    const Vec3 r{q[0] - t * u_[0], q[1] - t * u_[1], q[2] - t * u_[2]};
    return inside_if(dot(r, r) <= b.radius * b.radius);
  }
  // curved_pipe
  const Vec3 q = sub(p, b.a);
  double phi = std::atan2(dot(q, e2_), dot(q, e1_));
  if (phi < 0.0) phi += 2.0 * std::numbers::pi;
  if (phi > sweep_) return ContainerSide::beyond_open_end;
  const double h = dot(q, n_);
  const double w1 = dot(q, e1_), w2 = dot(q, e2_);
  const double off = std::sqrt(w1 * w1 + w2 * w2) - b.bend_radius;
  return inside_if(off * off + h * h <= b.radius * b.radius);
}

BlockLattice block_lattice(const EmitterSpec& e, const Vec3& origin, double d) {
  BlockLattice l;
  for (int a = 0; a < 3; ++a) {
    // Strictly inside (a point on a face would sit on a wall's face).
    l.first[a] = static_cast<long>(std::ceil((e.lower[a] - origin[a]) / d - 0.5 + 1e-9));
    l.last[a] = static_cast<long>(std::floor((e.upper[a] - origin[a]) / d - 0.5 - 1e-9));
  }
  return l;
}

std::array<long, 3> lattice_index(const Vec3& p, const Vec3& origin, double d) {
  std::array<long, 3> i{};
  for (int a = 0; a < 3; ++a) i[a] = std::lround((p[a] - origin[a]) / d - 0.5);
  return i;
}

std::string inflow_speed_warning(std::size_t index, const EmitterSpec& e, const SolverParams& sp, double c) {
  const double v = e.speed;
  const bool wcsph = sp.method == Method::wcsph;
  const double mach = v / c;
  const bool over = v > sp.expected_max_speed;
  if (!over && !(wcsph && mach > kMachLimit)) return {};
  std::string w = "emitter " + std::to_string(index) + " (inflow): speed " + fmt(v) + " m/s";
  w += over ? " is over the SPHSolver's expected_max_speed (" + fmt(sp.expected_max_speed) + " m/s)"
            : " is fast for the SPHSolver's speed of sound";
  if (wcsph) {
    w += "; WCSPH's speed of sound " + fmt(c) + " m/s (" +
         (sp.speed_of_sound > 0.0 ? std::string("speed_of_sound") : "sound_speed_factor x expected_max_speed") +
         ") makes it Mach " + fmt(mach) + ", so the water compresses by about Mach^2 = " + fmt(100.0 * mach * mach) +
         "% where it flows (1% at Mach " + fmt(kMachLimit) + "); raise expected_max_speed to at least " + fmt(v) +
         " m/s, or set speed_of_sound >= " + fmt(1.0 / kMachLimit) + " x the fastest speed (" + fmt(v / kMachLimit) +
         " m/s)";
  } else {
    w += ", the fastest flow the solver is told to expect" + dfsph_role(sp, c) +
         "; raise expected_max_speed to at least " + fmt(v) + " m/s";
  }
  return w;
}

std::string measured_speed_warning(double speed_max, const SolverParams& sp, double c) {
  const bool wcsph = sp.method == Method::wcsph;
  const double mach = speed_max / c;
  const bool over = speed_max > sp.expected_max_speed;
  if (!over && !(wcsph && mach > kMachLimit)) return {};
  std::string w = "the fastest particle over the frames moved at " + fmt(speed_max) + " m/s";
  if (over) w += ", over expected_max_speed (" + fmt(sp.expected_max_speed) + " m/s)";
  if (wcsph) {
    w += "; at WCSPH's speed of sound " + fmt(c) + " m/s that is Mach " + fmt(mach) +
         ", so the fast water was compressed by about Mach^2 = " + fmt(100.0 * mach * mach) +
         "% (1% at Mach " + fmt(kMachLimit) + "): raise expected_max_speed to at least " + fmt(speed_max) +
         " m/s, or set speed_of_sound >= " + fmt(speed_max / kMachLimit) + " m/s";
  } else {
    w += dfsph_role(sp, c) + "; raise expected_max_speed to at least " + fmt(speed_max) + " m/s";
  }
  return w;
}

RelaxationResult relax_start(const SolverParams& sp, std::span<const double> boundary, std::vector<double>& xyz,
                             int max_sweeps, double target) {
  RelaxationResult result;
  const std::size_t n = xyz.size() / 3;
  if (n == 0 || max_sweeps <= 0) return result;
  SolverParams p = sp;
  p.method = Method::dfsph;  // the density solve moves particles to the rest density in one step
  p.gravity = {0.0, 0.0, 0.0};
  p.settle_time = 0.0;
  p.terminal = SolverParams::Terminal::none;
  Solver relax(p);
  if (!boundary.empty()) relax.add_boundary(boundary);
  relax.add_fluid(xyz);
  const double rho0 = p.rest_density;
  const auto worst = [&] {
    double c = 0.0;
    for (double rho : relax.densities()) c = std::max(c, rho / rho0 - 1.0);
    return c;
  };
  for (int s = 0; s < max_sweeps; ++s) {
    try {
      relax.step(relax.time() + p.dt_max);
    } catch (const SimulationBlowUp&) {
      return result;  // keep the positions as they were: the run itself will diagnose the scene
    }
    if (relax.size() != n) return result;  // lost on the way: keep the positions as they were
    for (std::size_t i = 0; i < n; ++i) relax.set_velocity(i, {0.0, 0.0, 0.0});
    result.sweeps = s + 1;
    result.compression_after = worst();
    if (result.compression_after <= target) break;
  }
  const auto x = relax.positions();
  std::copy(x.begin(), x.end(), xyz.begin());  // no particle lost, so in the order added
  result.applied = true;
  return result;
}

}  // namespace spillway::sph
