#include "report_builder.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <ctime>
#include <fstream>
#include <iterator>

#include "spillway/node.hpp"
#include "spillway/value.hpp"
#include "spillway/version.hpp"

namespace spillway::detail {

namespace {

std::string utc_now_iso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return {};
  return buf;
}

/// The process's argv as the kernel has it, whoever embeds the engine (the program, a test, a
/// plugin's host): NUL-separated in /proc/self/cmdline. Empty where there is no /proc.
std::vector<std::string> command_line() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::string> args;
  for (std::size_t start = 0; start < text.size();) {
    const std::size_t end = text.find('\0', start);
    args.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return args;
}

/// The largest resident set the process has had so far; Linux gives ru_maxrss in KiB.
std::uint64_t peak_memory_bytes() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0 || usage.ru_maxrss < 0) return 0;
  return static_cast<std::uint64_t>(usage.ru_maxrss) * 1024u;
}

}  // namespace

ReportBuilder::ReportBuilder(const GraphIR& graph, bool planning)
    : planning_(planning), slots_(graph.nodes.size()), writes_files_(graph.nodes.size(), false) {
  report_.graph = graph.file.string();
  report_.command = planning ? "plan" : "run";
  report_.version = spillway::version();
  report_.start_time = utc_now_iso8601();
  report_.host = host_name();
  report_.command_line = command_line();
  for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
    slots_[i].report.name = graph.nodes[i].name;
    slots_[i].report.type = graph.nodes[i].type;
    slots_[i].report.per_frame = graph.nodes[i].per_frame;
    writes_files_[i] = graph.nodes[i].spec != nullptr && graph.nodes[i].spec->writes_files;
  }
}

// A writer's files, from any output table with the columns path, bytes and checksum (observer.hpp):
// the Writer's `files`, and a plugin's writer that records its files the same way.
void ReportBuilder::record_files(const ItemEvent& e) {
  if (!writes_files_[e.node] || e.outputs == nullptr) return;
  std::vector<WrittenFile> found;
  for (const auto& [port, value] : *e.outputs) {
    const auto* table = dynamic_cast<const Table*>(value.get());
    if (table == nullptr) continue;
    try {
      const auto& paths = std::get<std::vector<std::string>>(table->column("path"));
      const auto& bytes = std::get<std::vector<double>>(table->column("bytes"));
      const auto& checksums = std::get<std::vector<std::string>>(table->column("checksum"));
      for (std::size_t k = 0; k < paths.size(); ++k)
        found.push_back(WrittenFile{paths[k], static_cast<std::uint64_t>(bytes[k]), checksums[k],
                                    slots_[e.node].report.name, e.frame, e.outcome == ItemOutcome::Ran});
    } catch (const std::exception&) {
      continue;  // a table of something else (std::out_of_range, std::bad_variant_access)
    }
  }
  std::lock_guard lock(files_mutex_);
  report_.files.insert(report_.files.end(), found.begin(), found.end());
}

void ReportBuilder::count(NodeReport& report, ItemOutcome outcome, std::int64_t n) {
  switch (outcome) {
    case ItemOutcome::Ran: report.ran += n; break;
    case ItemOutcome::DiskHit: report.disk_hits += n; break;
    case ItemOutcome::MemoryHit: report.memory_hits += n; break;
    case ItemOutcome::Elided: report.elided += n; break;
    case ItemOutcome::SharedLoad: report.shared_loads += n; break;
    case ItemOutcome::Collective: break;  // rank 0 counts it
  }
}

void ReportBuilder::item_planned(std::size_t node, std::optional<std::int64_t> /*frame*/, ItemOutcome planned) {
  items_planned(node, 1, planned);
}

void ReportBuilder::items_planned(std::size_t node, std::int64_t n, ItemOutcome planned) {
  // A run counts what it did, not what it planned; a plan has nothing else to count.
  if (!planning_ || planned == ItemOutcome::SharedLoad || planned == ItemOutcome::Collective) return;
  Slot& s = slots_[node];
  std::lock_guard lock(s.mutex);
  count(s.report, planned, n);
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
  if (e.metrics && !e.metrics->empty()) s.item_metrics[e.frame.value_or(-1)] = *e.metrics;  // none: nothing to fold
  s.report.bytes += e.bytes;
  record_files(e);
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
  // Nodes are finished after the run: the last one's call reads the run's peak.
  report_.peak_memory_bytes = peak_memory_bytes();
}

}  // namespace spillway::detail
