// Computing one item: construct the node on first use, compute it in isolation, check its
// outputs, then keep them (memory store, disk cache).
#pragma once

#include "cache_io.hpp"

namespace spillway::detail {

/// A Gather node's per-frame inputs, handed over in frame order by the scheduler (gather.cpp).
struct FrameFeed {
  using Each = std::function<void(std::int64_t, const std::map<std::string, ValuePtr>&)>;
  std::int64_t frames = 0;                 ///< how many frames `each` hands over
  std::function<void(const Each&)> each;  ///< calls its argument once a frame, in frame order
};

class NodeRunner {
 public:
  NodeRunner(RunState& state, CacheIO& cache, Events& events) : st_(state), cache_(cache), events_(events) {}

  /// Node i's instance, constructed once (a failure is rethrown as a RunError on every call).
  Node* construct(std::size_t i);
  /// Computes node i's item at `frame` from its inputs (with their keys, for the manifest).
  Outputs compute(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                  const std::map<std::string, ValuePtr>& inputs, const std::map<std::string, std::string>& input_keys,
                  const FrameFeed* feed = nullptr);

 private:
  /// Throws a RunError unless every declared output is there and every value is finite.
  void check_outputs(const NodeState& ns, std::optional<std::int64_t> frame, const Outputs& outputs) const;

  RunState& st_;
  CacheIO& cache_;
  Events& events_;
};

/// Turns whatever a node threw into a RunError naming it (Cancelled into Interrupted).
[[noreturn]] void rethrow_as_run_error(const NodeState& ns, std::optional<std::int64_t> frame, std::exception_ptr ep,
                                       const std::string& context);

}  // namespace spillway::detail
