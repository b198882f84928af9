// The report of a distributed run: every rank's counts folded into one, the same on every rank
// and equal in its totals to a one-process run's. Per-frame counts add up (the ranks' frames are
// disjoint); a static item counts once, as computed if any rank computed it, else as a hit if any
// rank loaded it. The ranks exchange their books as JSON (nlohmann_json) through allgather.
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "json_text.hpp"
#include "report_builder.hpp"

namespace spillway::detail {

namespace {

using nlohmann::json;

json node_counts(const NodeReport& n) {
  return {{"ran", n.ran},       {"disk", n.disk_hits},       {"mem", n.memory_hits},
          {"elided", n.elided}, {"shared", n.shared_loads},  {"wall", n.wall_seconds},
          {"compute", n.compute_seconds}, {"bytes", n.bytes}, {"constructed", n.constructed}};
}

// Node index -> [[frame, {metric: value}], ...]; non-finite values do not travel (JSON has none).
json item_metrics_json(const std::vector<std::map<std::int64_t, std::map<std::string, double>>*>& items) {
  json out = json::object();
  for (std::size_t i = 0; i < items.size(); ++i) {
    json list = json::array();
    for (const auto& [frame, m] : *items[i]) {
      std::map<std::string, double> finite;
      for (const auto& [k, v] : m)
        if (std::isfinite(v)) finite[k] = v;
      list.push_back({frame, finite});
    }
    if (!list.empty()) out[std::to_string(i)] = list;
  }
  return out;
}

// Every rank's warnings, each once, in rank order.
std::vector<std::string> merged_warnings(const std::vector<json>& ranks) {
  std::vector<std::string> warnings;
  for (const auto& r : ranks)
    for (const auto& w : r.at("warnings"))
      if (std::find(warnings.begin(), warnings.end(), w.get<std::string>()) == warnings.end())
        warnings.push_back(w.get<std::string>());
  return warnings;
}

// Node i's counts over all ranks, written into `n`.
void merge_counts(NodeReport& n, std::size_t i, bool per_frame, const std::vector<json>& ranks) {
  std::int64_t ran = 0, disk = 0, mem = 0, elided = 0, shared = 0;
  double wall = 0, compute = 0;
  std::uint64_t bytes = 0;
  bool constructed = false;
  for (const auto& r : ranks) {
    const auto& x = r.at("nodes").at(i);
    ran += x.at("ran").get<std::int64_t>();
    disk += x.at("disk").get<std::int64_t>();
    mem += x.at("mem").get<std::int64_t>();
    elided += x.at("elided").get<std::int64_t>();
    shared += x.at("shared").get<std::int64_t>();
    wall += x.at("wall").get<double>();
    if (per_frame) {
      compute += x.at("compute").get<double>();
      bytes += x.at("bytes").get<std::uint64_t>();
    } else {  // one value, however many ranks loaded it
      compute = std::max(compute, x.at("compute").get<double>());
      bytes = std::max(bytes, x.at("bytes").get<std::uint64_t>());
    }
    constructed = constructed || x.at("constructed").get<bool>();
  }
  if (!per_frame) {
    // One item: computed, else loaded (hit), else elided, as in one process.
    const bool any_ran = ran > 0, any_hit = !any_ran && disk + mem > 0;
    ran = any_ran ? 1 : 0;
    disk = any_hit && disk > 0 ? 1 : 0;
    mem = any_hit && disk == 0 && mem > 0 ? 1 : 0;
    elided = !any_ran && !any_hit && elided > 0 ? 1 : 0;
  }
  n.ran = ran;
  n.disk_hits = disk;
  n.memory_hits = mem;
  n.elided = elided;
  n.shared_loads = shared;
  n.wall_seconds = wall;
  n.compute_seconds = compute;
  n.bytes = bytes;
  n.constructed = constructed;
}

// Node i's metrics folded in frame order over all ranks, as one process folds them.
void merge_metrics(NodeReport& n, std::size_t i, const std::vector<json>& ranks) {
  std::map<std::int64_t, std::map<std::string, double>> folded;
  for (const auto& r : ranks) {
    const auto& it = r.at("items");
    auto f = it.find(std::to_string(i));
    if (f == it.end()) continue;
    for (const auto& e : *f) folded[e.at(0).get<std::int64_t>()] = e.at(1).get<std::map<std::string, double>>();
  }
  n.metrics.clear();
  for (const auto& [frame, metrics] : folded)
    for (const auto& [k, v] : metrics) n.metrics[k].add(v);
}

json files_json(const std::vector<WrittenFile>& files) {
  json out = json::array();
  for (const auto& f : files)
    out.push_back({f.path, f.bytes, f.checksum, f.node, f.frame ? json(*f.frame) : json(nullptr), f.written});
  return out;
}

// Every rank's files (their frames are disjoint; a static writer runs on one rank), and the
// largest peak memory: each rank is a process of its own, on a machine of its own or not.
void merge_files_and_memory(RunReport& report, const std::vector<json>& ranks) {
  report.files.clear();
  report.peak_memory_bytes = 0;
  for (const auto& r : ranks) {
    for (const auto& f : r.at("files")) {
      const json& frame = f.at(4);
      report.files.push_back(WrittenFile{f.at(0).get<std::string>(), f.at(1).get<std::uint64_t>(),
                                         f.at(2).get<std::string>(), f.at(3).get<std::string>(),
                                         frame.is_null() ? std::nullopt : std::optional(frame.get<std::int64_t>()),
                                         f.at(5).get<bool>()});
    }
    report.peak_memory_bytes = std::max(report.peak_memory_bytes, r.at("peak").get<std::uint64_t>());
  }
  report.host = ranks.front().at("host").get<std::string>();  // rank 0's: the merged report is the same on every rank
}

}  // namespace

void ReportBuilder::merge_ranks(Communicator& comm, const GraphIR& graph) {
  json mine = json::array();
  for (const auto& n : report_.nodes) mine.push_back(node_counts(n));
  std::vector<ItemMetrics*> items;
  for (auto& s : slots_) items.push_back(&s.item_metrics);
  const json gathered{{"nodes", mine},
                      {"items", item_metrics_json(items)},
                      {"warnings", report_.warnings},
                      {"files", files_json(report_.files)},
                      {"peak", report_.peak_memory_bytes},
                      {"host", report_.host}};
  const auto all = comm.allgather(dump_json(gathered));  // paths that are not UTF-8 go as \xHH
  std::vector<json> ranks;
  for (const auto& text : all) ranks.push_back(json::parse(text));
  report_.warnings = merged_warnings(ranks);
  merge_files_and_memory(report_, ranks);
  for (std::size_t i = 0; i < report_.nodes.size(); ++i) {
    merge_counts(report_.nodes[i], i, graph.nodes[i].per_frame, ranks);
    merge_metrics(report_.nodes[i], i, ranks);
  }
}

}  // namespace spillway::detail
