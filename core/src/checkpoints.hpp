// Checkpoints of an item being computed (ComputeContext::save_checkpoint): entries of the
// disk cache of their own, <NodeType>/<key>-checkpoint-<position>/, written by DiskCache::store
// (so published atomically and checked like any entry, listed and collected by `spillway cache`).
#pragma once

#include <optional>
#include <string>

#include "exec_state.hpp"

namespace spillway::detail {

class Checkpoints {
 public:
  /// `save`/`load`: whether this item may write / read checkpoints (the cache mode and the node's
  /// cache policy decide). `base`: the manifest fields every checkpoint of the item shares.
  Checkpoints(const DiskCache& disk, Events& events, EntryManifest base, bool save, bool load)
      : disk_(disk), events_(events), base_(std::move(base)), save_(save), load_(load) {}

  /// Publishes a checkpoint at `position`, then removes the item's older ones. False (after a
  /// warning, the first time) when it could not be written.
  bool save(double position, const std::map<std::string, ValuePtr>& state);
  /// The readable checkpoint furthest on; an unreadable one is warned of and skipped.
  std::optional<Checkpoint> load_latest();

 private:
  const DiskCache& disk_;
  Events& events_;
  EntryManifest base_;
  bool save_, load_;
  bool warned_ = false;
};

/// Removes every checkpoint of the entry `key` (once the entry itself is stored).
void remove_checkpoints(const DiskCache& disk, const std::string& node_type, const std::string& key);

}  // namespace spillway::detail
