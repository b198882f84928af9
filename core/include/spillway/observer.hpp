// What a run tells those who watch it, item by item (as Taskflow's ObserverInterface and
// Gaffer's Monitor do): the executor plans and computes, observers keep the books. The
// RunReport of a run is built by one such observer; RunOptions::observer adds another.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

namespace spillway {

class Value;

/// How an item (a node at a frame, or a static node) was or would be obtained.
enum class ItemOutcome : std::uint8_t {
  Ran,         ///< computed (a cache miss)
  MemoryHit,   ///< taken from the memory store
  DiskHit,     ///< loaded from the disk cache
  SharedLoad,  ///< distributed runs: loaded from the disk cache after another rank computed it
  Elided,      ///< not needed after all: everything downstream was a hit
  Collective,  ///< distributed runs: computed with the other ranks at once; rank 0 counts it as Ran
};

/// One item done. Fields that do not apply to the outcome are zero (metrics: null).
struct ItemEvent {
  std::size_t node = 0;               ///< index into GraphIR::nodes
  std::optional<std::int64_t> frame;  ///< nullopt for a static node
  ItemOutcome outcome = ItemOutcome::Ran;
  double wall_seconds = 0;     ///< time this run spent on the item (compute, load, store)
  double compute_seconds = 0;  ///< its compute time, the recorded one for a hit
  const std::map<std::string, double>* metrics = nullptr;  ///< for Ran and the hits
  std::uint64_t bytes = 0;     ///< size of the outputs, for Ran and the hits
  /// The item's outputs by port, for Ran and the hits (null otherwise). The run report takes the
  /// files a writer node (NodeSpec::writes_files) wrote from them: any output that is a table
  /// with the columns path, bytes and checksum, as the Writer's `files` is.
  const std::map<std::string, std::shared_ptr<const Value>>* outputs = nullptr;
};

/// Receives a run's events. Called from the executor's worker threads, several at once:
/// an implementation guards its own state. The default of every event is to ignore it.
class RunObserver {
 public:
  virtual ~RunObserver() = default;
  /// The plan's verdict for an item, before anything runs (a run may still compute a
  /// planned hit that turns out unusable).
  virtual void item_planned(std::size_t /*node*/, std::optional<std::int64_t> /*frame*/, ItemOutcome /*planned*/) {}
  /// The cache key that stands for a node: a static node's, or a per-frame node's first frame's.
  virtual void node_key(std::size_t /*node*/, const std::string& /*key*/) {}
  virtual void item_finished(const ItemEvent& /*event*/) {}
  /// The metrics and compute time recorded with a cached static item this run never loaded.
  virtual void item_recorded(std::size_t /*node*/, const std::map<std::string, double>& /*metrics*/,
                             double /*compute_seconds*/) {}
  virtual void warning(const std::string& /*message*/) {}
};

}  // namespace spillway
