// The SPH solver (see solver.hpp for the methods and their references).
#include "solver.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <tuple>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "kernels.hpp"
#include "neighbor_grid.hpp"
#include "pair_loops.hpp"

namespace spillway::sph {

namespace {

using Index = NeighborGrid::Index;

/// Sums over particles are reduced in fixed chunks (never by thread), then the
/// chunk sums in order: the result does not depend on the thread count.
constexpr std::size_t kReduceChunk = 2048;

template <class F>
void parallel_each(std::size_t n, const F& f) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) f(i);
  });
}

/// Returns {sum, max} of f(i) over [0, n), deterministic.
template <class F>
std::pair<double, double> parallel_sum_max(std::size_t n, const F& f) {
  const std::size_t chunks = (n + kReduceChunk - 1) / kReduceChunk;
  std::vector<double> sums(chunks, 0.0), maxs(chunks, -std::numeric_limits<double>::infinity());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) {
      double s = 0.0, m = -std::numeric_limits<double>::infinity();
      const std::size_t end = std::min(n, (c + 1) * kReduceChunk);
      for (std::size_t i = c * kReduceChunk; i < end; ++i) {
        const double value = f(i);
        s += value;
        m = std::max(m, value);
      }
      sums[c] = s;
      maxs[c] = m;
    }
  });
  double s = 0.0, m = -std::numeric_limits<double>::infinity();
  for (std::size_t c = 0; c < chunks; ++c) {
    s += sums[c];
    m = std::max(m, maxs[c]);
  }
  return {s, m};
}

Eigen::Vector3d load(const std::vector<double>& a, std::size_t i) { return {a[3 * i], a[3 * i + 1], a[3 * i + 2]}; }
Eigen::Vector3d loadf(const std::vector<float>& a, std::size_t i) {
  return {static_cast<double>(a[3 * i]), static_cast<double>(a[3 * i + 1]), static_cast<double>(a[3 * i + 2])};
}
/// sum_j (kr_i + kr_j) m gradW_ij over list i: the DFSPH solves' pressure step. Scalar and inline, as
/// the density rate's loop: both are bound by streaming the lists (an index and a gradient a pair), and
/// AVX2 forms of them, called a particle at a time, were no faster.
[[gnu::always_inline]] inline Eigen::Vector3d stiffness_sum(const std::vector<Index>& offsets,
                                                            const std::vector<Index>& indices,
                                                            const std::vector<float>& grad,
                                                            const std::vector<double>& kr, std::size_t i) {
  const double ki = kr[i];
  Eigen::Vector3d dv = Eigen::Vector3d::Zero();
  for (Index k = offsets[i]; k < offsets[i + 1]; ++k) dv += (ki + kr[indices[k]]) * loadf(grad, k);
  return dv;
}
void store(std::vector<double>& a, std::size_t i, const Eigen::Vector3d& v) {
  a[3 * i] = v.x();
  a[3 * i + 1] = v.y();
  a[3 * i + 2] = v.z();
}

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument("SPH solver: " + message);
}
bool finite_positive(double x) { return std::isfinite(x) && x > 0.0; }

/// Neighbour counts below this (3-D) are treated as under-supported: no
/// divergence correction and no low-density blow-up test (Bender's SPlisHSPlasH uses 20).
constexpr Index kFullSupport = 20;

}  // namespace

struct Solver::Work {
  explicit Work(double h) : kernel(h) {}
  CubicSpline kernel;
  NeighborGrid fluid_grid, boundary_grid;
  NeighborGrid::ListScratch list_scratch;   ///< the lists' gathering buffers, kept across steps
  std::vector<Index> f_offsets, f_indices;  ///< fluid-fluid neighbours, sorted by index
  std::vector<float> f_grad;                ///< m gradW_ij per pair, xyz (float: half the memory traffic)
  std::vector<Index> b_offsets, b_indices;  ///< fluid-boundary neighbours
  std::vector<float> b_grad;                ///< psi_b gradW_ib per pair, xyz
  std::vector<double> kappa_over_rho;       ///< per-iteration kappa_i / rho_i
  /// DFSPH: the density solve's warm-start step sum_j (k_i + k_j) m gradW_ij + k_i wall_grad_i, k = kappa / rho,
  /// summed in the viscosity's pass over the lists (one pass fewer a step)
  std::vector<double> warm_dv;
  std::vector<double> wall_grad;            ///< per particle sum_b psi_b gradW_ib, xyz (constant within a step)
  std::vector<double> alpha;                ///< DFSPH factor
  std::vector<double> accel;                ///< N*3
  std::vector<double> source;               ///< per-particle solver source term
  std::vector<double> kappa;                ///< per-iteration stiffness
  std::vector<double> wall_p_over_rho2;     ///< WCSPH, extrapolated walls: p_b / rho_b^2 per boundary particle
  std::vector<double> wall_weight;          ///< scratch of the extrapolation
  std::vector<double> ranked_xyz;           ///< the positions in id order, which the fluid grid is built from
  std::vector<Index> permutation;           ///< slot s takes the particle at permutation[s]; removal scratch
  std::vector<double> scratch;              ///< a permuted array before it is swapped in
  std::vector<std::uint64_t> scratch_ids;
  /// The state at a step's start, for a retry: kept across steps (fresh copies were fresh pages, a
  /// fault each 4 KiB, at every step).
  struct Saved {
    std::vector<std::uint64_t> ids;
    std::vector<std::uint32_t> order;
    std::vector<double> x, v, rho, p, kappa_density, kappa_divergence;
  } saved;
};

namespace {

/// a[s] = a[from[s]] for per-particle arrays of `width` values (a gather through scratch).
template <class T>
void permute(std::vector<T>& a, std::size_t width, const std::vector<Index>& from, std::vector<T>& scratch) {
  scratch.resize(a.size());
  parallel_each(from.size(), [&](std::size_t s) {
    for (std::size_t k = 0; k < width; ++k) scratch[width * s + k] = a[width * from[s] + k];
  });
  a.swap(scratch);
}

}  // namespace

Solver::Solver(const SolverParams& params) : params_(params) {
  const SolverParams& p = params_;
  require(finite_positive(p.particle_radius), "particle_radius must be positive and finite");
  require(finite_positive(p.rest_density), "rest_density must be positive and finite");
  require(std::isfinite(p.gravity[0]) && std::isfinite(p.gravity[1]) && std::isfinite(p.gravity[2]),
          "gravity must be finite");
  require(std::isfinite(p.viscosity) && p.viscosity >= 0.0, "viscosity must be >= 0 and finite");
  require(finite_positive(p.cfl) && p.cfl <= 1.0, "cfl must be in (0, 1]");
  require(finite_positive(p.viscous_factor), "viscous_factor must be positive");
  require(finite_positive(p.force_factor), "force_factor must be positive");
  require(finite_positive(p.dt_min), "dt_min must be positive");
  require(finite_positive(p.dt_max), "dt_max must be positive");
  require(p.dt_max >= p.dt_min, "dt_max (" + std::to_string(p.dt_max) + ") must be >= dt_min (" +
                                    std::to_string(p.dt_min) + ")");
  require(finite_positive(p.density_tolerance_percent), "density_tolerance_percent must be positive");
  require(finite_positive(p.divergence_tolerance_percent), "divergence_tolerance_percent must be positive");
  require(p.max_density_iterations >= 1 && p.max_divergence_iterations >= 1, "max iterations must be >= 1");
  require(p.max_retries >= 0, "max_retries must be >= 0");
  require(std::isfinite(p.settle_time) && p.settle_time >= 0.0, "settle_time must be >= 0");
  require(std::isfinite(p.settle_rate) && p.settle_rate >= 0.0, "settle_rate must be >= 0");
  require(finite_positive(p.speed_limit), "speed_limit must be positive");
  require(p.bad_density_share >= 0.0 && p.bad_density_share < 1.0, "bad_density_share must be in [0, 1)");
  if (p.has_domain) {
    for (int a = 0; a < 3; ++a) {
      require(std::isfinite(p.domain.lower[a]) && std::isfinite(p.domain.upper[a]) &&
                  p.domain.upper[a] > p.domain.lower[a],
              "domain must be finite with upper > lower on every axis");
    }
  }
  if (p.speed_of_sound > 0.0) {
    require(std::isfinite(p.speed_of_sound), "speed_of_sound must be finite");
    sound_speed_ = p.speed_of_sound;
  } else {
    require(finite_positive(p.expected_max_speed) && finite_positive(p.sound_speed_factor),
            "set speed_of_sound, or expected_max_speed and sound_speed_factor, positive");
    sound_speed_ = p.sound_speed_factor * p.expected_max_speed;
  }
  require(std::isfinite(p.artificial_viscosity) && p.artificial_viscosity >= 0.0 && p.artificial_viscosity <= 10.0,
          "artificial_viscosity must be in [0, 10]");
  require(std::isfinite(p.wall_friction) && p.wall_friction >= 0.0 && p.wall_friction <= 10.0,
          "wall_friction must be in [0, 10]");
  // The explicit viscosity is stable only for dt <= viscous_factor d^2 / nu: a
  // step that dt_min holds above that bound would blow up, whatever the retries.
  const double nu_max = max_kinematic_viscosity();
  if (nu_max > 0.0) {
    const double bound = p.viscous_factor * spacing() * spacing() / nu_max;
    if (bound < p.dt_min) {
      std::ostringstream why;
      why << "viscosity: the explicit viscosity needs steps of at most " << p.viscous_factor << " d^2 / nu = " << bound
          << " s (nu = " << nu_max << " m^2/s, d = " << spacing() << " m), below dt_min = " << p.dt_min
          << " s, so every step would be unstable; lower the viscosity below "
          << p.viscous_factor * spacing() * spacing() / p.dt_min << " m^2/s or dt_min below " << bound << " s";
      require(false, why.str());
    }
  }
  work_ = std::make_unique<Work>(support_radius());
  // Mass from the kernel sum over a full cubic lattice at the rest spacing.
  const double d = spacing();
  double lattice_sum = 0.0;
  for (int k = -2; k <= 2; ++k)
    for (int j = -2; j <= 2; ++j)
      for (int i = -2; i <= 2; ++i) lattice_sum += work_->kernel.W(d * std::sqrt(double(i * i + j * j + k * k)));
  mass_ = p.rest_density / lattice_sum;
}

double Solver::artificial_kinematic_viscosity() const {
  if (params_.viscosity_model != ViscosityModel::physical) return 0.0;
  return params_.artificial_viscosity * sound_speed_ * spacing() / 10.0;
}

double Solver::max_kinematic_viscosity() const {
  const double fluid = params_.viscosity + artificial_kinematic_viscosity();
  const double wall = params_.viscosity_model == ViscosityModel::physical ? params_.wall_friction * params_.viscosity : 0.0;
  return std::max(fluid, wall);
}

Solver::~Solver() = default;
Solver::Solver(Solver&&) noexcept = default;
Solver& Solver::operator=(Solver&&) noexcept = default;

void Solver::add_boundary(std::span<const double> xyz) {
  require(xyz.size() % 3 == 0, "boundary positions must be N*3 numbers");
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    require(std::isfinite(xyz[i]), "boundary particle " + std::to_string(i / 3) + " has a non-finite coordinate");
  }
  boundary_xyz_.insert(boundary_xyz_.end(), xyz.begin(), xyz.end());
  const std::size_t nb = boundary_size();
  Work& w = *work_;
  w.boundary_grid.build(std::span<const double>(boundary_xyz_), support_radius());
  w.boundary_grid.prepare_point_queries();  // queried at every step's rebuild, from every fluid particle
  boundary_psi_.assign(nb, 0.0);
  parallel_each(nb, [&](std::size_t b) {
    double sum = w.kernel.W0();
    w.boundary_grid.for_each_neighbor(b, [&](Index, double r2) { sum += w.kernel.W(std::sqrt(r2)); });
    // Akinci's psi corrects over-dense sampling. Shells are sampled at least a
    // kernel support thick, so a wall particle's missing neighbours beyond the
    // shell are not a sampling deficit: psi never exceeds a fluid particle's
    // rest volume times rho0 (its mass), which keeps a fluid lattice next to a
    // lattice wall at rest density instead of a few % over it.
    boundary_psi_[b] = std::min(params_.rest_density / sum, mass_);
  });
  neighbors_valid_ = false;
}

std::uint64_t Solver::add_fluid(std::span<const double> xyz, std::span<const double> velocity) {
  require(xyz.size() % 3 == 0, "fluid positions must be N*3 numbers");
  require(velocity.empty() || velocity.size() == xyz.size(), "fluid velocities must be empty or as many as positions");
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    require(std::isfinite(xyz[i]), "fluid particle " + std::to_string(i / 3) + " (of those added) has a non-finite position");
    require(velocity.empty() || std::isfinite(velocity[i]),
            "fluid particle " + std::to_string(i / 3) + " (of those added) has a non-finite velocity");
  }
  const std::size_t n = xyz.size() / 3;
  const std::uint64_t first = next_id_;
  // The newest ids rank last; they are placed in cell order at the next rebuild.
  for (std::size_t i = 0; i < n; ++i) order_.push_back(static_cast<std::uint32_t>(ids_.size() + i));
  for (std::size_t i = 0; i < n; ++i) ids_.push_back(next_id_++);
  x_.insert(x_.end(), xyz.begin(), xyz.end());
  if (velocity.empty()) {
    v_.resize(x_.size(), 0.0);
  } else {
    v_.insert(v_.end(), velocity.begin(), velocity.end());
  }
  rho_.resize(ids_.size(), params_.rest_density);
  p_.resize(ids_.size(), 0.0);
  kappa_density_.resize(ids_.size(), 0.0);
  kappa_divergence_.resize(ids_.size(), 0.0);
  metrics_.particles_added += n;
  neighbors_valid_ = false;
  views_.fresh = false;
  return first;
}

const Solver::Views& Solver::views() const {
  if (views_.fresh) return views_;
  const std::size_t n = size();
  Views& out = views_;
  out.ids.resize(n);
  out.x.resize(3 * n);
  out.v.resize(3 * n);
  out.rho.resize(n);
  out.p.resize(n);
  for (std::size_t r = 0; r < n; ++r) {
    const std::size_t i = order_[r];
    out.ids[r] = ids_[i];
    out.rho[r] = rho_[i];
    out.p[r] = p_[i];
    for (int a = 0; a < 3; ++a) {
      out.x[3 * r + a] = x_[3 * i + a];
      out.v[3 * r + a] = v_[3 * i + a];
    }
  }
  out.fresh = true;
  return out;
}

const SolverMetrics& Solver::metrics() const {
  metrics_.particles_alive = ids_.size();
  return metrics_;
}

void Solver::ensure_neighbors() {
  if (!neighbors_valid_) update_neighbors_and_density();
}

Solver::Clock::time_point Solver::lap(double& slot, Clock::time_point since) {
  const Clock::time_point now = Clock::now();
  slot += std::chrono::duration<double>(now - since).count();
  return now;
}

void Solver::sort_particles_by_cell() {
  Work& w = *work_;
  const std::size_t n = size();
  // Built from the positions in id order: the grid's stable sort then orders each cell by id, so
  // the cell order depends on the positions and ids alone, not on the order the arrays were in.
  w.ranked_xyz.resize(3 * n);
  parallel_each(n, [&](std::size_t r) {
    for (int a = 0; a < 3; ++a) w.ranked_xyz[3 * r + a] = x_[3 * order_[r] + a];
  });
  w.fluid_grid.build(std::span<const double>(w.ranked_xyz), support_radius());
  const std::span<const Index> ranks = w.fluid_grid.sorted_order();
  w.permutation.resize(n);
  parallel_each(n, [&](std::size_t s) { w.permutation[s] = order_[ranks[s]]; });
  permute(x_, 3, w.permutation, w.scratch);
  permute(v_, 3, w.permutation, w.scratch);
  permute(rho_, 1, w.permutation, w.scratch);
  permute(p_, 1, w.permutation, w.scratch);
  permute(kappa_density_, 1, w.permutation, w.scratch);
  permute(kappa_divergence_, 1, w.permutation, w.scratch);
  permute(ids_, 1, w.permutation, w.scratch_ids);
  parallel_each(n, [&](std::size_t s) { order_[ranks[s]] = static_cast<std::uint32_t>(s); });
}

void Solver::find_boundary_neighbors() {
  // One batched query of the boundary grid, in the fluid's cell order: consecutive particles share
  // their cells' ranges. Each particle's list is in the boundary grid's order.
  Work& w = *work_;
  if (boundary_size() == 0) {
    w.b_offsets.assign(size() + 1, 0);
    w.b_indices.clear();
  } else {
    w.boundary_grid.find_all_of_points(std::span<const double>(x_), w.b_offsets, w.b_indices, &w.list_scratch);
  }
  w.b_grad.resize(3 * w.b_indices.size() + pair_loops::kGradPadding);
}

void Solver::update_neighbors_and_density() {
  Work& w = *work_;
  const std::size_t n = size();
  Clock::time_point t = Clock::now();
  sort_particles_by_cell();
  // The arrays are in the grid's slot order now, so slots are indices.
  w.fluid_grid.find_all_by_slot(w.f_offsets, w.f_indices, &w.list_scratch);
  check_interrupt();
  w.f_grad.resize(3 * w.f_indices.size() + pair_loops::kGradPadding);
  find_boundary_neighbors();
  t = lap(profile_.neighbors, t);
  // One pass a particle over its lists: the density, each pair's premultiplied gradient, their sums
  // over the fluid and over the wall (the boundary does not move, so within a step every wall term of
  // the pressure solves is a multiple of the latter) and DFSPH's factor alpha, from the gradients as
  // stored (float). The same sums in the same order as separate passes, a third of the list reads.
  rho_.resize(n);
  w.wall_grad.resize(3 * n);
  const bool dfsph = params_.method == Method::dfsph;
  if (dfsph) w.alpha.resize(n);
  const double alpha_floor = 1e-9 * mass_ * mass_ / std::pow(support_radius(), 8);
  parallel_each(n, [&](std::size_t i) {
    // The pairs' arithmetic (a square root and a division each) in pair_loops, four pairs at a time.
    pair_loops::DensitySums f;
    f.rho = mass_ * w.kernel.W0();
    pair_loops::density_list(w.kernel, &x_[3 * i], x_.data(), w.f_indices.data(), w.f_offsets[i], w.f_offsets[i + 1],
                             mass_, nullptr, w.f_grad.data(), true, f);
    pair_loops::DensitySums b;
    b.rho = f.rho;
    pair_loops::density_list(w.kernel, &x_[3 * i], boundary_xyz_.data(), w.b_indices.data(), w.b_offsets[i],
                             w.b_offsets[i + 1], 0.0, boundary_psi_.data(), w.b_grad.data(), false, b);
    const double rho = b.rho, sum_sq = f.grad_sq;
    const Eigen::Vector3d fluid(f.grad[0], f.grad[1], f.grad[2]), wall(b.grad[0], b.grad[1], b.grad[2]);
    rho_[i] = rho;
    store(w.wall_grad, i, wall);
    if (dfsph) {
      const double denom = (fluid + wall).squaredNorm() + sum_sq;
      // alpha_i = rho_i / denom (Bender and Koschier 2017, eq. 11); 0 for an isolated particle.
      w.alpha[i] = denom > alpha_floor ? rho / denom : 0.0;
    }
  });
  lap(profile_.density, t);
  neighbors_valid_ = true;
}

void Solver::compute_viscosity_and_gravity(std::vector<double>& accel, std::vector<double>* warm_dv) const {
  const Work& w = *work_;
  const std::size_t n = size();
  accel.resize(3 * n);
  if (warm_dv) warm_dv->resize(3 * n);
  const Eigen::Vector3d g(params_.gravity[0], params_.gravity[1], params_.gravity[2]);
  // The explicit Laplacian (Monaghan 2005), 2(d+2) = 10 in 3-D: a_i += 10 sum_j nu_ij (m/rho_j)
  // (v_ij.x_ij) / (|x_ij|^2 + 0.01 h^2) gradW_ij. Monaghan's artificial viscosity Pi_ij =
  // -alpha c h_s mu_ij / rho is the same form with nu_ij = alpha c d / 10 on approaching pairs
  // (v_ij.x_ij < 0) only. The walls (static, v_b = 0) add the same with psi_b / rho_i and the
  // physical nu times wall_friction: the artificial term stabilises the fluid, it is no friction.
  const double nu = params_.viscosity;
  const double nu_art = artificial_kinematic_viscosity();
  const bool physical = params_.viscosity_model == ViscosityModel::physical;
  const double friction = physical ? params_.wall_friction : 0.0;
  const double eps = 0.01 * support_radius() * support_radius();
  const bool any = nu > 0.0 || nu_art > 0.0;
  const bool walls = friction > 0.0 && nu > 0.0;
  parallel_each(n, [&](std::size_t i) {
    Eigen::Vector3d a = g;
    if (any) {
      // The pairs' arithmetic (a division each) in pair_loops, four pairs at a time.
      double visc[3] = {0.0, 0.0, 0.0};
      pair_loops::viscosity_list(&x_[3 * i], &v_[3 * i], x_.data(), v_.data(), rho_.data(), w.f_indices.data(),
                                 w.f_offsets[i], w.f_offsets[i + 1], w.f_grad.data(), nu, nu + nu_art, eps, visc);
      if (walls) {
        pair_loops::wall_viscosity_list(&x_[3 * i], &v_[3 * i], rho_[i], boundary_xyz_.data(), w.b_indices.data(),
                                        w.b_offsets[i], w.b_offsets[i + 1], w.b_grad.data(), friction * nu, eps, visc);
      }
      a += 10.0 * Eigen::Vector3d(visc[0], visc[1], visc[2]);  // 2(d+2) with d = 3
    }
    store(accel, i, a);
    if (warm_dv) {  // the density solve's warm start, as apply_kappa_over_rho sums it, while the list is in cache
      const std::vector<double>& kr = w.kappa_over_rho;
      store(*warm_dv, i, stiffness_sum(w.f_offsets, w.f_indices, w.f_grad, kr, i) + kr[i] * load(w.wall_grad, i));
    }
  });
}

double Solver::choose_dt(double v_max, double a_max, double dt_cap, double t_limit) const {
  const double d = spacing();
  double dt = params_.dt_max;
  const double signal = params_.method == Method::wcsph ? sound_speed_ + v_max : v_max;
  if (signal > 0.0) dt = std::min(dt, params_.cfl * d / signal);
  if (a_max > 0.0) dt = std::min(dt, params_.force_factor * std::sqrt(d / a_max));
  dt = std::max(dt, params_.dt_min);
  // The viscous bound is a stability bound: never clamped up to dt_min (the
  // constructor refuses a viscosity whose bound lies under dt_min).
  const double nu_max = max_kinematic_viscosity();
  if (nu_max > 0.0) dt = std::min(dt, params_.viscous_factor * d * d / nu_max);
  dt = std::min(dt, dt_cap);  // a retry may go below dt_min only as far as try_step allows
  // Never end on a sliver before t_limit (a DFSPH step corrects the whole
  // position error of a step, so a tiny step means huge corrective speeds):
  // the last two steps before t_limit share the remaining time.
  const double remaining = t_limit - time_;
  if (remaining <= dt) return remaining;
  if (remaining < 2.0 * dt) return 0.5 * remaining;
  return dt;
}

namespace {

/// The Jacobi loop both DFSPH solves share. Each iteration measures the mean
/// error (error(i) stores particle i's source and returns its share); once at
/// least min_iterations have run and it is within tolerance, or when there is
/// nothing to correct, it stops; else stiffness(i) turns each source into a
/// stiffness, which apply() adds to the velocities. last_error is the last mean
/// error measured. Returns the iterations run.
template <class Error, class Stiffness, class Apply>
int jacobi_iterations(std::size_t n, int max_iterations, int min_iterations, double tolerance, const Error& error,
                      const Stiffness& stiffness, const Apply& apply, double& last_error) {
  int iterations = 0;
  while (iterations < max_iterations) {
    const auto [sum, max] = parallel_sum_max(n, error);
    (void)max;
    const double mean_error = n ? sum / static_cast<double>(n) : 0.0;
    last_error = mean_error;
    if (iterations >= min_iterations && mean_error <= tolerance) break;
    if (mean_error <= tolerance * 1e-3) break;  // nothing to correct (e.g. no compressed particle)
    parallel_each(n, stiffness);
    apply();
    ++iterations;
  }
  return iterations;
}

}  // namespace

void Solver::apply_stiffness(const std::vector<double>& kappa, double dt) {
  // v_i -= dt sum_j m (kappa_i/rho_i + kappa_j/rho_j) gradW_ij + dt psi_b kappa_i/rho_i gradW_ib
  Work& w = *work_;
  const std::size_t n = size();
  std::vector<double>& kr = w.kappa_over_rho;
  kr.resize(n);
  parallel_each(n, [&](std::size_t i) { kr[i] = kappa[i] / rho_[i]; });
  apply_kappa_over_rho(dt);
}

void Solver::apply_kappa_over_rho(double dt) {
  Work& w = *work_;
  const std::vector<double>& kr = w.kappa_over_rho;
  parallel_each(size(), [&](std::size_t i) {
    const double ki = kr[i];
    store(w.accel, i, load(w.accel, i) - dt * (stiffness_sum(w.f_offsets, w.f_indices, w.f_grad, kr, i) + ki * load(w.wall_grad, i)));
  });
}

// Inlined into both solves' per-particle loops: it is their hot path (a call per particle cost ~5% of a DFSPH step).
[[gnu::always_inline]] inline double Solver::predicted_density_rate(std::size_t i) const {
  // sum m (v_i - v_j).gradW (+ boundary), on the predicted velocities in w.accel.
  const Work& w = *work_;
  const Eigen::Vector3d vi = load(w.accel, i);
  double drho = 0.0;
  for (Index k = w.f_offsets[i]; k < w.f_offsets[i + 1]; ++k) {
    drho += (vi - load(w.accel, w.f_indices[k])).dot(loadf(w.f_grad, k));
  }
  drho += vi.dot(load(w.wall_grad, i));
  return drho;
}

Solver::Work& Solver::start_solve() {
  Work& w = *work_;
  const std::size_t n = size();
  w.source.resize(n);
  w.kappa.resize(n);
  w.kappa_over_rho.resize(n);
  // w.accel holds the predicted velocities v* during the solve.
  w.accel = v_;
  return w;
}

int Solver::density_solve(double dt) {
  Work& w = start_solve();
  const std::size_t n = size();
  const double rho0 = params_.rest_density;
  // Warm start with half the previous stiffness (as SPlisHSPlasH does): part of it corrected a
  // position-level error of the last step and must not be repeated. Halved, and its step summed, in
  // step_dfsph's viscosity pass (work_->warm_dv): here the step is applied, as apply_stiffness would.
  if (params_.warm_start) {
    parallel_each(n, [&](std::size_t i) { store(w.accel, i, load(w.accel, i) - dt * load(w.warm_dv, i)); });
  } else {
    std::fill(kappa_density_.begin(), kappa_density_.end(), 0.0);
  }
  const double tolerance = params_.density_tolerance_percent * 0.01;
  // Predicted density rho* = rho + dt sum m (v_i - v_j).gradW (+ boundary), compression only.
  const auto error = [&](std::size_t i) {
    const double drho = predicted_density_rate(i);
    const double predicted = std::max(rho_[i] + dt * drho, rho0);
    w.source[i] = predicted - rho0;
    return (predicted - rho0) / rho0;
  };
  // The stiffness over rho goes straight to the pressure step (one pass a particle less an iteration).
  const auto stiffness = [&](std::size_t i) {
    w.kappa[i] = w.source[i] / (dt * dt) * w.alpha[i];
    kappa_density_[i] += w.kappa[i];
    w.kappa_over_rho[i] = w.kappa[i] / rho_[i];
  };
  const int iterations = jacobi_iterations(n, params_.max_density_iterations, 2, tolerance, error, stiffness,
                                           [&] {
                                             check_interrupt();
                                             apply_kappa_over_rho(dt);
                                           },
                                           predicted_error_);
  v_.swap(w.accel);
  return iterations;
}

int Solver::divergence_solve(double dt) {
  Work& w = start_solve();
  const std::size_t n = size();
  const double rho0 = params_.rest_density;
  // The divergence stiffness removes a rate in one step, so it scales with 1/dt:
  // kappa_divergence_ is kept as kappa * dt and rescaled for this step.
  if (params_.warm_start) {
    parallel_each(n, [&](std::size_t i) { w.kappa[i] = 0.5 * kappa_divergence_[i] / dt; });
    apply_stiffness(w.kappa, dt);
  }
  parallel_each(n, [&](std::size_t i) { kappa_divergence_[i] = params_.warm_start ? w.kappa[i] * dt : 0.0; });
  const double tolerance = params_.divergence_tolerance_percent * 0.01 / dt;
  const auto error = [&](std::size_t i) {
    const double drho = predicted_density_rate(i);
    const Index neighbours = (w.f_offsets[i + 1] - w.f_offsets[i]) + (w.b_offsets[i + 1] - w.b_offsets[i]);
    // Only compression, and only for fully supported particles (free surface).
    const double rate = (neighbours >= kFullSupport) ? std::max(drho, 0.0) : 0.0;
    w.source[i] = rate;
    return rate / rho0;
  };
  const auto stiffness = [&](std::size_t i) {
    w.kappa[i] = w.source[i] / dt * w.alpha[i];
    kappa_divergence_[i] += w.kappa[i] * dt;
    w.kappa_over_rho[i] = w.kappa[i] / rho_[i];
  };
  double last_error = 0.0;
  const int iterations = jacobi_iterations(n, params_.max_divergence_iterations, 1, tolerance, error, stiffness,
                                           [&] {
                                             check_interrupt();
                                             apply_kappa_over_rho(dt);
                                           },
                                           last_error);
  v_.swap(w.accel);
  return iterations;
}

double Solver::step_dfsph(double dt_cap, double t_limit) {
  Work& w = *work_;
  const std::size_t n = size();
  ensure_neighbors();
  Clock::time_point t = Clock::now();
  if (params_.warm_start) {
    // The density solve's warm start, half the last stiffness over rho, for the viscosity's pass to sum.
    w.kappa_over_rho.resize(n);
    parallel_each(n, [&](std::size_t i) {
      kappa_density_[i] *= 0.5;
      w.kappa_over_rho[i] = kappa_density_[i] / rho_[i];
    });
  }
  compute_viscosity_and_gravity(w.accel, params_.warm_start ? &w.warm_dv : nullptr);
  t = lap(profile_.forces, t);
  const auto [v_sum, v_max] = parallel_sum_max(n, [&](std::size_t i) { return load(v_, i).norm(); });
  const auto [a_sum, a_max] = parallel_sum_max(n, [&](std::size_t i) { return load(w.accel, i).norm(); });
  (void)v_sum;
  (void)a_sum;
  const double dt = choose_dt(v_max, a_max, dt_cap, t_limit);
  parallel_each(n, [&](std::size_t i) { store(v_, i, load(v_, i) + dt * load(w.accel, i)); });
  t = lap(profile_.other, t);
  const int density_iterations = density_solve(dt);
  t = lap(profile_.pressure, t);
  parallel_each(n, [&](std::size_t i) { store(x_, i, load(x_, i) + dt * load(v_, i)); });
  remove_leaving();  // before the rebuild the step needs anyway
  check_interrupt();
  lap(profile_.other, t);
  update_neighbors_and_density();
  t = Clock::now();
  const int divergence_iterations = divergence_solve(dt);
  lap(profile_.divergence, t);
  parallel_each(size(), [&](std::size_t i) { p_[i] = rho_[i] * (kappa_density_[i] + kappa_divergence_[i] / dt); });
  density_iter_sum_ += density_iterations;
  predicted_error_sum_ += predicted_error_;
  metrics_.density_error_predicted_max = std::max(metrics_.density_error_predicted_max, predicted_error_);
  divergence_iter_sum_ += divergence_iterations;
  metrics_.density_iterations_max = std::max(metrics_.density_iterations_max, density_iterations);
  if (density_iterations >= params_.max_density_iterations) ++metrics_.density_solves_at_cap;
  metrics_.divergence_iterations_max = std::max(metrics_.divergence_iterations_max, divergence_iterations);
  return dt;
}

double Solver::wall_pressure_term(double p_over_rho2, Index b) const {
  if (params_.method != Method::wcsph || params_.wall_pressure == SolverParams::WallPressure::akinci) return p_over_rho2;
  return p_over_rho2 + work_->wall_p_over_rho2[b];
}

void Solver::extrapolate_wall_pressure() {
  // Adami, Hu and Adams 2012: each boundary particle's pressure is the
  // kernel-weighted mean of its fluid neighbours' pressures, each extrapolated
  // along gravity to it, p_b = sum_f (p_f + rho_f g.(x_b - x_f)) W_bf / sum_f W_bf
  // (>= 0, no tension), and its density follows from the equation of state.
  // A serial sum in fluid order (deterministic); only pairs near walls exist.
  Work& w = *work_;
  const std::size_t nb = boundary_size();
  std::vector<double>& pw = w.wall_p_over_rho2;
  std::vector<double>& weight = w.wall_weight;
  pw.assign(nb, 0.0);
  weight.assign(nb, 0.0);
  const std::array<double, 3>& g = params_.gravity;
  for (const std::uint32_t i : order_) {  // in id order, as the serial sums were before the cell order
    for (Index k = w.b_offsets[i]; k < w.b_offsets[i + 1]; ++k) {
      const Index b = w.b_indices[k];
      double gdx = 0.0, r2 = 0.0;
      for (int a = 0; a < 3; ++a) {
        const double dx = boundary_xyz_[3 * b + a] - x_[3 * i + a];
        gdx += g[a] * dx;
        r2 += dx * dx;
      }
      const double W = w.kernel.W(std::sqrt(r2));
      pw[b] += (p_[i] + rho_[i] * gdx) * W;
      weight[b] += W;
    }
  }
  const double rho0 = params_.rest_density;
  const double B = rho0 * sound_speed_ * sound_speed_ / 7.0;
  parallel_each(nb, [&](std::size_t b) {
    const double p = weight[b] > 0.0 ? std::max(pw[b] / weight[b], 0.0) : 0.0;
    const double rho = rho0 * std::pow(p / B + 1.0, 1.0 / 7.0);
    pw[b] = p / (rho * rho);
  });
}

double Solver::step_wcsph(double dt_cap, double t_limit) {
  Work& w = *work_;
  const std::size_t n = size();
  ensure_neighbors();
  Clock::time_point t = Clock::now();
  const double rho0 = params_.rest_density;
  const double stiffness = rho0 * sound_speed_ * sound_speed_ / 7.0;
  parallel_each(n, [&](std::size_t i) {
    const double ratio = rho_[i] / rho0;
    const double r2 = ratio * ratio;
    p_[i] = std::max(0.0, stiffness * (r2 * r2 * r2 * ratio - 1.0));
  });
  if (params_.wall_pressure == SolverParams::WallPressure::extrapolated) extrapolate_wall_pressure();
  compute_viscosity_and_gravity(w.accel);
  parallel_each(n, [&](std::size_t i) {
    const double pi = p_[i] / (rho_[i] * rho_[i]);
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    for (Index k = w.f_offsets[i]; k < w.f_offsets[i + 1]; ++k) {
      const Index j = w.f_indices[k];
      a -= (pi + p_[j] / (rho_[j] * rho_[j])) * loadf(w.f_grad, k);
    }
    if (params_.wall_pressure == SolverParams::WallPressure::akinci) {
      a -= pi * load(w.wall_grad, i);
    } else {
      for (Index k = w.b_offsets[i]; k < w.b_offsets[i + 1]; ++k) {
        a -= (pi + w.wall_p_over_rho2[w.b_indices[k]]) * loadf(w.b_grad, k);
      }
    }
    store(w.accel, i, load(w.accel, i) + a);
  });
  t = lap(profile_.forces, t);
  const auto [v_sum, v_max] = parallel_sum_max(n, [&](std::size_t i) { return load(v_, i).norm(); });
  const auto [a_sum, a_max] = parallel_sum_max(n, [&](std::size_t i) { return load(w.accel, i).norm(); });
  (void)v_sum;
  (void)a_sum;
  const double dt = choose_dt(v_max, a_max, dt_cap, t_limit);
  parallel_each(n, [&](std::size_t i) {
    const Eigen::Vector3d v = load(v_, i) + dt * load(w.accel, i);
    store(v_, i, v);
    store(x_, i, load(x_, i) + dt * v);
  });
  remove_leaving();
  check_interrupt();
  lap(profile_.other, t);
  update_neighbors_and_density();
  return dt;
}

double Solver::try_step(double dt_cap, double t_limit) {
  if (size() == 0) {
    // Nothing to simulate: time advances in one step.
    const double dt = t_limit - time_;
    return dt;
  }
  return params_.method == Method::dfsph ? step_dfsph(dt_cap, t_limit) : step_wcsph(dt_cap, t_limit);
}

std::string Solver::check_blow_up() const {
  const std::size_t n = size();
  const Work& w = *work_;
  const double rho0 = params_.rest_density;
  const double limit2 = params_.speed_limit * params_.speed_limit;
  std::size_t non_finite = 0, too_fast = 0, bad_density = 0;
  const std::size_t escaped = pending_lost_;  // left the domain in this step (already removed)
  for (std::size_t i = 0; i < n; ++i) {
    bool finite = true;
    for (int a = 0; a < 3; ++a) finite = finite && std::isfinite(x_[3 * i + a]) && std::isfinite(v_[3 * i + a]);
    if (!finite || !std::isfinite(rho_[i])) {
      ++non_finite;
      continue;
    }
    const double speed2 = v_[3 * i] * v_[3 * i] + v_[3 * i + 1] * v_[3 * i + 1] + v_[3 * i + 2] * v_[3 * i + 2];
    if (speed2 > limit2) ++too_fast;
    const Index neighbours = (w.f_offsets[i + 1] - w.f_offsets[i]) + (w.b_offsets[i + 1] - w.b_offsets[i]);
    if (rho_[i] > 2.0 * rho0 || (rho_[i] < 0.5 * rho0 && neighbours >= kFullSupport)) ++bad_density;
  }
  std::ostringstream why;
  if (non_finite > 0) why << non_finite << " particles with NaN or infinite position, velocity or density; ";
  if (too_fast > 0) why << too_fast << " particles faster than speed_limit " << params_.speed_limit << " m/s; ";
  if (n > 0 && static_cast<double>(bad_density) > params_.bad_density_share * static_cast<double>(n)) {
    why << bad_density << " of " << n << " particles with density outside [0.5, 2] x rest density (allowed share "
        << params_.bad_density_share << "); ";
  }
  // A burst of particles leaving the domain in one step: through a wall, or thrown out.
  if (escaped > 3 && static_cast<double>(escaped) > params_.bad_density_share * static_cast<double>(n + escaped)) {
    why << escaped << " of " << n + escaped << " particles left the domain in one step (through a wall or thrown out; allowed "
        << "share " << params_.bad_density_share << "); ";
  }
  return why.str();
}

bool Solver::in_terminal(std::size_t i) const {
  const SolverParams& p = params_;
  switch (p.terminal) {
    case SolverParams::Terminal::none:
      return false;
    case SolverParams::Terminal::box:
      for (int a = 0; a < 3; ++a) {
        if (x_[3 * i + a] < p.terminal_box.lower[a] || x_[3 * i + a] > p.terminal_box.upper[a]) return false;
      }
      return true;
    case SolverParams::Terminal::halfspace: {
      double s = 0.0;
      for (int a = 0; a < 3; ++a) s += (x_[3 * i + a] - p.terminal_point[a]) * p.terminal_normal[a];
      return s > 0.0;
    }
  }
  return false;
}

bool Solver::outside_domain(std::size_t i) const {
  if (!params_.has_domain) return false;
  const Aabb& d = params_.domain;
  for (int a = 0; a < 3; ++a) {
    if (!(x_[3 * i + a] >= d.lower[a] && x_[3 * i + a] <= d.upper[a])) return true;
  }
  return false;
}

void Solver::remove_leaving() {
  pending_removed_ = pending_lost_ = 0;
  const SolverParams& p = params_;
  if (!p.has_domain && p.terminal == SolverParams::Terminal::none) return;
  std::uint64_t removed = 0;
  std::size_t kept = 0;
  const std::size_t n = size();
  // Where each particle moves to (kNone: removed), to keep order_ pointing at the survivors.
  std::vector<Index>& moved_to = work_->permutation;
  moved_to.assign(n, NeighborGrid::kNone);
  for (std::size_t i = 0; i < n; ++i) {
    if (in_terminal(i)) {
      ++removed;
      continue;
    }
    if (outside_domain(i)) continue;
    moved_to[i] = static_cast<Index>(kept);
    if (kept != i) {
      ids_[kept] = ids_[i];
      for (int a = 0; a < 3; ++a) {
        x_[3 * kept + a] = x_[3 * i + a];
        v_[3 * kept + a] = v_[3 * i + a];
      }
      rho_[kept] = rho_[i];
      p_[kept] = p_[i];
      kappa_density_[kept] = kappa_density_[i];
      kappa_divergence_[kept] = kappa_divergence_[i];
    }
    ++kept;
  }
  if (kept == n) return;
  // The survivors keep their relative order by id.
  std::size_t ranked = 0;
  for (const std::uint32_t i : order_) {
    if (moved_to[i] != NeighborGrid::kNone) order_[ranked++] = moved_to[i];
  }
  order_.resize(ranked);
  // Counted when the step is accepted (a retried step restores the particles).
  pending_removed_ = removed;
  pending_lost_ = n - kept - removed;
  ids_.resize(kept);
  x_.resize(3 * kept);
  v_.resize(3 * kept);
  rho_.resize(kept);
  p_.resize(kept);
  kappa_density_.resize(kept);
  kappa_divergence_.resize(kept);
  neighbors_valid_ = false;
}

namespace {

double phase_sum(const SolverProfile& p) { return p.neighbors + p.density + p.forces + p.pressure + p.divergence + p.other; }

/// Books what a step spends outside the timed phases (the saved state for a retry, the blow-up test,
/// the metrics) as `other`, whichever way the step ends.
class UntimedRest {
 public:
  explicit UntimedRest(SolverProfile& p) : profile_(p), phases_(phase_sum(p)) {}
  ~UntimedRest() {
    const double all = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    profile_.other += std::max(0.0, all - (phase_sum(profile_) - phases_));
  }
  UntimedRest(const UntimedRest&) = delete;
  UntimedRest& operator=(const UntimedRest&) = delete;

 private:
  SolverProfile& profile_;
  double phases_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

}  // namespace

double Solver::step(double t_limit) {
  if (!(t_limit > time_)) return 0.0;
  const UntimedRest untimed(profile_);
  views_.fresh = false;
  // A gap below rounding (a frame time reached through a sum of steps, an
  // emission time computed another way) is not a step: DFSPH would correct the
  // whole position error in it.
  if (t_limit - time_ <= 1e-12 * std::max(1.0, std::abs(t_limit))) {
    time_ = t_limit;
    return 0.0;
  }
  // Saved state for a retry (a step may also remove particles).
  Work::Saved& s0 = work_->saved;
  auto live = std::tie(ids_, order_, x_, v_, rho_, p_, kappa_density_, kappa_divergence_);
  auto saved = std::tie(s0.ids, s0.order, s0.x, s0.v, s0.rho, s0.p, s0.kappa_density, s0.kappa_divergence);
  saved = live;  // element by element: the saved vectors keep their memory across steps
  pending_removed_ = pending_lost_ = 0;
  double dt_cap = params_.dt_max;
  double dt = 0.0;
  for (int attempt = 0;; ++attempt) {
    dt = try_step(dt_cap, t_limit);
    const std::string why = check_blow_up();
    if (why.empty()) break;
    const double next_cap = 0.5 * dt;
    if (attempt >= params_.max_retries || next_cap < params_.dt_min) {
      std::ostringstream message;
      message << "SPH simulation blew up at t = " << time_ << " s, step " << metrics_.steps + 1 << " (" << size()
              << " particles, dt = " << dt << " s, after " << attempt << " retries with halved dt): " << why
              << "what to change: lower cfl or dt_max, or dt_min so that a retry may halve the step further; "
                 "for WCSPH a speed of sound below 10 x the fastest flow compresses the water (raise "
                 "expected_max_speed or speed_of_sound); check that no water starts inside a wall, outside its "
                 "container or on another emitter's water";
      throw SimulationBlowUp(message.str());
    }
    ++metrics_.retries;
    live = saved;
    pending_removed_ = pending_lost_ = 0;
    neighbors_valid_ = false;
    dt_cap = next_cap;
  }
  if (time_ < params_.settle_time) {
    const double keep = std::exp(-params_.settle_rate * dt);
    parallel_each(v_.size(), [&](std::size_t i) { v_[i] *= keep; });
  }
  time_ = (t_limit - time_ <= dt * (1.0 + 1e-9)) ? t_limit : time_ + dt;
  last_dt_ = dt;
  metrics_.particles_removed += pending_removed_;
  metrics_.particles_lost += pending_lost_;
  pending_removed_ = pending_lost_ = 0;
  if (size() == 0) return dt;  // no-op: no step counted
  // Metrics of the accepted step.
  const double rho0 = params_.rest_density;
  const auto [err_sum, err_max] =
      parallel_sum_max(size(), [&](std::size_t i) { return std::max(rho_[i] / rho0 - 1.0, 0.0); });
  const double err_mean = err_sum / static_cast<double>(size());
  SolverMetrics& m = metrics_;
  m.dt_min = m.steps == 0 ? dt : std::min(m.dt_min, dt);
  m.dt_max = std::max(m.dt_max, dt);
  ++m.steps;
  dt_sum_ += dt;
  density_error_sum_ += err_mean;
  m.dt_mean = dt_sum_ / static_cast<double>(m.steps);
  m.density_error_mean = density_error_sum_ / static_cast<double>(m.steps);
  m.density_error_max = std::max(m.density_error_max, err_mean);
  m.density_error_particle_max = std::max(m.density_error_particle_max, err_max);
  m.density_iterations_mean = density_iter_sum_ / static_cast<double>(m.steps);
  m.divergence_iterations_mean = divergence_iter_sum_ / static_cast<double>(m.steps);
  m.density_error_predicted_mean = predicted_error_sum_ / static_cast<double>(m.steps);
  return dt;
}

std::array<double, 3> Solver::boundary_force(const Aabb& patch) const {
  const Work& w = *work_;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  if (!neighbors_valid_) return {0.0, 0.0, 0.0};
  const auto inside = [&](Index b) {
    for (int a = 0; a < 3; ++a) {
      const double x = boundary_xyz_[3 * b + a];
      if (x < patch.lower[a] || x > patch.upper[a]) return false;
    }
    return true;
  };
  for (const std::uint32_t i : order_) {
    // The wall's pressure acceleration on i is -psi_b (p_i/rho_i^2) gradW_ib; the wall feels the opposite.
    const double pi = p_[i] / (rho_[i] * rho_[i]);
    for (Index k = w.b_offsets[i]; k < w.b_offsets[i + 1]; ++k) {
      const Index b = w.b_indices[k];
      if (inside(b)) force += (mass_ * wall_pressure_term(pi, b)) * loadf(w.b_grad, k);
    }
  }
  return {force.x(), force.y(), force.z()};
}

void Solver::step_to(double t) {
  require(std::isfinite(t), "step_to: the target time must be finite");
  while (time_ < t) step(t);
}

Solver::State Solver::state() const {
  State s;
  s.time = time_;
  s.last_dt = last_dt_;
  s.next_id = next_id_;
  const Views& out = views();
  s.ids = out.ids;
  s.x = out.x;
  s.v = out.v;
  s.rho = out.rho;
  s.p = out.p;
  s.kappa_density.resize(size());
  s.kappa_divergence.resize(size());
  for (std::size_t r = 0; r < size(); ++r) {
    s.kappa_density[r] = kappa_density_[order_[r]];
    s.kappa_divergence[r] = kappa_divergence_[order_[r]];
  }
  s.metrics = metrics();
  s.predicted_error = predicted_error_;
  s.predicted_error_sum = predicted_error_sum_;
  s.dt_sum = dt_sum_;
  s.density_error_sum = density_error_sum_;
  s.density_iter_sum = density_iter_sum_;
  s.divergence_iter_sum = divergence_iter_sum_;
  return s;
}

void Solver::restore(State s) {
  const std::size_t n = s.ids.size();
  require(s.x.size() == 3 * n && s.v.size() == 3 * n && s.rho.size() == n && s.p.size() == n &&
              s.kappa_density.size() == n && s.kappa_divergence.size() == n,
          "restore: the state's arrays do not match its " + std::to_string(n) + " particles");
  time_ = s.time;
  last_dt_ = s.last_dt;
  next_id_ = s.next_id;
  ids_ = std::move(s.ids);
  x_ = std::move(s.x);
  v_ = std::move(s.v);
  rho_ = std::move(s.rho);
  p_ = std::move(s.p);
  kappa_density_ = std::move(s.kappa_density);
  kappa_divergence_ = std::move(s.kappa_divergence);
  // The state is in id order; the next rebuild puts it in cell order.
  order_.resize(n);
  for (std::size_t r = 0; r < n; ++r) order_[r] = static_cast<std::uint32_t>(r);
  views_.fresh = false;
  metrics_ = s.metrics;
  predicted_error_ = s.predicted_error;
  predicted_error_sum_ = s.predicted_error_sum;
  dt_sum_ = s.dt_sum;
  density_error_sum_ = s.density_error_sum;
  density_iter_sum_ = s.density_iter_sum;
  divergence_iter_sum_ = s.divergence_iter_sum;
  pending_removed_ = pending_lost_ = 0;
  // The next step rebuilds the lists, the densities and the DFSPH factors from the positions, as an
  // uninterrupted run has them (its densities were computed from the same positions by the same code).
  neighbors_valid_ = false;
}

Particles Solver::frame() const {
  ParticlesBuilder builder;
  builder.reserve(size()).time(time_);
  for (const std::uint32_t i : order_) {
    builder.add(ids_[i], {x_[3 * i], x_[3 * i + 1], x_[3 * i + 2]}, {v_[3 * i], v_[3 * i + 1], v_[3 * i + 2]},
                static_cast<float>(rho_[i]));
  }
  return std::move(builder).build();
}

}  // namespace spillway::sph
