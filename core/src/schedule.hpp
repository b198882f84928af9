// Scheduling what a plan decided: the static items (one process, or dealt to the ranks of a
// distributed run) and the frames, each item pulled from its consumers.
#pragma once

#include <functional>

#include "compute.hpp"

namespace spillway::detail {

class Scheduler {
 public:
  /// `plan_uncached` plans a frame not planned one by one (RunState::frame_states) when it comes.
  Scheduler(RunState& state, CacheIO& cache, NodeRunner& runner, Events& events,
            std::function<void(FrameState&)> plan_uncached)
      : st_(state), cache_(cache), runner_(runner), events_(events), plan_uncached_(std::move(plan_uncached)) {}

  /// Static items that must run, in parallel as their inputs become ready; then the static targets.
  void run_static();
  /// The same for a distributed run: each item any rank must run is computed once (see schedule.cpp).
  void run_static_distributed();
  /// The frames of the range, in parallel; per frame, the items its targets pull.
  void run_frames();
  /// After the frames: the Gather nodes that are needed, and what they feed (gather.cpp).
  void run_gathers();

 private:
  const Outputs& obtain_gather(std::size_t i);
  /// Node `src`'s outputs at a frame already run, for a gatherer: from the cache, else recomputed.
  Outputs frame_outputs(FrameState& fs, std::size_t src);
  const Outputs& obtain_static(std::size_t i);
  const Outputs& obtain_frame(FrameState& fs, std::size_t i);
  void run_frame(FrameState& fs);
  std::vector<bool> run_by_any_rank();

  RunState& st_;
  CacheIO& cache_;
  NodeRunner& runner_;
  Events& events_;
  std::function<void(FrameState&)> plan_uncached_;
};

}  // namespace spillway::detail
