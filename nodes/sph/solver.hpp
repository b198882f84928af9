// The SPH solver as a library: DFSPH (default) and WCSPH, Akinci boundary
// particles, adaptive time step, blow-up detection with retries.
//
// Methods.
//  - DFSPH: Bender and Koschier 2015 ("Divergence-free smoothed particle
//    hydrodynamics", SCA) / 2017 (TVCG 23(3)): a constant-density solver on the
//    predicted velocities and a divergence-free solver after the position
//    update, both with the alpha factors (Jacobi-style, unrelaxed); optional
//    warm start from half the previous step's stiffness (the factor
//    SPlisHSPlasH uses; the full value was unstable against Akinci walls).
//    Minimum iterations: 2 (density), 1 (divergence); the divergence solve
//    corrects only compression of particles with >= 20 neighbours. Pressure of
//    a particle: p_i = rho_i * kappa_i, the kappa the two solvers applied in
//    the step (p/rho^2 = kappa/rho in the symmetric pressure force).
//  - WCSPH: Becker and Teschner 2007, Tait equation p = B((rho/rho0)^7 - 1),
//    B = rho0 c^2 / 7, clamped at p >= 0 (no tension at the free surface);
//    symmetric pressure force -sum m (p_i/rho_i^2 + p_j/rho_j^2) gradW.
//  - Viscosity (both): the explicit Laplacian of Monaghan 2005 as used in
//    SPlisHSPlasH ("Standard"), a_i += 2(d+2) sum_j nu_ij (m/rho_j)
//    (v_ij . x_ij)/(|x_ij|^2 + 0.01 h^2) gradW_ij, d = 3. ViscosityModel::physical:
//    nu_ij = nu + nu_art on approaching pairs (v_ij . x_ij < 0), nu elsewhere,
//    with Monaghan's artificial viscosity nu_art = alpha c d / 10 (the same form
//    as Pi_ij = -alpha c h mu_ij / rho), and a boundary viscosity against the
//    static walls with nu * wall_friction (psi_b / rho_i in place of m / rho_j).
//    ViscosityModel::fixed: nu on every pair, free-slip walls.
//  - Boundaries: Akinci et al. 2012 boundary particles, static; their volume
//    psi_b = min(rho0 / sum_k W_bk, m) enters the density, the alpha factors
//    and the pressure force. DFSPH: -psi_b (p_i/rho_i^2) gradW_ib (Akinci eq.
//    10, no mirrored term). WCSPH (WallPressure::extrapolated, the default):
//    -psi_b (p_i/rho_i^2 + p_b/rho_b^2) gradW_ib with p_b extrapolated from the
//    fluid along gravity (Adami, Hu and Adams 2012) and rho_b from the equation
//    of state, so a floor holds water at rest at its hydrostatic density. The
//    cap at the fluid mass m: shells are sampled at least
//    a kernel support thick (shapes.hpp), so a wall particle's missing
//    neighbours are not a sampling deficit; without it a fluid lattice at a
//    lattice wall starts a few % compressed and a 20k-particle column blows up.
//  - Kernel: cubic spline, support radius h = 4 r (two particle spacings).
//    Mass m = rho0 / sum W over a full cubic lattice of spacing d = 2r, so a
//    particle inside a lattice block is at rest density exactly.
//  - Integration: symplectic Euler.
//
// Time step: dt = min(cfl * d / v, force_factor * sqrt(d / |a|max), dt_max),
// at least dt_min, then at most viscous_factor * d^2 / nu_max (a stability
// bound, never clamped up: the constructor refuses a viscosity whose bound is
// under dt_min), with d = 2r the particle spacing (the cubic spline's smoothing
// length h/2) and nu_max the largest viscosity a pair sees. v is the maximum
// speed for DFSPH and speed of sound + maximum speed for WCSPH (acoustic CFL).
//
// Determinism: every loop writes per-particle results in a fixed neighbour
// order, and every sum over particles is reduced in fixed chunks: the state
// after N steps is bit-identical for any number of threads.
//
// Storage: the particles are kept in the fluid grid's cell order (reordered at
// every neighbour rebuild), so that a particle's neighbours are its neighbours
// in memory and the lists come out sorted without a sort. The order is a
// function of the positions and of the particles' order by id alone (the grid is
// built from the positions gathered in id order), so a restored state() steps on
// to the same bits. Every output (ids(), positions(), frame(), state(), the index
// of set_velocity) is in the order of the particles' ids, as added.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <functional>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/particles.hpp"
#include "boundary.hpp"

namespace spillway::sph {

enum class Method { dfsph, wcsph };

/// physical: the kinematic viscosity nu (water's by default) plus Monaghan's
/// artificial viscosity alpha c d / 10 on approaching pairs (vanishes with the
/// spacing d), and nu against the walls times wall_friction (the artificial
/// term is a numerical stabiliser of the fluid, not a friction).
/// fixed: nu alone on every pair, walls free-slip (the form before issue 13).
enum class ViscosityModel { physical, fixed };

struct SolverParams {
  Method method = Method::dfsph;
  double particle_radius = 0.01;    ///< r, metres; spacing d = 2r, kernel support 4r
  double rest_density = 1000.0;     ///< rho0, kg/m^3
  std::array<double, 3> gravity{0.0, 0.0, -9.81};
  double viscosity = 0.0;           ///< kinematic nu, m^2/s (explicit Laplacian)
  ViscosityModel viscosity_model = ViscosityModel::fixed;
  /// physical model: Monaghan's alpha; nu_art = alpha c d / 10 with c the speed of sound below.
  double artificial_viscosity = 0.0;
  /// physical model: the walls' viscosity over nu (1: no-slip-like boundary viscosity, 0: free-slip).
  double wall_friction = 0.0;
  /// WCSPH's wall pressure: extrapolated (Adami et al. 2012: the boundary
  /// particle takes p_i + rho_i g.(x_b - x_i) and rho_i, so a wall holds water at
  /// rest at its hydrostatic density) or akinci (Akinci 2012's single term
  /// p_i / rho_i^2, under which the layer at a floor reads ~+80% pressure).
  /// DFSPH always uses Akinci's term (its solve holds the density at the wall).
  enum class WallPressure { extrapolated, akinci } wall_pressure = WallPressure::extrapolated;

  // Time step.
  double cfl = 0.4;
  double viscous_factor = 0.125;    ///< dt <= viscous_factor d^2 / nu
  double force_factor = 0.25;       ///< dt <= force_factor sqrt(d / |a|max)
  double dt_min = 1e-6;
  double dt_max = 5e-3;

  // WCSPH: c = speed_of_sound if > 0, else sound_speed_factor * expected_max_speed.
  double speed_of_sound = 0.0;
  double expected_max_speed = 5.0;  ///< m/s
  double sound_speed_factor = 10.0;

  // DFSPH.
  double density_tolerance_percent = 0.05;     ///< mean compression, % of rho0
  /// Mean density change one step of the remaining divergence would cause, % of
  /// rho0 (per step, as SPlisHSPlasH's maxErrorV: a rate tolerance of this / dt).
  double divergence_tolerance_percent = 0.1;
  int max_density_iterations = 100;
  int max_divergence_iterations = 100;
  bool warm_start = true;           ///< start each solve from half the last step's stiffness

  // Blow-up detection and recovery.
  int max_retries = 4;              ///< each halves the step; then SimulationBlowUp
  double speed_limit = 100.0;       ///< m/s: any particle faster counts as blown up
  /// Share of particles with rho outside [0.5, 2] rho0, or leaving the domain
  /// (other than at the terminal boundary) in one step, that counts as a blow-up.
  double bad_density_share = 0.01;

  /// Start-up damping: while time < settle_time, velocities decay by
  /// exp(-settle_rate * dt) each step (a pre-roll that lets a lattice-sampled
  /// block settle into its hydrostatic state; no physical meaning). 0: off.
  double settle_time = 0.0;         ///< s
  double settle_rate = 20.0;        ///< 1/s

  /// Called between the phases of a step and between the iterations of DFSPH's solves (a step of a
  /// large scene takes seconds): it may throw to stop the run there (the engine's cancellation). The
  /// solver's state is then that of a step half taken: a caller that catches must not step on.
  std::function<void()> interrupt;

  /// Particles outside this box are removed and counted as lost (through the
  /// walls or out of the domain). No box: none are removed.
  bool has_domain = false;
  Aabb domain;

  /// The terminal boundary: particles that reach it are removed and counted as
  /// removed (not lost): a box they enter, or the half-space (x - point).normal > 0.
  enum class Terminal { none, box, halfspace } terminal = Terminal::none;
  Aabb terminal_box;
  std::array<double, 3> terminal_point{0.0, 0.0, 0.0};
  std::array<double, 3> terminal_normal{1.0, 0.0, 0.0};
};

/// Thrown when a step cannot be completed stably even after the retries.
class SimulationBlowUp : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SolverMetrics {
  std::uint64_t steps = 0;
  std::uint64_t retries = 0;           ///< steps redone with a smaller dt
  double dt_min = 0.0, dt_mean = 0.0, dt_max = 0.0;
  /// Per step: mean over particles of max(rho/rho0 - 1, 0) after the step.
  double density_error_mean = 0.0;     ///< mean over steps
  double density_error_max = 0.0;      ///< max over steps of the per-step mean
  double density_error_particle_max = 0.0;  ///< max over steps and particles
  /// DFSPH: the mean compression the density solver predicted when it stopped
  /// (what its tolerance bounds), mean over steps and the worst step.
  double density_error_predicted_mean = 0.0;
  double density_error_predicted_max = 0.0;
  double density_iterations_mean = 0.0;
  int density_iterations_max = 0;
  double divergence_iterations_mean = 0.0;
  int divergence_iterations_max = 0;
  /// DFSPH: steps whose density solve stopped at max_density_iterations, not at its tolerance.
  std::uint64_t density_solves_at_cap = 0;
  std::uint64_t particles_added = 0;
  std::uint64_t particles_alive = 0;
  std::uint64_t particles_lost = 0;    ///< removed outside the domain (through a wall or out of the scene)
  std::uint64_t particles_removed = 0; ///< removed at the terminal boundary
};

/// Where a run's time went, wall-clock seconds summed over the steps (retried attempts included).
/// Not part of State: timings are not results, and a resumed run's profile covers its own steps.
struct SolverProfile {
  double neighbors = 0.0;   ///< grid build and neighbour lists (fluid-fluid and fluid-boundary)
  double density = 0.0;     ///< densities, kernel gradients, DFSPH factors, the walls' gradient sums
  double forces = 0.0;      ///< viscosity and gravity; WCSPH also its pressure, walls and force; DFSPH also the
                            ///< density solve's warm-start step (summed in the viscosity's pass over the lists)
  double pressure = 0.0;    ///< DFSPH: the constant-density solve
  double divergence = 0.0;  ///< DFSPH: the divergence-free solve
  double other = 0.0;       ///< time step, integration, removals, blow-up checks, metrics
};

class Solver {
 public:
  /// Throws std::invalid_argument naming the parameter on an invalid value.
  explicit Solver(const SolverParams& params);
  ~Solver();
  Solver(Solver&&) noexcept;
  Solver& operator=(Solver&&) noexcept;

  const SolverParams& params() const { return params_; }
  double spacing() const { return 2.0 * params_.particle_radius; }
  double support_radius() const { return 4.0 * params_.particle_radius; }
  double particle_mass() const { return mass_; }
  /// The WCSPH speed of sound (also defined for DFSPH, where it scales the artificial viscosity).
  double speed_of_sound() const { return sound_speed_; }
  /// The artificial viscosity's kinematic viscosity alpha c d / 10 (0 in the fixed model), m^2/s.
  double artificial_kinematic_viscosity() const;
  /// The largest kinematic viscosity any pair sees (fluid or wall), which bounds the step.
  double max_kinematic_viscosity() const;

  /// Adds static boundary particles (N*3 xyz); volumes are recomputed over all
  /// of them. Throws std::invalid_argument on a non-finite coordinate.
  void add_boundary(std::span<const double> xyz);
  /// Adds fluid particles (N*3 positions and velocities; empty velocities: at
  /// rest). Returns the id of the first (ids are consecutive, never reused).
  /// Throws std::invalid_argument on mismatched sizes or a non-finite number,
  /// naming the particle.
  std::uint64_t add_fluid(std::span<const double> xyz, std::span<const double> velocity = {});

  /// Sets particle i's velocity (e.g. a kinematic inlet holding its particles
  /// at the inflow speed). Throws std::out_of_range past size().
  void set_velocity(std::size_t i, const std::array<double, 3>& v) {
    if (i >= size()) throw std::out_of_range("SPH solver: set_velocity past the last particle");
    for (int a = 0; a < 3; ++a) v_[3 * order_[i] + a] = v[a];
    if (views_.fresh) {
      for (int a = 0; a < 3; ++a) views_.v[3 * i + a] = v[a];
    }
  }

  /// Advances to time t (no-op when t <= time()). Throws SimulationBlowUp.
  void step_to(double t);
  /// One step of the adaptive size (never past t_limit). Returns the dt taken.
  double step(double t_limit = 1e300);

  double time() const { return time_; }
  std::size_t size() const { return ids_.size(); }
  std::size_t boundary_size() const { return boundary_xyz_.size() / 3; }
  /// The particles in the order of their ids (the order they were added in, less those removed).
  /// Valid until the next call that changes the solver (set_velocity keeps them valid).
  std::span<const std::uint64_t> ids() const { return views().ids; }
  std::span<const double> positions() const { return views().x; }    ///< N*3
  std::span<const double> velocities() const { return views().v; }   ///< N*3
  std::span<const double> densities() const { return views().rho; }  ///< kg/m^3, at positions()
  std::span<const double> pressures() const { return views().p; }    ///< Pa, of the last step
  std::span<const double> boundary_positions() const { return boundary_xyz_; }
  std::span<const double> boundary_volumes() const { return boundary_psi_; }  ///< psi_b, kg
  const SolverMetrics& metrics() const;
  const SolverProfile& profile() const { return profile_; }
  /// The last step's dt (0 before the first step).
  double last_dt() const { return last_dt_; }

  /// The force (N) the fluid's pressure exerts on the boundary particles inside
  /// `patch`, from the last step's pressures (a pressure gauge: divide by the
  /// patch's area). Deterministic: a serial sum in particle order.
  std::array<double, 3> boundary_force(const Aabb& patch) const;

  /// The current state as the engine's particle frame (float offsets from an origin).
  Particles frame() const;

  /// Everything later steps depend on, between two steps: the particles, the warm-start stiffness,
  /// time and id counter, and the running sums behind metrics(). What the neighbour lists hold is
  /// not in it: a function of the positions, rebuilt to the same bits.
  struct State {
    double time = 0.0, last_dt = 0.0;
    std::uint64_t next_id = 0;
    std::vector<std::uint64_t> ids;
    std::vector<double> x, v, rho, p, kappa_density, kappa_divergence;
    SolverMetrics metrics;
    double predicted_error = 0.0, predicted_error_sum = 0.0;
    double dt_sum = 0.0, density_error_sum = 0.0, density_iter_sum = 0.0, divergence_iter_sum = 0.0;
  };
  State state() const;
  /// Takes back a state() of a solver with the same parameters and boundaries: the steps that follow
  /// are bit for bit those the other would have taken. Throws std::invalid_argument on arrays of
  /// mismatched lengths.
  void restore(State state);

 private:
  struct Work;
  /// The outputs in id order, gathered from the cell-ordered arrays when first asked for after a change.
  struct Views {
    std::vector<std::uint64_t> ids;
    std::vector<double> x, v, rho, p;
    bool fresh = false;
  };
  const Views& views() const;
  void ensure_neighbors();
  /// Builds the fluid grid and puts every particle array in its cell order (order_ follows).
  void sort_particles_by_cell();
  /// The fluid-boundary lists (b_offsets, b_indices) from one batched query of the boundary grid.
  void find_boundary_neighbors();
  void update_neighbors_and_density();
  double try_step(double dt_cap, double t_limit);
  double choose_dt(double v_max, double a_max, double dt_cap, double t_limit) const;
  double step_dfsph(double dt_cap, double t_limit);
  double step_wcsph(double dt_cap, double t_limit);
  /// With warm_dv (DFSPH), also the density solve's warm-start step, from work_->kappa_over_rho.
  void compute_viscosity_and_gravity(std::vector<double>& accel, std::vector<double>* warm_dv = nullptr) const;
  /// The wall pair term p_i/rho_i^2 + p_b/rho_b^2 of a fluid particle and boundary particle b.
  double wall_pressure_term(double p_over_rho2, std::uint32_t b) const;
  /// WCSPH: the boundary particles' pressures from their fluid neighbours (Adami et al. 2012).
  void extrapolate_wall_pressure();
  /// Sizes a DFSPH solve's scratch and copies the velocities to work_->accel, where the solve predicts them.
  Work& start_solve();
  /// Adds the pressure acceleration of the stiffness `kappa` over dt to the
  /// predicted velocities of a DFSPH solve (work_->accel).
  void apply_stiffness(const std::vector<double>& kappa, double dt);
  /// The same for the kappa_i / rho_i already in work_->kappa_over_rho.
  void apply_kappa_over_rho(double dt);
  /// Particle i's density change rate from the predicted velocities (work_->accel).
  double predicted_density_rate(std::size_t i) const;
  int density_solve(double dt);
  int divergence_solve(double dt);
  /// Removes particles at the terminal boundary or outside the domain (after the
  /// position update, before the neighbour rebuild); counts them as pending.
  void remove_leaving();
  bool in_terminal(std::size_t i) const;
  bool outside_domain(std::size_t i) const;
  std::string check_blow_up() const;

  /// Adds the seconds since `since` to `slot` and returns now (a phase's end is the next's start).
  using Clock = std::chrono::steady_clock;
  Clock::time_point lap(double& slot, Clock::time_point since);
  void check_interrupt() const {
    if (params_.interrupt) params_.interrupt();
  }

  SolverParams params_;
  SolverProfile profile_;
  double mass_ = 0.0;
  double sound_speed_ = 0.0;
  double time_ = 0.0;
  double last_dt_ = 0.0;
  std::uint64_t next_id_ = 0;
  // Per particle, in the fluid grid's cell order (see Storage above).
  std::vector<std::uint64_t> ids_;
  std::vector<double> x_, v_, rho_, p_;
  std::vector<double> kappa_density_, kappa_divergence_;  ///< warm start, per particle
  /// order_[r]: where the particle of rank r (its place in id order) is in the arrays above.
  std::vector<std::uint32_t> order_;
  mutable Views views_;
  std::vector<double> boundary_xyz_, boundary_psi_;
  std::unique_ptr<Work> work_;
  bool neighbors_valid_ = false;
  // Running sums behind the metrics.
  mutable SolverMetrics metrics_;
  double predicted_error_ = 0.0, predicted_error_sum_ = 0.0;
  std::uint64_t pending_removed_ = 0, pending_lost_ = 0;  ///< removed in the step being tried
  double dt_sum_ = 0.0, density_error_sum_ = 0.0, density_iter_sum_ = 0.0, divergence_iter_sum_ = 0.0;
};

}  // namespace spillway::sph
