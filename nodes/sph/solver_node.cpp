// The SPHSolver node: simulates the water of its emitters against its
// boundaries and outputs particle frames at a frame rate (solver.hpp holds the
// numerics; this file turns a scene into solver calls).
#include <algorithm>
#include <chrono>
#include <functional>
#include <span>
#include <cmath>
#include <numbers>
#include <sstream>

#include "spillway/common/param_builders.hpp"
#include "mesh_boundary.hpp"
#include "neighbor_grid.hpp"
#include "scene.hpp"
#include "shapes.hpp"
#include "solver.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::sph {

namespace {

using nodes::enum_param;
using nodes::float_param;
using nodes::int_param;
using nodes::vec3_param;

Vec3 vec3(const Params& p, const std::string& name) { return nodes::vec3_value(p, name); }

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
std::string fmt3(const Vec3& v) { return "(" + fmt(v[0]) + ", " + fmt(v[1]) + ", " + fmt(v[2]) + ")"; }

/// A deterministic number in [-1, 1) from a seed and two counters (splitmix64).
double unit_noise(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (a + 1) + 0xBF58476D1CE4E5B9ull * (b + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 normalised(Vec3 v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (double& c : v) c /= n;
  return v;
}

/// Two unit vectors across the flow: u horizontal (normal to direction and z,
/// or x when the flow is vertical), w = direction x u.
std::pair<Vec3, Vec3> inlet_axes(const Vec3& direction) {
  Vec3 u = cross({0.0, 0.0, 1.0}, direction);
  if (std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) < 1e-6) u = {1.0, 0.0, 0.0};
  u = normalised(u);
  const Vec3 w = normalised(cross(direction, u));
  return {u, w};
}

/// Positions across an inlet: the lattice points of spacing d inside the box
/// (width x height) or disk, relative to the centre, in the inlet plane.
std::vector<std::array<double, 2>> inlet_points(const EmitterSpec& e, double d) {
  std::vector<std::array<double, 2>> out;
  const double half_u = e.shape == "disk" ? e.radius : 0.5 * e.width;
  const double half_w = e.shape == "disk" ? e.radius : 0.5 * e.height;
  const auto nu = static_cast<long>(std::floor(2.0 * half_u / d + 1e-9));
  const auto nw = static_cast<long>(std::floor(2.0 * half_w / d + 1e-9));
  for (long j = 0; j < nw; ++j) {
    for (long i = 0; i < nu; ++i) {
      const double a = -half_u + (static_cast<double>(i) + 0.5) * d + 0.5 * (2.0 * half_u - nu * d);
      const double b = -half_w + (static_cast<double>(j) + 0.5) * d + 0.5 * (2.0 * half_w - nw * d);
      if (e.shape == "disk" && a * a + b * b > e.radius * e.radius) continue;
      out.push_back({a, b});
    }
  }
  return out;
}

/// Lattice points origin + (i + 0.5) d strictly inside (lower, upper).
std::vector<double> block_points(const EmitterSpec& e, const Vec3& origin, double d) {
  std::array<long, 3> first{}, last{};
  for (int a = 0; a < 3; ++a) {
    // Strictly inside (a point on a face would sit on a wall's face).
    first[a] = static_cast<long>(std::ceil((e.lower[a] - origin[a]) / d - 0.5 + 1e-9));
    last[a] = static_cast<long>(std::floor((e.upper[a] - origin[a]) / d - 0.5 - 1e-9));
  }
  std::vector<double> out;
  for (long k = first[2]; k <= last[2]; ++k)
    for (long j = first[1]; j <= last[1]; ++j)
      for (long i = first[0]; i <= last[0]; ++i) {
        out.push_back(origin[0] + (static_cast<double>(i) + 0.5) * d);
        out.push_back(origin[1] + (static_cast<double>(j) + 0.5) * d);
        out.push_back(origin[2] + (static_cast<double>(k) + 0.5) * d);
      }
  return out;
}

/// The one lattice that blocks of water and boundary shells are sampled on:
/// anchored at the lower corner of the first box-like container (so a block
/// filling it lies exactly one spacing from its walls), else at the first
/// block's lower corner, else at the domain's.
Vec3 lattice_origin(const std::vector<EmitterSpec>& emitters, const std::vector<BoundarySpec>& boundaries,
                    const Vec3& domain_lower) {
  for (const BoundarySpec& b : boundaries) {
    if (b.shape == "box_container" || b.shape == "open_channel" || b.shape == "ledge") return b.a;
  }
  for (const EmitterSpec& e : emitters) {
    if (e.kind == "block") return e.lower;
  }
  return domain_lower;
}

double block_count(const EmitterSpec& e, double d) {
  double n = 1.0;
  for (int a = 0; a < 3; ++a) n *= std::max(0.0, std::floor((e.upper[a] - e.lower[a]) / d + 1e-9) + 1.0);
  return n;
}

/// Solver state, neighbour lists (about 40 neighbours x 28 bytes) and grid per particle.
constexpr double kBytesPerFluidParticle = 1400.0;
constexpr double kBytesPerBoundaryParticle = 120.0;
/// Per particle and stored frame: id, float position and velocity, density.
constexpr double kBytesPerFrameParticle = 36.0;
/// Emission times closer than this to the current time count as now (s).
constexpr double kEmitSlack = 1e-7;

}  // namespace

class SPHSolver final : public Node {
 public:
  explicit SPHSolver(const Params& p) : params_(p) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "SPHSolver";
    s.category = "sph";
    s.version = "1";
    s.doc =
        "Simulates the water of its emitters against its boundaries for `duration` seconds and outputs particle "
        "frames at `fps` (frame k at t = k / fps, frame 0 the initial state): ids stable over a particle's life, "
        "positions, velocities, density. DFSPH (Bender and Koschier 2017, the default) or WCSPH (Tait equation, "
        "gamma 7); cubic spline kernel with support 4 x particle_radius; Akinci et al. 2012 boundary particles; "
        "explicit Laplacian viscosity (Monaghan 2005); adaptive time step bounded by CFL, viscosity "
        "(0.125 d^2 / nu), forces and [dt_min, dt_max]. A blow-up (NaN, speeds over speed_limit, densities far "
        "from rest, a burst of particles leaving the domain) is retried with halved steps, then stops the run with a diagnosis; no frame past it is output. "
        "Blocks of water and boundary shells share one lattice of spacing 2 x particle_radius, anchored at the "
        "first box container, open channel or ledge (else at the first block, else at domain_lower), so a block "
        "filling a container starts at rest density. Particles that reach the terminal boundary are removed and "
        "counted; particles leaving the domain are "
        "counted as lost. Water is never emitted inside a solid: samples in a wall's shell or inside an obstacle "
        "are left out and counted (a block may enclose an obstacle). Metrics: steps, dt statistics, density "
        "errors, solver iterations, particles emitted, alive, removed, lost, skipped in solids.";
    s.inputs = {PortSpec{"emitters", Table::type(), "the water sources (Emitter)", false},
                PortSpec{"boundaries", Table::type(), "walls and obstacles (Boundary, MeshBoundary)", true}};
    s.outputs = {PortSpec{"frames", ParticleFrames::type(), "the particle frames", false}};
    s.params = {
        enum_param("method", "dfsph", {"dfsph", "wcsph"}, "pressure solver"),
        float_param("particle_radius", 0.01, "m", "r: particle spacing is 2r, kernel support 4r", 1e-6, 10.0),
        float_param("rest_density", 1000.0, "kg/m^3", "rest density of the water", 1.0, 1e5),
        float_param("viscosity", 0.01, "m^2/s", "kinematic viscosity (explicit Laplacian; 0.01 as in SPlisHSPlasH)",
                    0.0, 100.0),
        vec3_param("gravity", std::vector<double>{0, 0, -9.81}, "m/s^2", "gravity"),
        vec3_param("domain_lower", std::nullopt, "m", "lower corner of the domain: particles outside are lost"),
        vec3_param("domain_upper", std::nullopt, "m", "upper corner of the domain"),
        float_param("duration", 1.0, "s", "simulated time", 0.0, 1e6),
        float_param("fps", 30.0, "1/s", "output frame rate", 1e-3, 1e4),
        float_param("cfl", 0.4, "", "CFL number of the time step", 1e-3, 1.0),
        float_param("dt_min", 1e-6, "s", "smallest time step the adaptive step may take", 1e-12, 1.0),
        float_param("dt_max", 5e-3, "s", "largest time step", 1e-12, 1.0),
        float_param("density_tolerance", 0.05, "%", "DFSPH: mean compression allowed after the density solve", 1e-5, 10.0),
        float_param("divergence_tolerance", 0.1, "%", "DFSPH: mean density change per step from divergence", 1e-5, 100.0),
        int_param("max_iterations", 100, "DFSPH: most iterations of each pressure solve", 1, 100000),
        float_param("speed_of_sound", 0.0, "m/s", "WCSPH: speed of sound; 0 = sound_speed_factor x expected_max_speed",
                    0.0, 1e6),
        float_param("expected_max_speed", 5.0, "m/s", "WCSPH: the fastest flow expected", 1e-6, 1e5),
        float_param("sound_speed_factor", 10.0, "", "WCSPH: speed of sound over expected_max_speed", 1.0, 1e4),
        float_param("speed_limit", 100.0, "m/s", "a particle faster than this counts as a blow-up", 1e-3, 1e6),
        int_param("max_retries", 4, "halvings of a step before a blow-up stops the run", 0, 30),
        float_param("settle_time", 0.0, "s", "damped pre-roll: velocities decay while t < settle_time", 0.0, 1e6),
        enum_param("terminal", "none", {"none", "box", "halfspace"}, "where particles are removed (and counted)"),
        vec3_param("terminal_lower", std::vector<double>{0, 0, 0}, "m", "terminal box: lower corner"),
        vec3_param("terminal_upper", std::vector<double>{0, 0, 0}, "m", "terminal box: upper corner"),
        vec3_param("terminal_point", std::vector<double>{0, 0, 0}, "m", "terminal half-space: a point on its plane"),
        vec3_param("terminal_normal", std::vector<double>{1, 0, 0}, "",
                   "terminal half-space: particles with (x - point).normal > 0 are removed"),
        vec3_param("gauge_lower", std::vector<double>{0, 0, 0}, "m",
                   "pressure gauge: lower corner of the box of boundary particles it reads (gauge_upper > gauge_lower "
                   "turns it on); the area is that of their lattice columns across gravity"),
        vec3_param("gauge_upper", std::vector<double>{0, 0, 0}, "m", "pressure gauge: upper corner"),
        float_param("gauge_from", 0.0, "s", "pressure gauge: average over the steps from this time on", 0.0),
        float_param("gauge_expected", 0.0, "Pa", "pressure gauge: the expected pressure (e.g. rho0 g H); > 0 adds "
                    "the metric gauge_error", 0.0),
        float_param("memory_limit_mb", 8192.0, "MiB", "refuse a scene whose estimated memory exceeds this", 1.0, 1e9),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& p = c.params;
      if (p.get_float("dt_max") < p.get_float("dt_min")) {
        problems.push_back({"dt_max",
                            "dt_max (" + fmt(p.get_float("dt_max")) + " s) is smaller than dt_min (" +
                                fmt(p.get_float("dt_min")) + " s)",
                            "set dt_max >= dt_min"});
      }
      const auto& lo = p.get_floats("domain_lower");
      const auto& hi = p.get_floats("domain_upper");
      for (int a = 0; a < 3; ++a) {
        if (!(hi[a] > lo[a])) {
          problems.push_back({"domain_upper", "the domain needs domain_upper > domain_lower on every axis",
                              "set the domain's corners around the whole scene"});
          break;
        }
      }
      if (p.get_string("terminal") == "box") {
        const auto& tl = p.get_floats("terminal_lower");
        const auto& tu = p.get_floats("terminal_upper");
        for (int a = 0; a < 3; ++a) {
          if (!(tu[a] > tl[a])) {
            problems.push_back({"terminal_upper", "a terminal box needs terminal_upper > terminal_lower on every axis",
                                "set the corners of the region where particles leave the scene"});
            break;
          }
        }
      }
      if (p.get_string("terminal") == "halfspace") {
        const auto& n = p.get_floats("terminal_normal");
        if (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] <= 0.0) {
          problems.push_back({"terminal_normal", "the terminal half-space needs a non-zero normal",
                              "set terminal_normal to the direction the water leaves in"});
        }
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override;

 private:
  SolverParams solver_params() const;
  Params params_;
};

SolverParams SPHSolver::solver_params() const {
  const Params& p = params_;
  SolverParams s;
  s.method = p.get_string("method") == "wcsph" ? Method::wcsph : Method::dfsph;
  s.particle_radius = p.get_float("particle_radius");
  s.rest_density = p.get_float("rest_density");
  s.viscosity = p.get_float("viscosity");
  s.gravity = vec3(p, "gravity");
  s.cfl = p.get_float("cfl");
  s.dt_min = p.get_float("dt_min");
  s.dt_max = p.get_float("dt_max");
  s.density_tolerance_percent = p.get_float("density_tolerance");
  s.divergence_tolerance_percent = p.get_float("divergence_tolerance");
  s.max_density_iterations = s.max_divergence_iterations = static_cast<int>(p.get_int("max_iterations"));
  s.speed_of_sound = p.get_float("speed_of_sound");
  s.expected_max_speed = p.get_float("expected_max_speed");
  s.sound_speed_factor = p.get_float("sound_speed_factor");
  s.speed_limit = p.get_float("speed_limit");
  s.max_retries = static_cast<int>(p.get_int("max_retries"));
  s.settle_time = p.get_float("settle_time");
  s.has_domain = true;
  s.domain.lower = vec3(p, "domain_lower");
  s.domain.upper = vec3(p, "domain_upper");
  const std::string terminal = p.get_string("terminal");
  if (terminal == "box") {
    s.terminal = SolverParams::Terminal::box;
    s.terminal_box.lower = vec3(p, "terminal_lower");
    s.terminal_box.upper = vec3(p, "terminal_upper");
  } else if (terminal == "halfspace") {
    s.terminal = SolverParams::Terminal::halfspace;
    s.terminal_point = vec3(p, "terminal_point");
    s.terminal_normal = normalised(vec3(p, "terminal_normal"));
  }
  return s;
}

void SPHSolver::compute(ComputeContext& ctx) {
  const SolverParams sp = solver_params();
  const double d = 2.0 * sp.particle_radius;
  const double duration = params_.get_float("duration");
  const double fps = params_.get_float("fps");
  const double budget = params_.get_float("memory_limit_mb") * 1024.0 * 1024.0;
  const std::vector<EmitterSpec> emitters_for_origin = emitters_from_table(*ctx.input_as<Table>("emitters"));
  std::vector<BoundarySpec> boundaries_for_origin;
  if (auto b = ctx.input_as<Table>("boundaries")) boundaries_for_origin = boundaries_from_table(*b);
  const Vec3 origin = lattice_origin(emitters_for_origin, boundaries_for_origin, sp.domain.lower);
  const auto inside_domain = [&](const Vec3& x) {
    for (int a = 0; a < 3; ++a)
      if (x[a] < sp.domain.lower[a] || x[a] > sp.domain.upper[a]) return false;
    return true;
  };
  const std::string domain_text = fmt3(sp.domain.lower) + " to " + fmt3(sp.domain.upper);

  // The scene.
  const std::vector<EmitterSpec>& emitters = emitters_for_origin;
  const std::vector<BoundarySpec>& boundaries = boundaries_for_origin;

  // Memory estimate before anything is allocated.
  const auto frame_count = static_cast<std::size_t>(std::floor(duration * fps + 1e-9)) + 1;
  double fluid_estimate = 0.0;
  for (std::size_t k = 0; k < emitters.size(); ++k) {
    const EmitterSpec& e = emitters[k];
    const std::string which = "emitter " + std::to_string(k) + " (" + e.kind + ")";
    if (e.kind == "block") {
      if (!inside_domain(e.lower) || !inside_domain(e.upper)) {
        throw NodeError(which + ": the block " + fmt3(e.lower) + " to " + fmt3(e.upper) +
                            " is not inside the solver's domain " + domain_text,
                        "move the block, or widen domain_lower/domain_upper of the SPHSolver");
      }
      fluid_estimate += block_count(e, d);
    } else {
      if (!inside_domain(e.center)) {
        throw NodeError(which + ": the inlet centre " + fmt3(e.center) + " is outside the solver's domain " + domain_text,
                        "move the inlet, or widen domain_lower/domain_upper of the SPHSolver");
      }
      const double area = e.shape == "disk" ? std::numbers::pi * e.radius * e.radius : e.width * e.height;
      const double active = std::max(0.0, std::min(e.stop, duration) - e.start);
      fluid_estimate += area / (d * d) * e.speed * active / d;
    }
  }
  const auto check_budget = [&](double boundary_particles) {
    const double bytes = fluid_estimate * (kBytesPerFluidParticle + kBytesPerFrameParticle * static_cast<double>(frame_count)) +
                         boundary_particles * kBytesPerBoundaryParticle;
    if (bytes > budget) {
      throw NodeError("the scene needs about " + fmt(std::round(bytes / (1024.0 * 1024.0))) + " MiB (" +
                          fmt(std::round(fluid_estimate)) + " fluid particles over " + std::to_string(frame_count) +
                          " frames, " + fmt(boundary_particles) + " boundary particles), over memory_limit_mb " +
                          fmt(params_.get_float("memory_limit_mb")),
                      "raise particle_radius (the count falls with its cube), shorten duration, lower fps, or raise "
                      "memory_limit_mb");
    }
  };
  check_budget(0.0);

  Solver solver(sp);
  const double lattice_max = std::max(1.0, budget / kBytesPerBoundaryParticle);
  LatticeSpec lattice;
  lattice.origin = origin;
  lattice.spacing = d;
  lattice.layers = 2;
  lattice.max_particles = static_cast<std::size_t>(std::min(lattice_max, 5e8));
  std::size_t boundary_count = 0;
  std::vector<double> all_boundary;  // every boundary particle, for the in-solid filter below
  // Tests for "inside an obstacle's solid" beyond its sampled shell (box, sphere,
  // cylinder and mesh obstacles, and outside a container mesh).
  std::vector<std::function<std::vector<std::uint8_t>(std::span<const double>)>> solid_tests;
  for (std::size_t k = 0; k < boundaries.size(); ++k) {
    const BoundarySpec& b = boundaries[k];
    std::vector<double> xyz;
    try {
      if (b.shape == "box_container") {
        xyz = sample_box_container_open_top(Aabb{b.a, b.b}, lattice);
      } else if (b.shape == "open_channel") {
        xyz = sample_open_channel(Aabb{b.a, b.b}, lattice);
      } else if (b.shape == "ledge") {
        xyz = sample_ledge(Aabb{b.a, b.b}, b.ledge_x, b.drop, lattice);
      } else if (b.shape == "pipe") {
        xyz = sample_pipe(b.a, b.b, b.radius, lattice);
      } else if (b.shape == "curved_pipe") {
        xyz = sample_curved_pipe(b.a, b.axis, b.start_direction, b.bend_radius, b.angle, b.radius, lattice);
      } else if (b.shape == "box") {
        xyz = sample_box_obstacle(Aabb{b.a, b.b}, lattice);
      } else if (b.shape == "sphere") {
        xyz = sample_sphere_obstacle(b.a, b.radius, lattice);
      } else if (b.shape == "cylinder") {
        xyz = sample_cylinder_obstacle(b.a, b.b, b.radius, lattice);
      } else if (b.shape == "mesh") {
        MeshBoundaryOptions options;
        options.path = b.path;
        options.role = b.role == "container" ? MeshRole::container : MeshRole::obstacle;
        options.lattice = lattice;
        options.scale = b.scale;
        options.translate = b.translate;
        options.domain = sp.domain;
        xyz = sample_mesh_boundary(options);
      } else {
        throw NodeError("boundary " + std::to_string(k) + " has an unknown shape '" + b.shape + "'",
                        "connect the output of a Boundary or MeshBoundary node");
      }
    } catch (const std::invalid_argument& e) {
      throw NodeError("boundary " + std::to_string(k) + " (" + b.shape + "): " + e.what(),
                      "fix the Boundary's parameters; 'spillway nodes' documents each shape");
    }
    boundary_count += xyz.size() / 3;
    check_budget(static_cast<double>(boundary_count));
    all_boundary.insert(all_boundary.end(), xyz.begin(), xyz.end());
    if (b.shape == "box" || b.shape == "sphere" || b.shape == "cylinder") {
      solid_tests.push_back([b](std::span<const double> pts) {
        std::vector<std::uint8_t> in(pts.size() / 3, 0);
        for (std::size_t i = 0; i < in.size(); ++i) {
          const Vec3 p{pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]};
          bool inside = false;
          if (b.shape == "box") {
            inside = true;
            for (int a = 0; a < 3; ++a) inside = inside && p[a] >= b.a[a] && p[a] <= b.b[a];
          } else if (b.shape == "sphere") {
            double r2 = 0.0;
            for (int a = 0; a < 3; ++a) r2 += (p[a] - b.a[a]) * (p[a] - b.a[a]);
            inside = r2 <= b.radius * b.radius;
          } else {
            Vec3 u{b.b[0] - b.a[0], b.b[1] - b.a[1], b.b[2] - b.a[2]};
            const double len = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
            for (double& c : u) c /= len;
            double t = 0.0, q2 = 0.0;
            for (int a = 0; a < 3; ++a) t += (p[a] - b.a[a]) * u[a];
            for (int a = 0; a < 3; ++a) {
              const double r = p[a] - b.a[a] - t * u[a];
              q2 += r * r;
            }
            inside = t >= 0.0 && t <= len && q2 <= b.radius * b.radius;
          }
          in[i] = inside ? 1 : 0;
        }
        return in;
      });
    } else if (b.shape == "mesh") {
      MeshBoundaryOptions options;
      options.path = b.path;
      options.role = b.role == "container" ? MeshRole::container : MeshRole::obstacle;
      options.scale = b.scale;
      options.translate = b.translate;
      solid_tests.push_back([options](std::span<const double> pts) { return mesh_solid_contains(options, pts); });
    }
    if (!xyz.empty()) solver.add_boundary(xyz);
    ctx.check_cancelled();
  }

  // Water is never emitted inside a solid: a sample within half a spacing of a
  // boundary particle (in a wall's shell) or inside an obstacle is left out and
  // counted. (A block may so enclose an obstacle, as a fill around it.)
  NeighborGrid boundary_grid;
  if (!all_boundary.empty()) boundary_grid.build(std::span<const double>(all_boundary), 0.5 * d);
  std::uint64_t skipped_in_solid = 0;
  const auto drop_in_solid = [&](std::vector<double>& xyz, std::vector<double>* vel) {
    const std::size_t n = xyz.size() / 3;
    std::vector<std::uint8_t> solid(n, 0);
    if (!all_boundary.empty()) {
      for (std::size_t i = 0; i < n; ++i) {
        boundary_grid.for_each_neighbor_of_point({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]},
                                                 [&](NeighborGrid::Index) { solid[i] = 1; });
      }
    }
    for (const auto& test : solid_tests) {
      const auto in = test(xyz);
      for (std::size_t i = 0; i < n; ++i) solid[i] |= in[i];
    }
    std::size_t kept = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (solid[i]) continue;
      for (int c = 0; c < 3; ++c) {
        xyz[3 * kept + c] = xyz[3 * i + c];
        if (vel) (*vel)[3 * kept + c] = (*vel)[3 * i + c];
      }
      ++kept;
    }
    skipped_in_solid += n - kept;
    xyz.resize(3 * kept);
    if (vel) vel->resize(3 * kept);
  };

  // Initial blocks, then the inflow layers as the simulation runs.
  for (std::size_t k = 0; k < emitters.size(); ++k) {
    const EmitterSpec& e = emitters[k];
    if (e.kind != "block") continue;
    std::vector<double> xyz = block_points(e, origin, d);
    if (e.jitter > 0.0) {
      for (std::size_t i = 0; i < xyz.size(); ++i) xyz[i] += e.jitter * d * unit_noise(e.seed, k, i);
    }
    const std::size_t sampled = xyz.size() / 3;
    drop_in_solid(xyz, nullptr);
    if (sampled > 0 && xyz.empty()) {
      throw NodeError("emitter " + std::to_string(k) + " (block): all " + std::to_string(sampled) +
                          " of its particles lie inside a boundary's solid",
                      "move the block out of the obstacle or wall");
    }
    if (!xyz.empty()) solver.add_fluid(xyz);
  }
  struct Inflow {
    const EmitterSpec* spec;
    std::size_t index;
    std::vector<std::array<double, 2>> points;
    Vec3 u, w;
    double next_time;  ///< when the next layer is due at the inlet plane
    std::uint64_t layers = 0;
  };
  std::vector<Inflow> inflows;
  for (std::size_t k = 0; k < emitters.size(); ++k) {
    const EmitterSpec& e = emitters[k];
    if (e.kind != "inflow") continue;
    auto [u, w] = inlet_axes(e.direction);
    Inflow f{&e, k, inlet_points(e, d), u, w, e.start, 0};
    if (f.points.empty()) {
      throw NodeError("emitter " + std::to_string(k) + " (inflow): the inlet is smaller than one particle spacing (" +
                          fmt(d) + " m)",
                      "widen the inlet, or lower the SPHSolver's particle_radius");
    }
    inflows.push_back(std::move(f));
  }
  const auto emit_due = [&](double t) {
    for (Inflow& f : inflows) {
      const EmitterSpec& e = *f.spec;
      std::vector<double> xyz, vel;
      // Every layer due by t, placed where it has got to since it was due.
      // (kEmitSlack: an emission due within a rounding error of t is due now, so no sliver step is taken for it.)
      while (f.next_time <= t + kEmitSlack && f.next_time < e.stop && f.next_time <= duration) {
        const double advance = e.speed * std::max(0.0, t - f.next_time);
        for (std::size_t i = 0; i < f.points.size(); ++i) {
          const auto [a, b] = f.points[i];
          for (int c = 0; c < 3; ++c) {
            double x = e.center[c] + a * f.u[c] + b * f.w[c] + advance * e.direction[c];
            if (e.jitter > 0.0) x += e.jitter * d * unit_noise(e.seed, f.layers * 3 + static_cast<std::uint64_t>(c), i);
            xyz.push_back(x);
            vel.push_back(e.speed * e.direction[c]);
          }
        }
        ++f.layers;
        f.next_time = e.start + static_cast<double>(f.layers) * d / e.speed;
      }
      drop_in_solid(xyz, &vel);
      if (!xyz.empty()) solver.add_fluid(xyz, vel);
    }
  };

  // The pressure gauge: the force on the boundary particles in a box, along
  // gravity, over the box's area across gravity.
  Aabb gauge{vec3(params_, "gauge_lower"), vec3(params_, "gauge_upper")};
  bool gauge_on = true;
  for (int a = 0; a < 3; ++a) gauge_on = gauge_on && gauge.upper[a] > gauge.lower[a];
  const double gauge_from = params_.get_float("gauge_from");
  const Vec3 g_unit = normalised(sp.gravity[0] == 0 && sp.gravity[1] == 0 && sp.gravity[2] == 0 ? Vec3{0, 0, -1} : sp.gravity);
  double gauge_area = 1.0;
  if (gauge_on) {
    // The area the gauge reads over: the lattice columns (across gravity) of
    // the boundary particles inside its box, d^2 each, so a box edge that cuts
    // through a column does not bias it.
    int along = 0;
    for (int a = 1; a < 3; ++a)
      if (std::abs(g_unit[a]) > std::abs(g_unit[along])) along = a;
    const int u = along == 0 ? 1 : 0, v = along == 2 ? 1 : 2;
    std::vector<std::pair<long, long>> columns;
    for (std::size_t i = 0; i < all_boundary.size() / 3; ++i) {
      bool inside = true;
      for (int a = 0; a < 3; ++a) inside = inside && all_boundary[3 * i + a] >= gauge.lower[a] && all_boundary[3 * i + a] <= gauge.upper[a];
      if (!inside) continue;
      columns.emplace_back(std::lround((all_boundary[3 * i + u] - origin[u]) / d - 0.5),
                           std::lround((all_boundary[3 * i + v] - origin[v]) / d - 0.5));
    }
    std::sort(columns.begin(), columns.end());
    columns.erase(std::unique(columns.begin(), columns.end()), columns.end());
    if (columns.empty()) {
      throw NodeError("the pressure gauge box " + fmt3(gauge.lower) + " to " + fmt3(gauge.upper) +
                          " holds no boundary particle",
                      "put gauge_lower/gauge_upper around a patch of wall or floor, or leave them out");
    }
    gauge_area = static_cast<double>(columns.size()) * d * d;
  }
  double gauge_sum = 0.0;
  std::uint64_t gauge_samples = 0;

  // Kinematic inlets: particles within kInletDepth spacings downstream of an
  // active inlet, inside its cross-section, keep the inflow velocity (no
  // backflow through the open inlet, no pile-up against the next layer).
  constexpr double kInletDepth = 2.0;
  const auto hold_inlets = [&] {
    const double t = solver.time();
    for (const Inflow& f : inflows) {
      const EmitterSpec& e = *f.spec;
      if (t < e.start || t >= e.stop) continue;
      const double half_u = e.shape == "disk" ? e.radius : 0.5 * e.width;
      const double half_w = e.shape == "disk" ? e.radius : 0.5 * e.height;
      const Vec3 v{e.speed * e.direction[0], e.speed * e.direction[1], e.speed * e.direction[2]};
      const auto x = solver.positions();
      for (std::size_t i = 0; i < solver.size(); ++i) {
        double along = 0.0, a = 0.0, b = 0.0;
        for (int c = 0; c < 3; ++c) {
          const double r = x[3 * i + c] - e.center[c];
          along += r * e.direction[c];
          a += r * f.u[c];
          b += r * f.w[c];
        }
        if (along < -0.5 * d || along > kInletDepth * d) continue;
        const bool inside = e.shape == "disk" ? a * a + b * b <= e.radius * e.radius
                                              : std::abs(a) <= half_u && std::abs(b) <= half_w;
        if (inside) solver.set_velocity(i, v);
      }
    }
  };

  // Frames.
  std::vector<ParticleFrames::FramePtr> frames;
  frames.reserve(frame_count);
  const auto started = std::chrono::steady_clock::now();
  emit_due(0.0);
  frames.push_back(std::make_shared<Particles>(solver.frame()));
  for (std::size_t k = 1; k < frame_count; ++k) {
    const double t_frame = static_cast<double>(k) / fps;
    while (solver.time() < t_frame) {
      ctx.check_cancelled();
      // Steps end at the next emission so new layers enter at their exact place.
      double t_next = t_frame;
      for (const Inflow& f : inflows) {
        if (f.next_time > solver.time() + kEmitSlack && f.next_time < f.spec->stop) t_next = std::min(t_next, f.next_time);
      }
      try {
        solver.step(t_next > solver.time() ? t_next : t_frame);
        if (gauge_on && solver.time() >= gauge_from) {
          const auto f = solver.boundary_force(gauge);
          gauge_sum += (f[0] * g_unit[0] + f[1] * g_unit[1] + f[2] * g_unit[2]) / gauge_area;
          ++gauge_samples;
        }
      } catch (const SimulationBlowUp& e) {
        throw NodeError(std::string(e.what()) + " (frame " + std::to_string(k) + " of " +
                            std::to_string(frame_count - 1) + " was being computed; no frame past the blow-up is output)",
                        "see the message for what to change");
      }
      emit_due(solver.time());
      hold_inlets();
    }
    frames.push_back(std::make_shared<Particles>(solver.frame()));
    ctx.progress(static_cast<double>(k) / static_cast<double>(frame_count - 1));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();

  const SolverMetrics& m = solver.metrics();
  ctx.metric("steps", static_cast<double>(m.steps));
  ctx.metric("retries", static_cast<double>(m.retries));
  ctx.metric("dt_min", m.dt_min);
  ctx.metric("dt_mean", m.dt_mean);
  ctx.metric("dt_max", m.dt_max);
  ctx.metric("density_error_mean", m.density_error_mean);
  ctx.metric("density_error_max", m.density_error_max);
  ctx.metric("density_error_predicted_mean", m.density_error_predicted_mean);
  ctx.metric("density_iterations_mean", m.density_iterations_mean);
  ctx.metric("density_iterations_max", m.density_iterations_max);
  ctx.metric("divergence_iterations_mean", m.divergence_iterations_mean);
  ctx.metric("divergence_iterations_max", m.divergence_iterations_max);
  ctx.metric("particles_emitted", static_cast<double>(m.particles_added));
  ctx.metric("particles_alive", static_cast<double>(solver.size()));
  ctx.metric("particles_removed", static_cast<double>(m.particles_removed));
  ctx.metric("particles_lost", static_cast<double>(m.particles_lost));
  ctx.metric("boundary_particles", static_cast<double>(solver.boundary_size()));
  ctx.metric("particles_skipped_in_solid", static_cast<double>(skipped_in_solid));
  ctx.metric("simulation_seconds", seconds);
  double particle_steps = 0.0;
  for (const auto& f : frames) particle_steps += static_cast<double>(f->size());
  if (m.steps > 0 && particle_steps > 0.0) {
    // Mean particles per frame times steps: the cost per particle-step.
    ctx.metric("us_per_particle_step", 1e6 * seconds / (static_cast<double>(m.steps) * particle_steps / frames.size()));
  }
  if (gauge_on && gauge_samples > 0) {
    const double pressure = gauge_sum / static_cast<double>(gauge_samples);
    ctx.metric("gauge_pressure", pressure);
    const double expected = params_.get_float("gauge_expected");
    if (expected > 0.0) ctx.metric("gauge_error", std::abs(pressure - expected) / expected);
  }
  ctx.set_output("frames", std::make_shared<ParticleFrames>(fps, 0.0, std::move(frames)));
}

SPILLWAY_REGISTER_NODE(SPHSolver);

}  // namespace spillway::sph
