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
  /// Plans the frames' items: one by one (in parallel) the frames whose items the disk cache may
  /// hold, or every frame where RunState::plans_every_frame; the other frames' items, which no
  /// entry holds, are counted at once, so a plan costs what the cache holds, not what the range
  /// spans. Then plan_static: the static items they and the targets need.
  void plan_frames();
  /// A frame no cache entry holds an item of (see RunState::frame_states): its keys, and every
  /// item its targets pull runs. A run plans such a frame when it comes to it.
  void plan_uncached(FrameState& fs);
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
  // Backwards from the frame's per-frame targets: `verdict` gives a demanded item's plan, a hit
  // stops the walk and an item that runs demands its inputs (a static one is marked for plan_static).
  void walk_frame(std::int64_t frame, std::vector<Plan>& plans, const std::function<Plan(std::size_t)>& verdict);
  // The frames of this rank's range to plan one by one, in order.
  std::vector<std::int64_t> frames_to_plan() const;
  // The report's counts (and first keys) for the frames not planned one by one.
  void count_uncached();
  // Key of node i at `frame` (nullopt for static nodes); `frame_keys` holds this frame's keys of
  // upstream per-frame nodes.
  std::string item_key(std::size_t i, std::optional<std::int64_t> frame, const std::vector<std::string>* frame_keys);
  std::string frame_pattern(std::size_t i) const;

  RunState& st_;
  CacheIO& cache_;
  NodeRunner& runner_;
  Events& events_;
};

}  // namespace spillway::detail
