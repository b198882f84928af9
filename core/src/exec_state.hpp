// The state one run (or plan) shares between its parts: planning (plan.cpp), cache I/O
// (cache_io.cpp), computing an item (compute.cpp), scheduling (schedule.cpp) and the
// executor that holds them together (executor.cpp). Private to the core library.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "report_builder.hpp"
#include "spillway/cache.hpp"
#include "spillway/executor.hpp"
#include "spillway/observer.hpp"

namespace spillway::detail {

/// What an item needs, as planned. Anything but Run is a hint: the executor still
/// falls back to computing when a hit turns out unusable.
/// SharedLoad (distributed runs): another rank computes the item and stores it in the
/// shared disk cache; this rank loads it from there when it needs it.
enum class Plan : std::uint8_t { None, Elided, MemoryHit, DiskHit, Run, SharedLoad };

/// A disk cache entry read while planning (a writer's, to check its files), kept so that
/// running does not read it a second time.
struct LoadedEntry {
  Outputs outputs;
  EntryManifest manifest;
};

struct NodeState {
  const NodeIR* ir = nullptr;
  bool needed = false;
  bool is_target = false;
  std::string prefix;      // key prefix
  std::string static_key;  // for static nodes
  // Per-frame nodes: the key with the frame left out, which fixes the item's key at every frame
  // (how a gatherer's key names the items it gathers without listing them, gather.cpp).
  std::string frame_pattern;
  Params params;
  std::once_flag construct_once;
  std::unique_ptr<Node> instance;
  std::exception_ptr construct_error;
  std::atomic<bool> constructed{false};
  std::vector<std::size_t> static_consumers;
  // A Gather node or a node downstream of one: keyed, planned and run after the frames (gather.cpp).
  bool gathered = false;
  // A per-frame node a Gather node that runs reads every frame: its items are pulled with the targets'.
  bool feeds_gather = false;

  // Static items only.
  std::mutex item_mutex;
  Plan plan = Plan::None;
  bool done = false;
  Outputs outputs;
  std::atomic<bool> demanded{false};
  std::optional<LoadedEntry> preloaded;
};

struct FrameState {
  std::int64_t frame = 0;
  std::vector<std::string> keys;
  std::vector<Plan> plans;
  std::vector<bool> done;
  std::vector<Outputs> outputs;
  std::vector<std::optional<LoadedEntry>> preloaded;
  // While running: how many of the frame's items may still read each item's outputs (from the
  // plan); at 0 its outputs are let go, -1 once they were (schedule.cpp).
  std::vector<int> uses;
};

/// The observers of a run: the report builder, the caller's observer, and (for warnings)
/// the progress sink.
class Events {
 public:
  Events(ReportBuilder& report, RunObserver* extra, ProgressSink* progress)
      : report_(report), extra_(extra), progress_(progress) {}
  void item_planned(std::size_t node, std::optional<std::int64_t> frame, Plan plan);
  /// `count` per-frame items of node `node` planned alike, counted at once; the caller's observer,
  /// if there is one, still hears of each (`each_frame` lists their frames).
  void items_planned(std::size_t node, std::int64_t count, Plan plan,
                     const std::function<void(const std::function<void(std::int64_t)>&)>& each_frame);
  void node_key(std::size_t node, const std::string& key);
  void item_finished(const ItemEvent& event);
  void item_recorded(std::size_t node, const std::map<std::string, double>& metrics, double compute_seconds);
  void warning(const std::string& message);

 private:
  ReportBuilder& report_;
  RunObserver* extra_;
  ProgressSink* progress_;
};

struct RunState {
  RunState(const GraphIR& graph, const RunOptions& options, bool planning)
      : g(graph), opt(options), planning(planning), nodes(graph.nodes.size()) {}
  bool distributed() const { return opt.comm && opt.comm->size() > 1; }
  int rank() const { return opt.comm ? opt.comm->rank() : 0; }
  /// How many frames of the run's range node `n` is computed for (its `frames:` selection).
  std::int64_t selected_frames(const NodeIR& n) const;

  const GraphIR& g;
  const RunOptions& opt;
  const bool planning;
  std::vector<NodeState> nodes;
  std::vector<std::size_t> order;          ///< the needed nodes, in topological order
  std::optional<FrameRange> frames;        ///< this rank's frames (all of them in one process)
  std::optional<FrameRange> full_frames;   ///< the run's whole range
  /// The frames planned one by one, in frame order: every frame of the range when
  /// `plans_every_frame()`, else those whose items the disk cache may hold. Any other frame of the
  /// range has no cached item, so its plan follows from the graph alone (Planner::plan_uncached).
  std::vector<FrameState> frame_states;
  bool gathers = false;                    ///< a needed node gathers frames (frame keys are kept)
  /// A caller's memory store (a sweep's) may hold any frame's items: then every frame is planned
  /// one by one, up front.
  bool plans_every_frame() const { return opt.memory != nullptr; }
  /// The frame's state if it was planned one by one, else null.
  const FrameState* planned_frame(std::int64_t frame) const {
    auto it = std::lower_bound(frame_states.begin(), frame_states.end(), frame,
                               [](const FrameState& fs, std::int64_t f) { return fs.frame < f; });
    return it != frame_states.end() && it->frame == frame ? &*it : nullptr;
  }
  FrameState* planned_frame(std::int64_t frame) {
    return const_cast<FrameState*>(static_cast<const RunState*>(this)->planned_frame(frame));
  }
  /// Whether the memory store keeps node i's items: static ones always; per-frame ones only when
  /// something may read them again (a gatherer that runs, or the caller's next run), else they go
  /// with their frame.
  bool keeps_in_memory(std::size_t i) const {
    return !g.nodes[i].per_frame || opt.memory != nullptr || nodes[i].feeds_gather;
  }
};

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// "node 'name'" with " frame N" for a per-frame item: how warnings name an item.
std::string item_name(const NodeIR& n, std::optional<std::int64_t> frame);
/// The total size of a set of outputs.
std::uint64_t outputs_bytes(const Outputs& outputs);

}  // namespace spillway::detail
