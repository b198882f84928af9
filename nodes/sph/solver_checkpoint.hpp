// An SPHSolver run's checkpoint: the solver's state, what the run keeps beside it (inflows,
// counters, running sums) and the frames recorded so far, as the core values that
// ComputeContext::save_checkpoint stores. Doubles throughout, so that a resumed run continues
// bit for bit (ids and counters are below 2^53).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "solver.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"

namespace spillway::sph {

struct RunCheckpoint {
  std::uint64_t frame = 0;  ///< the last frame recorded (frames holds 0..frame)
  Solver::State solver;
  /// Per inflow emitter, in emitter order: when its next layer is due, and the layers emitted.
  std::vector<double> inflow_next_time;
  std::vector<std::uint64_t> inflow_layers;
  std::uint64_t skipped_in_solid = 0, skipped_outside_container = 0, skipped_overlapping = 0;
  double speed_max = 0.0;
  double gauge_sum = 0.0;
  std::uint64_t gauge_samples = 0;
  double frame_error_mean_sum = 0.0, frame_error_mean_max = 0.0, frame_error_particle_max = 0.0;
  std::uint64_t frame_error_frames = 0;
  std::vector<ParticleFrames::FramePtr> frames;
};

std::map<std::string, ValuePtr> encode_checkpoint(const RunCheckpoint& c, double fps);
/// Throws std::runtime_error saying what is wrong with a state of another layout or a damaged one.
RunCheckpoint decode_checkpoint(const std::map<std::string, ValuePtr>& state);

}  // namespace spillway::sph
