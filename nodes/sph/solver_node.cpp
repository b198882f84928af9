// The SPHSolver node: simulates the water of its emitters against its
// boundaries and outputs particle frames at a frame rate (solver.hpp holds the
// numerics; this file turns a scene into solver calls).
#include <algorithm>
#include <chrono>
#include <functional>
#include <span>
#include <cmath>
#include <numbers>
#include <optional>
#include <sstream>

#include "spillway/common/param_builders.hpp"
#include "mesh_boundary.hpp"
#include "neighbor_grid.hpp"
#include "scene.hpp"
#include "scene_checks.hpp"
#include "shapes.hpp"
#include "solver.hpp"
#include "solver_checkpoint.hpp"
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

/// A parameter that does not change the output (it stays out of the cache key).
ParamSpec not_in_key(ParamSpec p) {
  p.invalidates = false;
  return p;
}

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
  const BlockLattice lattice = block_lattice(e, origin, d);
  const std::array<long, 3>& first = lattice.first;
  const std::array<long, 3>& last = lattice.last;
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
/// Every recorded frame is kept until the output is made, even an empty one (~220 bytes
/// with its bookkeeping): 1e6 frames is hours of simulated time at any frame rate anyone
/// stores, and 220 MB before a single particle. More is refused when the graph loads.
constexpr double kMaxFrames = 1e6;
constexpr double kBytesPerFrame = 256.0;

/// A test of points against one solid: 1 where a point (N*3 xyz) lies inside it.
using SolidTest = std::function<std::vector<std::uint8_t>(std::span<const double>)>;

/// The SolidTest of a point-wise `contains(p)`.
template <class Contains>
SolidTest pointwise(Contains contains) {
  return [contains](std::span<const double> pts) {
    std::vector<std::uint8_t> in(pts.size() / 3, 0);
    for (std::size_t i = 0; i < in.size(); ++i) {
      in[i] = contains(Vec3{pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]}) ? 1 : 0;
    }
    return in;
  };
}

/// The lattice of a sphere obstacle: half the fluid's spacing, the same thickness (twice the layers). On
/// the fluid's lattice a ball a few spacings across is a few dozen particles whose outer ones lie up to a
/// spacing inside its surface, with gaps between them, each a fluid particle's volume at most (psi's cap):
/// water that reaches it short of its rest density (the recirculation behind a ball at water's viscosity,
/// splashes) feels no pressure until the ball's few particles make up the difference, and in the gaps that
/// is 7-9 mm inside a ball of 0.04 m at r = 0.01 m (graphs/validation/ball_in_pipe.yaml). At half the
/// spacing the volumes psi = rho0 / sum W stay under the cap, and the depth at which the ball gives a
/// particle a given density varies by 1 mm round it instead of 5: no particle enters it.
LatticeSpec half_spacing(LatticeSpec lattice) {
  lattice.spacing *= 0.5;
  lattice.layers *= 2;
  return lattice;
}

/// A mesh boundary's file, role and placement (no lattice, no domain).
MeshBoundaryOptions mesh_options(const BoundarySpec& b) {
  MeshBoundaryOptions options;
  options.path = b.path;
  options.role = b.role == "container" ? MeshRole::container : MeshRole::obstacle;
  options.scale = b.scale;
  options.translate = b.translate;
  return options;
}

/// How the solver turns each boundary shape into boundary particles, and, for
/// solids, the test for a point inside the solid beyond the sampled shell (water
/// is not emitted there). The one place a Boundary's shape name is looked up.
struct BoundaryShape {
  const char* name;
  std::vector<double> (*sample)(const BoundarySpec&, const LatticeSpec&, const Aabb& domain);
  SolidTest (*solid)(const BoundarySpec&);  ///< null: nothing solid beyond the shell (containers, pipes)
};

const BoundaryShape kBoundaryShapes[] = {
    {"box_container",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) { return sample_box_container_open_top({b.a, b.b}, l); },
     nullptr},
    {"open_channel",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) { return sample_open_channel({b.a, b.b}, l); },
     nullptr},
    {"ledge",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) {
       return sample_ledge({b.a, b.b}, b.ledge_x, b.drop, l);
     },
     nullptr},
    {"pipe", [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) { return sample_pipe(b.a, b.b, b.radius, l); },
     nullptr},
    {"curved_pipe",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) {
       return sample_curved_pipe(b.a, b.axis, b.start_direction, b.bend_radius, b.angle, b.radius, l);
     },
     nullptr},
    {"box", [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) { return sample_box_obstacle({b.a, b.b}, l); },
     [](const BoundarySpec& b) {
       return pointwise([box = Aabb{b.a, b.b}](const Vec3& p) { return box_contains(box, p); });
     }},
    {"sphere",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) {
       return sample_sphere_obstacle(b.a, b.radius, half_spacing(l));
     },
     [](const BoundarySpec& b) {
       return pointwise([c = b.a, r = b.radius](const Vec3& p) { return sphere_contains(c, r, p); });
     }},
    {"cylinder",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb&) {
       return sample_cylinder_obstacle(b.a, b.b, b.radius, l);
     },
     [](const BoundarySpec& b) {
       return pointwise([a = b.a, e = b.b, r = b.radius](const Vec3& p) { return cylinder_contains(a, e, r, p); });
     }},
    {"mesh",
     [](const BoundarySpec& b, const LatticeSpec& l, const Aabb& domain) {
       MeshBoundaryOptions options = mesh_options(b);
       options.lattice = l;
       options.domain = domain;
       return sample_mesh_boundary(options);
     },
     [](const BoundarySpec& b) {
       return SolidTest([options = mesh_options(b)](std::span<const double> pts) {
         return mesh_solid_contains(options, pts);
       });
     }},
};

const BoundaryShape* find_boundary_shape(const std::string& name) {
  for (const BoundaryShape& s : kBoundaryShapes) {
    if (name == s.name) return &s;
  }
  return nullptr;
}

/// An inflow emitter while the simulation runs.
struct Inflow {
  const EmitterSpec* spec;
  std::size_t index;
  std::vector<std::array<double, 2>> points;
  Vec3 u, w;
  double next_time;  ///< when the next layer is due at the inlet plane
  std::uint64_t layers = 0;
  std::size_t outside_per_layer = 0;  ///< inlet points left out of every layer (outside its container)
};

/// The pressure gauge: the force on the boundary particles in a box, along
/// gravity, over the box's area across gravity, averaged over the steps from `from` on.
struct Gauge {
  Aabb box;
  bool on = true;
  double from = 0.0;
  Vec3 g_unit{};
  double area = 1.0;
  double sum = 0.0;
  std::uint64_t samples = 0;
};

/// One evaluation of an SPHSolver: the scene read from the inputs and checked,
/// the solver with its boundaries and initial water, the inflows and the gauge,
/// then the time loop that records the frames, and the metrics.
class SolverRun {
 public:
  SolverRun(const Params& params, const SolverParams& sp, ComputeContext& ctx);

  /// Checks the emitters against the domain and the memory limit, then builds
  /// the solver: boundaries, blocks of water, inflows, gauge.
  void build_scene();
  /// Simulates and records every frame.
  void simulate();
  void report_metrics() const;
  void warn_at_iteration_cap(const SolverMetrics& m) const;
  void warn_compression(const SolverMetrics& m) const;
  std::vector<ParticleFrames::FramePtr> take_frames() { return std::move(frames_); }

 private:
  void estimate_fluid();
  void check_budget(double boundary_particles) const;
  void add_boundaries();
  std::vector<double> sample_boundary(std::size_t k, const BoundarySpec& b, const LatticeSpec& lattice) const;
  void drop_in_solid(std::vector<double>& xyz, std::vector<double>* vel);
  /// Marks (in `drop`) the samples `xyz` of emitter k that lie outside a container whose fluid region
  /// holds some of them (and inside no container), counts them and warns; `what` names the samples.
  void drop_outside_containers(std::size_t k, std::span<const double> xyz, std::vector<std::uint8_t>& drop,
                               const std::string& what);
  /// Marks (in `drop`) block k's lattice points that are an earlier block's too, counts them and warns.
  void drop_overlapping(std::size_t k, std::span<const double> xyz, std::vector<std::uint8_t>& drop);
  /// Block k's samples: its lattice points less those outside its container or in an earlier
  /// block, jittered, less those in a solid.
  std::vector<double> block_samples(std::size_t k);
  /// Relaxes the blocks' particles (some jittered) before t = 0 (relax_start).
  void relax_blocks(std::vector<std::vector<double>>& blocks);
  void add_blocks();
  void make_inflows();
  void warn_inflow_speeds() const;
  void record_frame();
  void emit_due(double t);
  void hold_inlets();
  void make_gauge();
  void advance_to_frame(std::size_t k);
  double next_step_end(double t_frame) const;
  /// Frame 0 (emitted and recorded), or the state of the latest checkpoint; the frame to compute next.
  std::size_t start_or_resume();
  /// After frame k: a checkpoint when checkpoint_every simulated seconds or checkpoint_minutes have passed.
  void checkpoint_if_due(std::size_t k);
  RunCheckpoint snapshot(std::size_t k) const;
  void restore(RunCheckpoint c);

  const Params& params_;
  const SolverParams sp_;
  ComputeContext& ctx_;
  const double d_;
  const double duration_;
  const double fps_;
  const double budget_;
  std::vector<EmitterSpec> emitters_;
  std::vector<BoundarySpec> boundaries_;
  Vec3 origin_{};
  std::size_t frame_count_ = 0;
  double fluid_estimate_ = 0.0;
  std::optional<Solver> solver_;
  std::vector<double> all_boundary_;  ///< every boundary particle, for the in-solid filter
  /// Tests for "inside an obstacle's solid" beyond its sampled shell (box, sphere,
  /// cylinder and mesh obstacles, and outside a container mesh).
  std::vector<SolidTest> solid_tests_;
  NeighborGrid boundary_grid_;
  std::uint64_t skipped_in_solid_ = 0;
  /// The container primitives' fluid regions, with their boundary's index.
  std::vector<std::pair<std::size_t, ContainerRegion>> containers_;
  std::uint64_t skipped_outside_container_ = 0;
  std::uint64_t skipped_overlapping_ = 0;
  std::optional<RelaxationResult> relaxation_;
  double speed_max_ = 0.0;  ///< the fastest particle over the recorded frames
  std::vector<Inflow> inflows_;
  Gauge gauge_;
  std::vector<ParticleFrames::FramePtr> frames_;
  /// The compression of the frames as written (from their densities).
  struct FrameError {
    double mean_sum = 0.0, mean_max = 0.0, particle_max = 0.0;
    std::size_t frames = 0;
  } frame_error_;
  double seconds_ = 0.0;
  /// When the last checkpoint was taken (or the run started), simulated and by the clock.
  double checkpoint_time_ = 0.0;
  std::chrono::steady_clock::time_point checkpoint_clock_ = std::chrono::steady_clock::now();
  std::uint64_t steps_before_ = 0;  ///< steps taken before this run resumed (simulation_seconds does not cover them)
};

SolverRun::SolverRun(const Params& params, const SolverParams& sp, ComputeContext& ctx)
    : params_(params),
      sp_(sp),
      ctx_(ctx),
      d_(2.0 * sp.particle_radius),
      duration_(params.get_float("duration")),
      fps_(params.get_float("fps")),
      budget_(params.get_float("memory_limit_mb") * 1024.0 * 1024.0) {
  emitters_ = emitters_from_table(*ctx.input_as<Table>("emitters"));
  if (auto b = ctx.input_as<Table>("boundaries")) boundaries_ = boundaries_from_table(*b);
  origin_ = lattice_origin(emitters_, boundaries_, sp_.domain.lower);
}

void SolverRun::build_scene() {
  // Memory estimate before anything is allocated.
  frame_count_ = static_cast<std::size_t>(std::floor(duration_ * fps_ + 1e-9)) + 1;
  estimate_fluid();
  check_budget(0.0);
  SolverParams params = sp_;
  params.interrupt = [this] { ctx_.check_cancelled(); };  // within a step too: one of a large scene takes seconds
  solver_.emplace(params);
  add_boundaries();
  // Water is never emitted inside a solid: a sample within half a spacing of a
  // boundary particle (in a wall's shell) or inside an obstacle is left out and
  // counted. (A block may so enclose an obstacle, as a fill around it.)
  if (!all_boundary_.empty()) boundary_grid_.build(std::span<const double>(all_boundary_), 0.5 * d_);
  // Initial blocks, then the inflow layers as the simulation runs.
  add_blocks();
  make_inflows();
  make_gauge();
}

/// The fluid particles the emitters will make in all, after checking each lies in the domain.
void SolverRun::estimate_fluid() {
  const auto inside_domain = [&](const Vec3& x) {
    for (int a = 0; a < 3; ++a)
      if (x[a] < sp_.domain.lower[a] || x[a] > sp_.domain.upper[a]) return false;
    return true;
  };
  const std::string domain_text = fmt3(sp_.domain.lower) + " to " + fmt3(sp_.domain.upper);
  for (std::size_t k = 0; k < emitters_.size(); ++k) {
    const EmitterSpec& e = emitters_[k];
    const std::string which = "emitter " + std::to_string(k) + " (" + e.kind + ")";
    if (e.kind == "block") {
      if (!inside_domain(e.lower) || !inside_domain(e.upper)) {
        throw NodeError(which + ": the block " + fmt3(e.lower) + " to " + fmt3(e.upper) +
                            " is not inside the solver's domain " + domain_text,
                        "move the block, or widen domain_lower/domain_upper of the SPHSolver");
      }
      fluid_estimate_ += block_count(e, d_);
    } else {
      if (!inside_domain(e.center)) {
        throw NodeError(which + ": the inlet centre " + fmt3(e.center) + " is outside the solver's domain " + domain_text,
                        "move the inlet, or widen domain_lower/domain_upper of the SPHSolver");
      }
      const double area = e.shape == "disk" ? std::numbers::pi * e.radius * e.radius : e.width * e.height;
      const double active = std::max(0.0, std::min(e.stop, duration_) - e.start);
      fluid_estimate_ += area / (d_ * d_) * e.speed * active / d_;
    }
  }
}

void SolverRun::check_budget(double boundary_particles) const {
  const double bytes =
      fluid_estimate_ * (kBytesPerFluidParticle + kBytesPerFrameParticle * static_cast<double>(frame_count_)) +
      boundary_particles * kBytesPerBoundaryParticle + kBytesPerFrame * static_cast<double>(frame_count_);
  if (bytes > budget_) {
    throw NodeError("the scene needs about " + fmt(std::round(bytes / (1024.0 * 1024.0))) + " MiB (" +
                        fmt(std::round(fluid_estimate_)) + " fluid particles over " + std::to_string(frame_count_) +
                        " frames, " + fmt(boundary_particles) + " boundary particles), over memory_limit_mb " +
                        fmt(params_.get_float("memory_limit_mb")),
                    "raise particle_radius (the count falls with its cube), shorten duration, lower fps, or raise "
                    "memory_limit_mb");
  }
}

void SolverRun::add_boundaries() {
  const double lattice_max = std::max(1.0, budget_ / kBytesPerBoundaryParticle);
  LatticeSpec lattice;
  lattice.origin = origin_;
  lattice.spacing = d_;
  lattice.layers = 2;
  lattice.max_particles = static_cast<std::size_t>(std::min(lattice_max, 5e8));
  std::size_t boundary_count = 0;
  for (std::size_t k = 0; k < boundaries_.size(); ++k) {
    const BoundarySpec& b = boundaries_[k];
    const std::vector<double> xyz = sample_boundary(k, b, lattice);
    ctx_.check_cancelled();  // before add_boundary's neighbour grid, as large again
    boundary_count += xyz.size() / 3;
    check_budget(static_cast<double>(boundary_count));
    all_boundary_.insert(all_boundary_.end(), xyz.begin(), xyz.end());
    const BoundaryShape* shape = find_boundary_shape(b.shape);
    if (shape->solid) solid_tests_.push_back(shape->solid(b));
    if (auto region = ContainerRegion::of(b)) containers_.emplace_back(k, *region);
    if (!xyz.empty()) solver_->add_boundary(xyz);
    ctx_.check_cancelled();
  }
}

std::vector<double> SolverRun::sample_boundary(std::size_t k, const BoundarySpec& b, const LatticeSpec& lattice) const {
  try {
    const BoundaryShape* shape = find_boundary_shape(b.shape);
    if (!shape) {
      throw NodeError("boundary " + std::to_string(k) + " has an unknown shape '" + b.shape + "'",
                      "connect the output of a Boundary or MeshBoundary node");
    }
    return shape->sample(b, lattice, sp_.domain);
  } catch (const std::invalid_argument& e) {
    throw NodeError("boundary " + std::to_string(k) + " (" + b.shape + "): " + e.what(),
                    "fix the Boundary's parameters; 'spillway nodes' documents each shape");
  }
}

/// Leaves out (and counts) the samples in a wall's shell or inside a solid; `vel` follows `xyz`.
void SolverRun::drop_in_solid(std::vector<double>& xyz, std::vector<double>* vel) {
  const std::size_t n = xyz.size() / 3;
  std::vector<std::uint8_t> solid(n, 0);
  if (!all_boundary_.empty()) {
    for (std::size_t i = 0; i < n; ++i) {
      boundary_grid_.for_each_neighbor_of_point({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]},
                                                [&](NeighborGrid::Index) { solid[i] = 1; });
    }
  }
  for (const auto& test : solid_tests_) {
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
  skipped_in_solid_ += n - kept;
  xyz.resize(3 * kept);
  if (vel) vel->resize(3 * kept);
}

/// Where a container's fluid region is, in words for a warning.
std::string container_extent(const BoundarySpec& b) {
  if (b.shape == "pipe" || b.shape == "curved_pipe") return "within its radius " + fmt(b.radius) + " m of its axis";
  std::string text = "a = " + fmt3(b.a) + " to b = " + fmt3(b.b);
  if (b.shape == "box_container") text += " (open at the top)";
  return text;
}

void SolverRun::drop_outside_containers(std::size_t k, std::span<const double> xyz, std::vector<std::uint8_t>& drop,
                                        const std::string& what) {
  if (containers_.empty()) return;
  const std::size_t n = xyz.size() / 3;
  // side[c * n + i]: where sample i lies relative to container c.
  std::vector<ContainerSide> side(containers_.size() * n);
  std::vector<std::uint8_t> holds(containers_.size(), 0), in_any(n, 0);
  for (std::size_t c = 0; c < containers_.size(); ++c) {
    for (std::size_t i = 0; i < n; ++i) {
      side[c * n + i] = containers_[c].second.side({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
      if (side[c * n + i] == ContainerSide::inside) holds[c] = in_any[i] = 1;
    }
  }
  // Only against containers the emitter is in (water beside or above one may be meant), and
  // never where another container holds the sample (a pipe that opens into a tank).
  const EmitterSpec& e = emitters_[k];
  for (std::size_t c = 0; c < containers_.size(); ++c) {
    if (!holds[c]) continue;
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (drop[i] || in_any[i] || side[c * n + i] != ContainerSide::outside) continue;
      drop[i] = 1;
      ++count;
    }
    if (count == 0) continue;
    const std::size_t b = containers_[c].first;
    const BoundarySpec& spec = boundaries_[b];
    const std::string thing = e.kind == "block" ? "the block" : "the inlet";
    ctx_.warning("emitter " + std::to_string(k) + " (" + e.kind + ") reaches outside boundary " + std::to_string(b) +
                 " (" + spec.shape + "): " + std::to_string(count) + " of its " + std::to_string(n) + " " + what +
                 " lie outside the container (in or behind its walls, where they would fall outside it) and are left "
                 "out; move " + thing + " inside the container (" + container_extent(spec) + "), or make it smaller (" +
                 (e.kind == "block" ? "lower/upper" : e.shape == "disk" ? "radius" : "width/height") +
                 "); the metric particles_skipped_outside_container counts them");
  }
}

void SolverRun::drop_overlapping(std::size_t k, std::span<const double> xyz, std::vector<std::uint8_t>& drop) {
  const std::size_t n = xyz.size() / 3;
  for (std::size_t j = 0; j < k; ++j) {
    if (emitters_[j].kind != "block") continue;
    const BlockLattice earlier = block_lattice(emitters_[j], origin_, d_);
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (drop[i] || !earlier.contains(lattice_index({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}, origin_, d_)))
        continue;
      drop[i] = 1;
      ++count;
    }
    if (count == 0) continue;
    skipped_overlapping_ += count;
    ctx_.warning("emitter " + std::to_string(k) + " (block) overlaps emitter " + std::to_string(j) + " (block): " +
                 std::to_string(count) + " of its " + std::to_string(n) + " samples are emitter " + std::to_string(j) +
                 "'s too and are left out, so the blocks fill their union once (coincident particles would blow up "
                 "in the first step); nothing to change for an L-shaped or stepped fill, else make the blocks' "
                 "lower/upper disjoint; the metric particles_skipped_overlapping counts them");
  }
}

std::vector<double> SolverRun::block_samples(std::size_t k) {
  const EmitterSpec& e = emitters_[k];
  std::vector<double> xyz = block_points(e, origin_, d_);
  const std::size_t sampled = xyz.size() / 3;
  // On the lattice points, before the jitter (which is drawn per lattice point, kept or not).
  std::vector<std::uint8_t> drop(sampled, 0);
  drop_overlapping(k, xyz, drop);
  const std::size_t overlapping = static_cast<std::size_t>(std::count(drop.begin(), drop.end(), 1));
  drop_outside_containers(k, xyz, drop, "samples");
  skipped_outside_container_ += static_cast<std::size_t>(std::count(drop.begin(), drop.end(), 1)) - overlapping;
  if (e.jitter > 0.0) {
    for (std::size_t i = 0; i < xyz.size(); ++i) xyz[i] += e.jitter * d_ * unit_noise(e.seed, k, i);
  }
  std::size_t kept = 0;
  for (std::size_t i = 0; i < sampled; ++i) {
    if (drop[i]) continue;
    for (int c = 0; c < 3; ++c) xyz[3 * kept + c] = xyz[3 * i + c];
    ++kept;
  }
  xyz.resize(3 * kept);
  drop_in_solid(xyz, nullptr);
  if (kept > 0 && xyz.empty()) {
    throw NodeError("emitter " + std::to_string(k) + " (block): all " + std::to_string(kept) +
                        " of its particles lie inside a boundary's solid",
                    "move the block out of the obstacle or wall");
  }
  return xyz;
}

/// Relaxation sweeps of jittered blocks before t = 0, at most, and the worst compression (rho / rho0 - 1)
/// they stop at: 0.1%, because WCSPH turns a compression delta into speeds of about c delta (0.05 m/s at
/// c = 50 m/s). The coarse dam break at jitter 0.3 (1,200 particles) needs 6 sweeps.
constexpr int kRelaxSweeps = 20;
constexpr double kRelaxTarget = 0.001;

void SolverRun::relax_blocks(std::vector<std::vector<double>>& blocks) {
  std::vector<double> all;
  for (const auto& b : blocks) all.insert(all.end(), b.begin(), b.end());
  relaxation_ = relax_start(sp_, all_boundary_, all, kRelaxSweeps, kRelaxTarget);
  if (!relaxation_->applied) return;
  std::size_t at = 0;
  for (auto& b : blocks) {
    std::copy(all.begin() + static_cast<std::ptrdiff_t>(at), all.begin() + static_cast<std::ptrdiff_t>(at + b.size()),
              b.begin());
    at += b.size();
  }
}

void SolverRun::add_blocks() {
  std::vector<std::vector<double>> blocks;
  bool jittered = false;
  for (std::size_t k = 0; k < emitters_.size(); ++k) {
    if (emitters_[k].kind != "block") continue;
    blocks.push_back(block_samples(k));
    jittered = jittered || (emitters_[k].jitter > 0.0 && !blocks.back().empty());
  }
  // Jittered particles start as close as (1 - 2 jitter) d: moved apart first, at rest.
  if (jittered) relax_blocks(blocks);
  for (const auto& xyz : blocks) {
    if (!xyz.empty()) solver_->add_fluid(xyz);
  }
}

void SolverRun::make_inflows() {
  for (std::size_t k = 0; k < emitters_.size(); ++k) {
    const EmitterSpec& e = emitters_[k];
    if (e.kind != "inflow") continue;
    auto [u, w] = inlet_axes(e.direction);
    Inflow f{&e, k, inlet_points(e, d_), u, w, e.start, 0};
    if (f.points.empty()) {
      throw NodeError("emitter " + std::to_string(k) + " (inflow): the inlet is smaller than one particle spacing (" +
                          fmt(d_) + " m)",
                      "widen the inlet, or lower the SPHSolver's particle_radius");
    }
    // The inlet points outside its container are left out of every layer.
    std::vector<double> plane;
    for (const auto& [a, b] : f.points) {
      for (int c = 0; c < 3; ++c) plane.push_back(e.center[c] + a * f.u[c] + b * f.w[c]);
    }
    std::vector<std::uint8_t> drop(f.points.size(), 0);
    drop_outside_containers(k, plane, drop, "inlet points");
    std::size_t kept = 0;
    for (std::size_t i = 0; i < f.points.size(); ++i) {
      if (!drop[i]) f.points[kept++] = f.points[i];
    }
    f.outside_per_layer = f.points.size() - kept;
    f.points.resize(kept);
    inflows_.push_back(std::move(f));
  }
  warn_inflow_speeds();
}

void SolverRun::warn_inflow_speeds() const {
  for (const Inflow& f : inflows_) {
    const std::string w = inflow_speed_warning(f.index, *f.spec, sp_, solver_->speed_of_sound());
    if (!w.empty()) ctx_.warning(w);
  }
}

void SolverRun::emit_due(double t) {
  for (Inflow& f : inflows_) {
    const EmitterSpec& e = *f.spec;
    std::vector<double> xyz, vel;
    // Every layer due by t, placed where it has got to since it was due.
    // (kEmitSlack: an emission due within a rounding error of t is due now, so no sliver step is taken for it.)
    while (f.next_time <= t + kEmitSlack && f.next_time < e.stop && f.next_time <= duration_) {
      const double advance = e.speed * std::max(0.0, t - f.next_time);
      for (std::size_t i = 0; i < f.points.size(); ++i) {
        const auto [a, b] = f.points[i];
        for (int c = 0; c < 3; ++c) {
          double x = e.center[c] + a * f.u[c] + b * f.w[c] + advance * e.direction[c];
          if (e.jitter > 0.0) x += e.jitter * d_ * unit_noise(e.seed, f.layers * 3 + static_cast<std::uint64_t>(c), i);
          xyz.push_back(x);
          vel.push_back(e.speed * e.direction[c]);
        }
      }
      ++f.layers;
      skipped_outside_container_ += f.outside_per_layer;
      f.next_time = e.start + static_cast<double>(f.layers) * d_ / e.speed;
    }
    drop_in_solid(xyz, &vel);
    if (!xyz.empty()) solver_->add_fluid(xyz, vel);
  }
}

/// Kinematic inlets: particles within kInletDepth spacings downstream of an
/// active inlet, inside its cross-section, keep the inflow velocity (no
/// backflow through the open inlet, no pile-up against the next layer).
void SolverRun::hold_inlets() {
  constexpr double kInletDepth = 2.0;
  Solver& solver = *solver_;
  const double t = solver.time();
  for (const Inflow& f : inflows_) {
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
      if (along < -0.5 * d_ || along > kInletDepth * d_) continue;
      const bool inside = e.shape == "disk" ? a * a + b * b <= e.radius * e.radius
                                            : std::abs(a) <= half_u && std::abs(b) <= half_w;
      if (inside) solver.set_velocity(i, v);
    }
  }
}

void SolverRun::make_gauge() {
  Gauge& g = gauge_;
  g.box = Aabb{vec3(params_, "gauge_lower"), vec3(params_, "gauge_upper")};
  for (int a = 0; a < 3; ++a) g.on = g.on && g.box.upper[a] > g.box.lower[a];
  g.from = params_.get_float("gauge_from");
  const Vec3& gravity = sp_.gravity;
  g.g_unit = normalised(gravity[0] == 0 && gravity[1] == 0 && gravity[2] == 0 ? Vec3{0, 0, -1} : gravity);
  if (!g.on) return;
  // The area the gauge reads over: the lattice columns (across gravity) of
  // the boundary particles inside its box, d^2 each, so a box edge that cuts
  // through a column does not bias it.
  int along = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(g.g_unit[a]) > std::abs(g.g_unit[along])) along = a;
  const int u = along == 0 ? 1 : 0, v = along == 2 ? 1 : 2;
  std::vector<std::pair<long, long>> columns;
  for (std::size_t i = 0; i < all_boundary_.size() / 3; ++i) {
    const Vec3 x{all_boundary_[3 * i], all_boundary_[3 * i + 1], all_boundary_[3 * i + 2]};
    if (!box_contains(g.box, x)) continue;
    columns.emplace_back(std::lround((x[u] - origin_[u]) / d_ - 0.5), std::lround((x[v] - origin_[v]) / d_ - 0.5));
  }
  std::sort(columns.begin(), columns.end());
  columns.erase(std::unique(columns.begin(), columns.end()), columns.end());
  if (columns.empty()) {
    throw NodeError("the pressure gauge box " + fmt3(g.box.lower) + " to " + fmt3(g.box.upper) +
                        " holds no boundary particle",
                    "put gauge_lower/gauge_upper around a patch of wall or floor, or leave them out");
  }
  g.area = static_cast<double>(columns.size()) * d_ * d_;
}

void SolverRun::simulate() {
  // Not reserved for frame_count_: a run that stops early (cancelled, blown up) holds
  // only the frames it made.
  const auto started = std::chrono::steady_clock::now();
  const std::size_t first = start_or_resume();
  for (std::size_t k = first; k < frame_count_; ++k) {
    advance_to_frame(k);
    record_frame();
    checkpoint_if_due(k);
    ctx_.progress(static_cast<double>(k) / static_cast<double>(frame_count_ - 1));
  }
  seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
}

std::size_t SolverRun::start_or_resume() {
  checkpoint_clock_ = std::chrono::steady_clock::now();
  if (auto saved = ctx_.load_latest_checkpoint()) {
    try {
      restore(decode_checkpoint(saved->state));
      ctx_.metric("resumed_from_time", saved->position);
      checkpoint_time_ = solver_->time();
      steps_before_ = solver_->metrics().steps;
      return frames_.size();
    } catch (const std::exception& e) {
      ctx_.warning("its checkpoint at t = " + fmt(saved->position) + " s cannot be resumed (" + e.what() +
                   "); simulating from t = 0 instead");
    }
  }
  emit_due(0.0);
  record_frame();
  return 1;
}

void SolverRun::checkpoint_if_due(std::size_t k) {
  if (k + 1 >= frame_count_) return;  // the output itself is stored next
  const double every = params_.get_float("checkpoint_every");
  const double minutes = params_.get_float("checkpoint_minutes");
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - checkpoint_clock_).count();
  const bool by_time = every > 0.0 && solver_->time() - checkpoint_time_ >= every - kEmitSlack;
  const bool by_clock = minutes > 0.0 && waited >= 60.0 * minutes;
  if (!by_time && !by_clock) return;
  // Taken between steps, from a copy: the run goes on exactly as without it.
  ctx_.save_checkpoint(solver_->time(), encode_checkpoint(snapshot(k), fps_));
  checkpoint_time_ = solver_->time();
  checkpoint_clock_ = std::chrono::steady_clock::now();  // the minutes count computing, not writing
}

RunCheckpoint SolverRun::snapshot(std::size_t k) const {
  RunCheckpoint c;
  c.frame = k;
  c.solver = solver_->state();
  for (const Inflow& f : inflows_) {
    c.inflow_next_time.push_back(f.next_time);
    c.inflow_layers.push_back(f.layers);
  }
  c.skipped_in_solid = skipped_in_solid_;
  c.skipped_outside_container = skipped_outside_container_;
  c.skipped_overlapping = skipped_overlapping_;
  c.speed_max = speed_max_;
  c.gauge_sum = gauge_.sum;
  c.gauge_samples = gauge_.samples;
  c.frame_error_mean_sum = frame_error_.mean_sum;
  c.frame_error_mean_max = frame_error_.mean_max;
  c.frame_error_particle_max = frame_error_.particle_max;
  c.frame_error_frames = frame_error_.frames;
  c.frames = frames_;
  return c;
}

// The scene (boundaries, blocks, inflows, gauge) is built again as the interrupted run built it;
// what changed since t = 0 comes from the checkpoint.
void SolverRun::restore(RunCheckpoint c) {
  if (c.inflow_next_time.size() != inflows_.size() || c.inflow_layers.size() != inflows_.size() ||
      c.frame + 1 >= frame_count_)
    throw std::runtime_error("it was written for another scene");
  solver_->restore(std::move(c.solver));
  for (std::size_t i = 0; i < inflows_.size(); ++i) {
    inflows_[i].next_time = c.inflow_next_time[i];
    inflows_[i].layers = c.inflow_layers[i];
  }
  skipped_in_solid_ = c.skipped_in_solid;
  skipped_outside_container_ = c.skipped_outside_container;
  skipped_overlapping_ = c.skipped_overlapping;
  speed_max_ = c.speed_max;
  gauge_.sum = c.gauge_sum;
  gauge_.samples = c.gauge_samples;
  frame_error_.mean_sum = c.frame_error_mean_sum;
  frame_error_.mean_max = c.frame_error_mean_max;
  frame_error_.particle_max = c.frame_error_particle_max;
  frame_error_.frames = c.frame_error_frames;
  frames_ = std::move(c.frames);
}

/// Keeps the solver's state as the next frame, and its fastest particle.
void SolverRun::record_frame() {
  frames_.push_back(std::make_shared<Particles>(solver_->frame()));
  const auto v = frames_.back()->velocities();
  for (std::size_t i = 0; i + 2 < v.size(); i += 3) {
    const double s2 = static_cast<double>(v[i]) * v[i] + static_cast<double>(v[i + 1]) * v[i + 1] +
                      static_cast<double>(v[i + 2]) * v[i + 2];
    speed_max_ = std::max(speed_max_, std::sqrt(s2));
  }
  // The compression of the frame as written (its densities): mean over particles of max(rho/rho0 - 1, 0), and
  // the worst particle.
  const auto rho = frames_.back()->density();
  double sum = 0.0, worst = 0.0;
  for (const float r : rho) {
    const double e = std::max(static_cast<double>(r) / sp_.rest_density - 1.0, 0.0);
    sum += e;
    worst = std::max(worst, e);
  }
  if (!rho.empty()) {
    const double mean = sum / static_cast<double>(rho.size());
    frame_error_.mean_sum += mean;
    frame_error_.mean_max = std::max(frame_error_.mean_max, mean);
    frame_error_.particle_max = std::max(frame_error_.particle_max, worst);
    ++frame_error_.frames;
  }
}

/// Where the next step ends: at the next emission, so that new layers enter at
/// their exact place, else at the frame.
double SolverRun::next_step_end(double t_frame) const {
  const double now = solver_->time();
  double t_next = t_frame;
  for (const Inflow& f : inflows_) {
    if (f.next_time > now + kEmitSlack && f.next_time < f.spec->stop) t_next = std::min(t_next, f.next_time);
  }
  return t_next > now ? t_next : t_frame;
}

/// Steps to frame k's time, emitting, holding the inlets and reading the gauge
/// after every step; a blow-up stops the run and says which frame it was in.
void SolverRun::advance_to_frame(std::size_t k) {
  Solver& solver = *solver_;
  const double t_frame = static_cast<double>(k) / fps_;
  while (solver.time() < t_frame) {
    ctx_.check_cancelled();
    try {
      solver.step(next_step_end(t_frame));
      if (gauge_.on && solver.time() >= gauge_.from) {
        const auto f = solver.boundary_force(gauge_.box);
        const Vec3& g = gauge_.g_unit;
        gauge_.sum += (f[0] * g[0] + f[1] * g[1] + f[2] * g[2]) / gauge_.area;
        ++gauge_.samples;
      }
    } catch (const SimulationBlowUp& e) {
      throw NodeError(std::string(e.what()) + " (frame " + std::to_string(k) + " of " +
                          std::to_string(frame_count_ - 1) + " was being computed; no frame past the blow-up is output)",
                      "see the message for what to change");
    }
    emit_due(solver.time());
    hold_inlets();
  }
}

/// DFSPH bounds the density error by its tolerance only where its solve converged: say so when some
/// steps stopped at the iteration cap instead, with the errors actually reached.
void SolverRun::warn_at_iteration_cap(const SolverMetrics& m) const {
  if (m.density_solves_at_cap == 0) return;
  ctx_.warning("DFSPH's density solve stopped at max_iterations (" + std::to_string(sp_.max_density_iterations) +
               ") in " + std::to_string(m.density_solves_at_cap) + " of " + std::to_string(m.steps) +
               " steps, not at density_tolerance: there the water is more compressed than the tolerance allows "
               "(mean density error over the run " + fmt(100.0 * m.density_error_mean) + "%, worst particle " +
               fmt(100.0 * m.density_error_particle_max) + "%); raise max_iterations, or lower cfl or dt_max so that "
               "each step needs fewer iterations");
}

/// The compression the steps actually left (densities recomputed from the positions after each step), against
/// what the method promises: DFSPH its density_tolerance, and no particle past 5% for either method.
void SolverRun::warn_compression(const SolverMetrics& m) const {
  constexpr double kParticleLimit = 0.05;
  const double tolerance = 0.01 * sp_.density_tolerance_percent;
  const bool dfsph = sp_.method == Method::dfsph;
  const std::string measured = "mean density error over the steps " + fmt(100.0 * m.density_error_mean) +
                               "% (worst step " + fmt(100.0 * m.density_error_max) + "%), worst particle " +
                               fmt(100.0 * m.density_error_particle_max) + "%";
  if (dfsph && m.density_error_mean > 2.0 * tolerance) {
    ctx_.warning("the water is more compressed than DFSPH's density_tolerance (" + fmt(sp_.density_tolerance_percent) +
                 "%) promises: " + measured + " after the steps (the solve bounds its linear prediction; the step "
                 "it cannot foresee adds the rest); lower cfl or dt_max, or lower density_tolerance");
  } else if (m.density_error_particle_max > kParticleLimit) {
    ctx_.warning("some water is compressed more than 5%: " + measured + "; " +
                 (dfsph ? std::string("lower cfl or dt_max (a large first step from rest compresses corners most)")
                        : std::string("raise speed_of_sound (or expected_max_speed), or lower cfl")));
  }
}

void SolverRun::report_metrics() const {
  const Solver& solver = *solver_;
  const SolverMetrics& m = solver.metrics();
  ctx_.metric("steps", static_cast<double>(m.steps));
  ctx_.metric("retries", static_cast<double>(m.retries));
  ctx_.metric("dt_min", m.dt_min);
  ctx_.metric("dt_mean", m.dt_mean);
  ctx_.metric("dt_max", m.dt_max);
  ctx_.metric("density_error_mean", m.density_error_mean);
  ctx_.metric("density_error_max", m.density_error_max);
  ctx_.metric("density_error_particle_max", m.density_error_particle_max);
  ctx_.metric("density_error_predicted_mean", m.density_error_predicted_mean);
  ctx_.metric("density_error_predicted_max", m.density_error_predicted_max);
  ctx_.metric("density_solves_at_cap", static_cast<double>(m.density_solves_at_cap));
  ctx_.metric("density_iterations_mean", m.density_iterations_mean);
  ctx_.metric("density_iterations_max", m.density_iterations_max);
  ctx_.metric("divergence_iterations_mean", m.divergence_iterations_mean);
  ctx_.metric("divergence_iterations_max", m.divergence_iterations_max);
  ctx_.metric("particles_emitted", static_cast<double>(m.particles_added));
  ctx_.metric("particles_alive", static_cast<double>(solver.size()));
  ctx_.metric("particles_removed", static_cast<double>(m.particles_removed));
  ctx_.metric("particles_lost", static_cast<double>(m.particles_lost));
  ctx_.metric("boundary_particles", static_cast<double>(solver.boundary_size()));
  ctx_.metric("particles_skipped_in_solid", static_cast<double>(skipped_in_solid_));
  ctx_.metric("particles_skipped_outside_container", static_cast<double>(skipped_outside_container_));
  ctx_.metric("particles_skipped_overlapping", static_cast<double>(skipped_overlapping_));
  if (relaxation_) {
    ctx_.metric("start_relaxation_sweeps", relaxation_->applied ? relaxation_->sweeps : 0.0);
    if (relaxation_->applied) ctx_.metric("start_relaxation_compression", relaxation_->compression_after);
  }
  ctx_.metric("speed_max", speed_max_);
  if (sp_.method == Method::wcsph) ctx_.metric("mach_max", speed_max_ / solver.speed_of_sound());
  if (const std::string w = measured_speed_warning(speed_max_, sp_, solver.speed_of_sound()); !w.empty()) {
    ctx_.warning(w);
  }
  ctx_.metric("simulation_seconds", seconds_);
  const SolverProfile& prof = solver.profile();
  ctx_.metric("seconds_neighbors", prof.neighbors);
  ctx_.metric("seconds_density", prof.density);
  ctx_.metric("seconds_forces", prof.forces);
  ctx_.metric("seconds_pressure_solve", prof.pressure);
  ctx_.metric("seconds_divergence_solve", prof.divergence);
  ctx_.metric("seconds_other", prof.other);
  double particle_steps = 0.0;
  for (const auto& f : frames_) particle_steps += static_cast<double>(f->size());
  if (m.steps > steps_before_ && particle_steps > 0.0) {
    // Mean particles per frame times steps (this run's, if it resumed): the cost per particle-step.
    ctx_.metric("us_per_particle_step", 1e6 * seconds_ /
                                            (static_cast<double>(m.steps - steps_before_) * particle_steps / frames_.size()));
  }
  warn_at_iteration_cap(m);
  warn_compression(m);
  if (frame_error_.frames > 0) {
    ctx_.metric("frame_density_error_mean", frame_error_.mean_sum / static_cast<double>(frame_error_.frames));
    ctx_.metric("frame_density_error_mean_max", frame_error_.mean_max);
    ctx_.metric("frame_density_error_particle_max", frame_error_.particle_max);
  }
  if (gauge_.on && gauge_.samples > 0) {
    const double pressure = gauge_.sum / static_cast<double>(gauge_.samples);
    ctx_.metric("gauge_pressure", pressure);
    const double expected = params_.get_float("gauge_expected");
    if (expected > 0.0) ctx_.metric("gauge_error", std::abs(pressure - expected) / expected);
  }
}

}  // namespace

/// The explicit viscosity is stable for dt <= 0.125 d^2 / nu: a viscosity whose bound lies under dt_min cannot
/// be followed by the step (the solver refuses it too; here it is said at load time, with the parameter).
static std::optional<ParamProblem> viscous_bound_problem(const Params& p) {
  const double d = 2.0 * p.get_float("particle_radius");
  const double nu = p.get_float("viscosity");
  const bool physical = p.get_string("viscosity_model") == "physical";
  const double c = p.get_float("speed_of_sound") > 0.0 ? p.get_float("speed_of_sound")
                                                       : p.get_float("sound_speed_factor") * p.get_float("expected_max_speed");
  const double fluid = nu + (physical ? p.get_float("artificial_viscosity") * c * d / 10.0 : 0.0);
  const double nu_max = std::max(fluid, physical ? p.get_float("wall_friction") * nu : 0.0);
  if (!(nu_max > 0.0)) return std::nullopt;
  const double bound = 0.125 * d * d / nu_max;
  const double dt_min = p.get_float("dt_min");
  if (bound >= dt_min) return std::nullopt;
  return ParamProblem{"viscosity",
                      "a kinematic viscosity of " + fmt(nu_max) + " m^2/s needs time steps of at most 0.125 d^2 / nu = " +
                          fmt(bound) + " s at particle_radius " + fmt(p.get_float("particle_radius")) +
                          " m, below dt_min (" + fmt(dt_min) + " s): every step would be unstable",
                      "lower viscosity below " + fmt(0.125 * d * d / dt_min) + " m^2/s, or dt_min below " + fmt(bound) +
                          " s (the steps then follow the bound; the run gets slower)"};
}

class SPHSolver final : public Node {
 public:
  explicit SPHSolver(const Params& p) : params_(p) {}

  // Long but declarative: the node's documentation, ports, parameter list and their checks, one entry each.
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "SPHSolver";
    s.category = "sph";
    s.version = "4";  // 4: sphere obstacles sampled at half the spacing; 3: particles stored in cell order (last bits)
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
        "are left out and counted (a block may enclose an obstacle). Nor outside its container: the samples of "
        "an emitter that is partly inside a box container (open top), open channel, ledge, pipe or curved pipe "
        "that lie beside that container's fluid region (in or behind its walls; not past an open end, and not "
        "inside another container) are left out with a warning; an emitter wholly outside every container is "
        "left alone (water may fall beside one). Overlapping blocks fill their union once: a later block leaves "
        "out the lattice points of an earlier one, with a warning naming both (an L-shaped fill from two blocks "
        "works). Jittered blocks are relaxed before t = 0: DFSPH density sweeps with gravity off and velocities "
        "dropped after each (at most 20, until no particle is compressed by over 0.1%), so they start at rest "
        "density and at rest. Warnings when an inflow is faster than expected_max_speed or (WCSPH) over Mach 0.1 "
        "at the speed of sound, and when the fastest particle over the frames is. Metrics: steps, dt statistics, "
        "density errors, solver iterations, particles emitted, alive, removed, lost, skipped in solids, skipped "
        "outside containers, skipped overlapping; speed_max (m/s, over the frames), mach_max (WCSPH); "
        "start_relaxation_sweeps and start_relaxation_compression (jittered blocks); where the solver's time "
        "went, in wall-clock seconds: seconds_neighbors (grid and neighbour lists), seconds_density (densities, "
        "kernel gradients, DFSPH factors), seconds_forces (viscosity, gravity; WCSPH's pressure force; DFSPH's "
        "warm-start step of the density solve, summed in the viscosity's pass), "
        "seconds_pressure_solve and seconds_divergence_solve (DFSPH), seconds_other (step size, integration, "
        "blow-up checks). Ctrl-C is checked between the phases of a step and the solves' iterations. "
        "Checkpoints (checkpoint_every, checkpoint_minutes; neither enters the cache key): the whole state of the "
        "run and the frames so far, kept in the cache as entries of their own (none in --cache read-only or off "
        "mode; a failed write only warns) and removed once the frames are stored; a run interrupted or killed "
        "resumes from the latest, says so on stderr and in the metric resumed_from_time (s), and gives the "
        "same frames, bit for bit, as one never interrupted.";
    s.inputs = {PortSpec{"emitters", Table::type(), "the water sources (Emitter)", false},
                PortSpec{"boundaries", Table::type(), "walls and obstacles (Boundary, MeshBoundary)", true}};
    s.outputs = {PortSpec{"frames", ParticleFrames::type(), "the particle frames", false}};
    s.params = {
        enum_param("method", "dfsph", {"dfsph", "wcsph"}, "pressure solver"),
        float_param("particle_radius", 0.01, "m", "r: particle spacing is 2r, kernel support 4r", 1e-6, 10.0),
        float_param("rest_density", 1000.0, "kg/m^3", "rest density of the water", 1.0, 1e5),
        float_param("viscosity", 1.0e-6, "m^2/s",
                    "kinematic viscosity nu (water at 20 C: 1.0e-6; the Reynolds number is U L / nu)", 0.0, 100.0),
        enum_param("viscosity_model", "physical", {"physical", "fixed"},
                   "physical: nu plus Monaghan's artificial viscosity alpha c d / 10 on approaching pairs and wall "
                   "friction; fixed: nu alone on every pair, free-slip walls (the form before version 2)"),
        float_param("artificial_viscosity", 0.01, "",
                    "physical model: Monaghan's alpha (0.01 as DualSPHysics recommends for near-irrotational flow); "
                    "nu_art = alpha c d / 10, c the speed of sound (both methods), d = 2 particle_radius",
                    0.0, 10.0),
        float_param("wall_friction", 1.0, "",
                    "physical model: the walls' viscosity over `viscosity` (1: no-slip-like boundary viscosity "
                    "with the water's nu; the artificial term is not applied at walls; 0: free-slip)", 0.0, 10.0),
        vec3_param("gravity", std::vector<double>{0, 0, -9.81}, "m/s^2", "gravity"),
        vec3_param("domain_lower", std::nullopt, "m", "lower corner of the domain: particles outside are lost"),
        vec3_param("domain_upper", std::nullopt, "m", "upper corner of the domain"),
        float_param("duration", 1.0, "s", "simulated time; duration x fps + 1 frames are recorded, at most 1,000,000",
                    0.0, 1e6),
        float_param("fps", 30.0, "1/s", "output frame rate", 1e-3, 1e4),
        float_param("cfl", 0.3, "", "CFL number of the time step (0.3: no particle over 3% compressed in the dam "
                    "break, docs/validation.md)", 1e-3, 1.0),
        float_param("dt_min", 1e-6, "s", "smallest time step the adaptive step may take", 1e-12, 1.0),
        float_param("dt_max", 2e-3, "s", "largest time step (2 ms: a 5 ms first step from rest compressed single "
                    "particles 30% in the dam break's corner)", 1e-12, 1.0),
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
        float_param("settle_rate", 20.0, "1/s", "damped pre-roll: velocities decay by exp(-settle_rate dt) per step", 0.0, 1e6),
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
        not_in_key(float_param("checkpoint_every", 0.0, "s",
                               "a checkpoint (resumable state) every this many simulated seconds, at a frame; "
                               "0 = none by simulated time", 0.0, 1e6)),
        not_in_key(float_param("checkpoint_minutes", 5.0, "min",
                               "a checkpoint after this many minutes of computing since the last (whichever of the "
                               "two comes first); 0 = none by the clock", 0.0, 1e6)),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& p = c.params;
      if (auto problem = viscous_bound_problem(p)) problems.push_back(*problem);
      if (const double frames = std::floor(p.get_float("duration") * p.get_float("fps") + 1e-9) + 1; frames > kMaxFrames) {
        problems.push_back({"duration",
                            "duration x fps gives " + std::to_string(static_cast<long long>(frames)) +
                                " frames, more than the " + std::to_string(static_cast<long long>(kMaxFrames)) +
                                " an SPHSolver records (every frame is kept in memory)",
                            "shorten duration to at most " + fmt((kMaxFrames - 1) / p.get_float("fps")) +
                                " s at fps " + fmt(p.get_float("fps")) + ", or lower fps"});
      }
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
  s.viscosity_model = p.get_string("viscosity_model") == "fixed" ? ViscosityModel::fixed : ViscosityModel::physical;
  s.artificial_viscosity = p.get_float("artificial_viscosity");
  s.wall_friction = p.get_float("wall_friction");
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
  s.settle_rate = p.get_float("settle_rate");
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
  SolverRun run(params_, solver_params(), ctx);
  run.build_scene();
  run.simulate();
  run.report_metrics();
  ctx.set_output("frames", std::make_shared<ParticleFrames>(params_.get_float("fps"), 0.0, run.take_frames()));
}

SPILLWAY_REGISTER_NODE(SPHSolver);

}  // namespace spillway::sph
