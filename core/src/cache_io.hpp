// Cache I/O of a run: probing and loading entries from the memory store and the disk cache,
// checking what was loaded, and storing what was computed with its manifest.
#pragma once

#include <functional>

#include "exec_state.hpp"

namespace spillway::detail {

class CacheIO {
 public:
  CacheIO(const RunState& state, Events& events);

  const DiskCache& disk() const { return disk_; }
  bool disk_enabled(const NodeState& ns) const { return ns.ir->cache == CachePolicy::Disk; }
  /// Can other processes (ranks) load this node's items from the disk cache?
  bool shareable(const NodeState& ns) const { return disk_enabled(ns) && disk_.writes(); }

  /// Is a cached copy of node i's item usable? Cheap: no checksum, no value loaded, but for
  /// writers (`node` constructs the node, to check its files): their entry is loaded into
  /// `preloaded`, for load() to use.
  Plan probe(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
             const std::function<const Node*()>& node, std::optional<LoadedEntry>* preloaded);
  /// Loads from memory, `preloaded` or disk; nullopt (after a warning if the entry was bad) to compute instead.
  std::optional<Outputs> load(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                              std::optional<LoadedEntry>* preloaded = nullptr);
  /// The item, if another process published it since planning (checked under its claim, so
  /// that a concurrent run reuses what this one has not started). Quiet when there is none.
  /// A writer's entry counts only while its files are as recorded (`node` checks them).
  std::optional<Outputs> load_published(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                                        const Node& node);
  /// A static value another rank computed in this run and stored in the shared disk cache.
  std::optional<Outputs> load_shared(std::size_t i, const std::string& key);
  /// An item this run has already had, read again without an event (how a gatherer reads the frames'
  /// items after they ran): from the memory store, else the disk cache; nullopt if neither holds it.
  std::optional<Outputs> reload(std::size_t i, const std::string& key);
  /// Reports the recorded metrics of an entry that was not loaded (an elided static item).
  void add_recorded_metrics(std::size_t i, const std::string& key);

  /// Outputs of node i just computed: into the memory store, if anything may read them again
  /// (RunState::keeps_in_memory; a per-frame value nobody rereads would only crowd the store).
  void remember(std::size_t i, const std::string& key, const Recorded& recorded) {
    if (st_.keeps_in_memory(i)) memory_.put(key, recorded);
  }
  /// Outputs just computed: into the disk cache, with their manifest (a warning if that fails).
  void store(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
             const std::map<std::string, std::string>& input_keys, const Recorded& recorded,
             const std::vector<std::string>& warnings);
  /// Taken before computing an item that will be stored (see DiskCache::claim).
  DiskCache::Claim claim(const std::string& key) const { return disk_.claim(key); }

 private:
  bool usable(const NodeState& ns, const Outputs& outputs);

  const RunState& st_;
  Events& events_;
  DiskCache disk_;
  MemoryStore own_memory_;
  MemoryStore& memory_;
};

}  // namespace spillway::detail
