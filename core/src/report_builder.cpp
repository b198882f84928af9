#include "report_builder.hpp"

namespace spillway::detail {

ReportBuilder::ReportBuilder(const GraphIR& graph, bool planning) : planning_(planning), slots_(graph.nodes.size()) {
  report_.graph = graph.file.string();
  report_.command = planning ? "plan" : "run";
  for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
    slots_[i].report.name = graph.nodes[i].name;
    slots_[i].report.type = graph.nodes[i].type;
    slots_[i].report.per_frame = graph.nodes[i].per_frame;
  }
}

void ReportBuilder::count(NodeReport& report, ItemOutcome outcome) {
  switch (outcome) {
    case ItemOutcome::Ran: ++report.ran; break;
    case ItemOutcome::DiskHit: ++report.disk_hits; break;
    case ItemOutcome::MemoryHit: ++report.memory_hits; break;
    case ItemOutcome::Elided: ++report.elided; break;
    case ItemOutcome::SharedLoad: ++report.shared_loads; break;
    case ItemOutcome::Collective: break;  // rank 0 counts it
  }
}

void ReportBuilder::item_planned(std::size_t node, std::optional<std::int64_t> /*frame*/, ItemOutcome planned) {
  // A run counts what it did, not what it planned; a plan has nothing else to count.
  if (!planning_ || planned == ItemOutcome::SharedLoad || planned == ItemOutcome::Collective) return;
  Slot& s = slots_[node];
  std::lock_guard lock(s.mutex);
  count(s.report, planned);
}

void ReportBuilder::node_key(std::size_t node, const std::string& key) {
  Slot& s = slots_[node];
  std::lock_guard lock(s.mutex);
  s.report.keys.push_back(key);
}

void ReportBuilder::item_finished(const ItemEvent& e) {
  Slot& s = slots_[e.node];
  std::lock_guard lock(s.mutex);
  count(s.report, e.outcome);
  if (e.outcome == ItemOutcome::Elided) return;  // nothing was spent on it
  s.report.wall_seconds += e.wall_seconds;
  // A shared load or a collective peer's share only took time: the value is counted where it was computed.
  if (e.outcome == ItemOutcome::SharedLoad || e.outcome == ItemOutcome::Collective) return;
  s.report.compute_seconds += e.compute_seconds;
  if (e.metrics) s.item_metrics[e.frame.value_or(-1)] = *e.metrics;
  s.report.bytes += e.bytes;
}

void ReportBuilder::item_recorded(std::size_t node, const std::map<std::string, double>& metrics,
                                  double compute_seconds) {
  Slot& s = slots_[node];
  std::lock_guard lock(s.mutex);
  s.item_metrics[-1] = metrics;
  s.report.compute_seconds += compute_seconds;
}

void ReportBuilder::warning(const std::string& message) {
  std::lock_guard lock(warn_mutex_);
  report_.warnings.push_back(message);
}

void ReportBuilder::finish_node(std::size_t node, bool needed, bool constructed, std::int64_t items) {
  Slot& s = slots_[node];
  for (const auto& [frame, metrics] : s.item_metrics)
    for (const auto& [k, v] : metrics) s.report.metrics[k].add(v);
  s.report.needed = needed;
  s.report.constructed = constructed;
  s.report.items = items;
  report_.nodes.push_back(s.report);
}

}  // namespace spillway::detail
