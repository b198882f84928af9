// Planning a run: the targets, the needed set, the frame range, the cache keys, and for
// each item (node, frame) whether it runs, hits a cache or is elided.
#pragma once

#include "compute.hpp"

namespace spillway::detail {

class Planner {
 public:
  Planner(RunState& state, CacheIO& cache, NodeRunner& runner, Events& events)
      : st_(state), cache_(cache), runner_(runner), events_(events) {}

  /// Marks the targets and what they need, in topological order (RunState::order).
  /// Throws GraphError for bad targets.
  void select();
  /// The run's frames (and this rank's block), if a needed node is per frame; throws GraphError if none is given.
  void choose_frames();
  /// Parameters, key prefixes and static keys of the needed nodes.
  void hash_keys();
  /// Plans every frame's items (in parallel), then the static items they and the targets need.
  void plan_frames();
  void check_frame_state_size() const;
  void plan_static();

 private:
  // Gather nodes (gather.cpp): which nodes are gathered (refused in a distributed run), then, once
  // every frame's keys are known, their keys and plans (before the frames': a running gatherer
  // demands its per-frame inputs in every frame).
  void mark_gathered();
  void plan_gathers();
  std::string gather_key(std::size_t i) const;
  void frame_keys(FrameState& fs);
  void plan_frame(FrameState& fs, bool first);
  // Key of node i at `frame` (nullopt for static nodes); `frame_keys` holds this frame's keys of
  // upstream per-frame nodes.
  std::string item_key(std::size_t i, std::optional<std::int64_t> frame, const std::vector<std::string>* frame_keys);

  RunState& st_;
  CacheIO& cache_;
  NodeRunner& runner_;
  Events& events_;
};

}  // namespace spillway::detail
