#include "spillway/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <tuple>

#include "json_text.hpp"
#include "spillway/cache.hpp"

namespace spillway {

void MetricStats::add(double v) {
  last = v;
  min = std::min(min, v);
  max = std::max(max, v);
  sum += v;
  ++count;
}

std::string NodeReport::status() const {
  if (!needed) return "skipped";
  int kinds = (ran > 0) + (disk_hits + memory_hits > 0) + (elided > 0);
  if (kinds > 1) return "mixed";
  if (ran > 0) return "run";
  if (disk_hits + memory_hits > 0) return "hit";
  if (elided > 0) return "elided";
  return "none";
}

const NodeReport* RunReport::find(const std::string& name) const {
  for (const auto& n : nodes)
    if (n.name == name) return &n;
  return nullptr;
}

namespace {
nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

// Sorted by path (then frame), so that a report does not depend on which thread finished first.
nlohmann::json files_json(std::vector<WrittenFile> files) {
  std::sort(files.begin(), files.end(), [](const WrittenFile& a, const WrittenFile& b) {
    return std::tie(a.path, a.frame) < std::tie(b.path, b.frame);
  });
  nlohmann::json out = nlohmann::json::array();
  for (const auto& f : files)
    out.push_back({{"path", f.path},
                   {"bytes", f.bytes},
                   {"xxh3_64", f.checksum},
                   {"node", f.node},
                   {"frame", f.frame ? nlohmann::json(*f.frame) : nlohmann::json(nullptr)},
                   {"written", f.written}});
  return out;
}
}  // namespace

std::string RunReport::to_json() const {
  using nlohmann::json;
  json j;
  j["spillway_report"] = 1;
  j["graph"] = graph;
  j["command"] = command;
  j["frames"] = first_frame ? json{{"first", *first_frame}, {"last", *last_frame}} : json(nullptr);
  j["cache"] = {{"dir", cache_dir}, {"mode", cache_mode}};
  j["threads"] = threads;
  j["ranks"] = ranks;
  j["wall_seconds"] = wall_seconds;
  j["interrupted"] = interrupted;
  j["error"] = error.empty() ? json(nullptr) : json(error);
  j["warnings"] = warnings;
  j["version"] = version;
  j["start_time"] = start_time;
  j["host"] = host;
  j["command_line"] = command_line;
  j["peak_memory_bytes"] = peak_memory_bytes;
  j["files"] = files_json(files);
  json totals = {{"ran", 0}, {"disk_hits", 0}, {"memory_hits", 0}, {"elided", 0}, {"skipped_nodes", 0}};
  json ns = json::array();
  for (const auto& n : nodes) {
    json m = json::object();
    for (const auto& [k, s] : n.metrics)
      m[k] = {{"last", number(s.last)}, {"min", number(s.min)}, {"max", number(s.max)},
              {"mean", number(s.mean())}, {"count", s.count}};
    ns.push_back({{"name", n.name},
                  {"type", n.type},
                  {"status", n.status()},
                  {"per_frame", n.per_frame},
                  {"needed", n.needed},
                  {"constructed", n.constructed},
                  {"items", n.items},
                  {"ran", n.ran},
                  {"disk_hits", n.disk_hits},
                  {"memory_hits", n.memory_hits},
                  {"elided", n.elided},
                  {"shared_loads", n.shared_loads},
                  {"wall_seconds", n.wall_seconds},
                  {"compute_seconds", n.compute_seconds},
                  {"bytes", n.bytes},
                  {"keys", n.keys},
                  {"metrics", m}});
    totals["ran"] = totals["ran"].get<std::int64_t>() + n.ran;
    totals["disk_hits"] = totals["disk_hits"].get<std::int64_t>() + n.disk_hits;
    totals["memory_hits"] = totals["memory_hits"].get<std::int64_t>() + n.memory_hits;
    totals["elided"] = totals["elided"].get<std::int64_t>() + n.elided;
    if (!n.needed) totals["skipped_nodes"] = totals["skipped_nodes"].get<std::int64_t>() + 1;
  }
  j["totals"] = totals;
  j["nodes"] = ns;
  return detail::dump_json(j, 2) + "\n";  // paths that are not UTF-8: \xHH
}

std::string RunReport::summary() const {
  std::int64_t ran = 0, hits = 0, elided = 0, skipped = 0;
  std::uint64_t bytes = 0;
  for (const auto& n : nodes) {
    ran += n.ran;
    hits += n.disk_hits + n.memory_hits;
    elided += n.elided;
    skipped += !n.needed;
    bytes += n.bytes;
  }
  std::ostringstream os;
  char buf[256];
  std::snprintf(buf, sizeof buf, "spillway: %s %s in %.3f s: %lld computed, %lld cache hits, %lld elided, %lld node%s not needed",
                interrupted ? "interrupted" : (error.empty() ? "finished" : "failed"), graph.c_str(), wall_seconds,
                static_cast<long long>(ran), static_cast<long long>(hits), static_cast<long long>(elided),
                static_cast<long long>(skipped), skipped == 1 ? "" : "s");
  os << buf;
  if (first_frame) os << ", frames " << *first_frame << ":" << *last_frame;
  if (ranks > 1) os << ", " << ranks << " ranks";
  os << "\n";
  // The slowest few nodes, since that is where a user looks next.
  std::vector<const NodeReport*> order;
  for (const auto& n : nodes)
    if (n.needed) order.push_back(&n);
  std::sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->wall_seconds > b->wall_seconds; });
  for (std::size_t i = 0; i < order.size() && i < 5; ++i) {
    const NodeReport& n = *order[i];
    std::snprintf(buf, sizeof buf, "  %-24s %-18s %-7s %9.3f s  %s\n", n.name.c_str(), n.type.c_str(),
                  n.status().c_str(), n.wall_seconds, format_bytes(n.bytes).c_str());
    os << buf;
  }
  return os.str();
}

std::string RunReport::plan_table() const {
  std::ostringstream os;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-24s %-20s %-9s %s\n", "NODE", "TYPE", "FRAMES", "PLAN");
  os << buf;
  for (const auto& n : nodes) {
    std::string plan;
    if (!n.needed) {
      plan = "skipped (not needed)";
    } else {
      auto part = [&](std::int64_t count, const char* what) {
        if (!count) return;
        if (!plan.empty()) plan += ", ";
        plan += n.per_frame ? std::to_string(count) + " " + what : std::string(what);
      };
      part(n.ran, "run");
      part(n.disk_hits, "cache hit");
      part(n.memory_hits, "memory hit");
      part(n.elided, "not loaded (downstream cached)");
    }
    std::snprintf(buf, sizeof buf, "%-24s %-20s %-9s %s\n", n.name.c_str(), n.type.c_str(),
                  n.per_frame ? std::to_string(n.items).c_str() : "static", plan.c_str());
    os << buf;
  }
  return os.str();
}

}  // namespace spillway
