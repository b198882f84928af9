#include "solver_checkpoint.hpp"

#include <stdexcept>

namespace spillway::sph {

namespace {

/// Bump when the layout below changes: a checkpoint of another layout is not resumed.
constexpr double kLayout = 1;

std::vector<double> as_doubles(const std::vector<std::uint64_t>& v) { return {v.begin(), v.end()}; }
std::vector<std::uint64_t> as_counts(const std::vector<double>& v) {
  std::vector<std::uint64_t> out;
  out.reserve(v.size());
  for (double d : v) out.push_back(static_cast<std::uint64_t>(d));
  return out;
}

/// The scalars, in one fixed order for writing and reading (`F` visits a double& or std::uint64_t&;
/// ints are visited through a temporary by the callers below).
template <class C, class F>
void visit_scalars(C& c, F&& f) {
  auto& s = c.solver;
  auto& m = s.metrics;
  f(c.frame), f(s.time), f(s.last_dt), f(s.next_id), f(s.predicted_error), f(s.predicted_error_sum), f(s.dt_sum);
  f(s.density_error_sum), f(s.density_iter_sum), f(s.divergence_iter_sum);
  f(m.steps), f(m.retries), f(m.dt_min), f(m.dt_mean), f(m.dt_max), f(m.density_error_mean), f(m.density_error_max);
  f(m.density_error_particle_max), f(m.density_error_predicted_mean), f(m.density_error_predicted_max);
  f(m.density_iterations_mean), f(m.density_iterations_max), f(m.divergence_iterations_mean);
  f(m.divergence_iterations_max), f(m.density_solves_at_cap), f(m.particles_added), f(m.particles_alive);
  f(m.particles_lost), f(m.particles_removed);
  f(c.skipped_in_solid), f(c.skipped_outside_container), f(c.skipped_overlapping), f(c.speed_max);
  f(c.gauge_sum), f(c.gauge_samples), f(c.frame_error_mean_sum), f(c.frame_error_mean_max);
  f(c.frame_error_particle_max), f(c.frame_error_frames);
}

ValuePtr vec(std::vector<double> v) { return std::make_shared<Vector>(std::move(v)); }

template <class T>
std::shared_ptr<const T> get(const std::map<std::string, ValuePtr>& state, const std::string& name) {
  auto it = state.find(name);
  auto typed = it == state.end() ? nullptr : std::dynamic_pointer_cast<const T>(it->second);
  if (!typed) throw std::runtime_error("the checkpoint lacks '" + name + "'");
  return typed;
}

}  // namespace

std::map<std::string, ValuePtr> encode_checkpoint(const RunCheckpoint& c, double fps) {
  std::vector<double> scalars{kLayout};
  visit_scalars(c, [&](const auto& v) { scalars.push_back(static_cast<double>(v)); });
  const Solver::State& s = c.solver;
  return {{"scalars", vec(std::move(scalars))},
          {"ids", vec(as_doubles(s.ids))},
          {"x", vec(s.x)},
          {"v", vec(s.v)},
          {"rho", vec(s.rho)},
          {"p", vec(s.p)},
          {"kappa_density", vec(s.kappa_density)},
          {"kappa_divergence", vec(s.kappa_divergence)},
          {"inflow_next_time", vec(c.inflow_next_time)},
          {"inflow_layers", vec(as_doubles(c.inflow_layers))},
          {"frames", std::make_shared<ParticleFrames>(fps, 0.0, c.frames)}};
}

RunCheckpoint decode_checkpoint(const std::map<std::string, ValuePtr>& state) {
  RunCheckpoint c;
  const std::vector<double>& scalars = get<Vector>(state, "scalars")->values;
  std::size_t count = 0;
  visit_scalars(c, [&](const auto&) { ++count; });
  if (scalars.size() != count + 1 || scalars[0] != kLayout)
    throw std::runtime_error("the checkpoint is of another layout (written by another version of SPHSolver)");
  std::size_t k = 1;
  visit_scalars(c, [&](auto& v) { v = static_cast<std::remove_reference_t<decltype(v)>>(scalars[k++]); });
  Solver::State& s = c.solver;
  s.ids = as_counts(get<Vector>(state, "ids")->values);
  s.x = get<Vector>(state, "x")->values;
  s.v = get<Vector>(state, "v")->values;
  s.rho = get<Vector>(state, "rho")->values;
  s.p = get<Vector>(state, "p")->values;
  s.kappa_density = get<Vector>(state, "kappa_density")->values;
  s.kappa_divergence = get<Vector>(state, "kappa_divergence")->values;
  c.inflow_next_time = get<Vector>(state, "inflow_next_time")->values;
  c.inflow_layers = as_counts(get<Vector>(state, "inflow_layers")->values);
  const auto frames = get<ParticleFrames>(state, "frames");
  for (std::size_t i = 0; i < frames->size(); ++i) c.frames.push_back(frames->frame_ptr(i));
  if (c.frames.size() != c.frame + 1) throw std::runtime_error("the checkpoint's frames do not match its frame count");
  return c;
}

}  // namespace spillway::sph
