// The RunReport of a run or a plan, built as an observer of its events, and merged over the
// ranks of a distributed run.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "spillway/communicator.hpp"
#include "spillway/graph.hpp"
#include "spillway/observer.hpp"
#include "spillway/report.hpp"

namespace spillway::detail {

class ReportBuilder final : public RunObserver {
 public:
  /// `planning`: a plan counts the items as planned; a run counts them as they finish.
  ReportBuilder(const GraphIR& graph, bool planning);

  /// The run's header fields (graph, cache, threads, frames, ...) are set here directly.
  RunReport& report() { return report_; }

  void item_planned(std::size_t node, std::optional<std::int64_t> frame, ItemOutcome planned) override;
  /// `count` items of a node planned alike (a plan's frames that no cache entry distinguishes).
  void items_planned(std::size_t node, std::int64_t count, ItemOutcome planned);
  void node_key(std::size_t node, const std::string& key) override;
  void item_finished(const ItemEvent& event) override;
  void item_recorded(std::size_t node, const std::map<std::string, double>& metrics, double compute_seconds) override;
  void warning(const std::string& message) override;

  /// Closes a node's books: its metrics folded in frame order, and what only the executor knows.
  void finish_node(std::size_t node, bool needed, bool constructed, std::int64_t items);
  /// After every node is finished: folds every rank's counts into one report, the same on
  /// every rank (see report_merge.cpp).
  void merge_ranks(Communicator& comm, const GraphIR& graph);

 private:
  using ItemMetrics = std::map<std::int64_t, std::map<std::string, double>>;  ///< by frame, -1 for static
  struct Slot {
    std::mutex mutex;
    NodeReport report;
    // Metrics by frame, folded into the report in frame order so that the aggregates do not
    // depend on which thread finished first.
    ItemMetrics item_metrics;
  };
  void count(NodeReport& report, ItemOutcome outcome, std::int64_t n = 1);
  void record_files(const ItemEvent& event);

  bool planning_;
  std::vector<Slot> slots_;
  std::mutex warn_mutex_;
  std::mutex files_mutex_;
  std::vector<bool> writes_files_;  ///< by node: NodeSpec::writes_files
  RunReport report_;
};

}  // namespace spillway::detail
