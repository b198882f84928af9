// What a run (or a plan) did, node by node: the source of `--report run.json`,
// the summary on stderr, and the rows of a sweep table.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace spillway {

/// A metric over the items (frames) of a node: per-frame nodes publish one value per frame.
struct MetricStats {
  double last = 0, min = std::numeric_limits<double>::infinity(), max = -std::numeric_limits<double>::infinity();
  double sum = 0;
  std::int64_t count = 0;
  void add(double v);
  double mean() const { return count ? sum / static_cast<double>(count) : 0.0; }
};

struct NodeReport {
  std::string name;
  std::string type;
  bool per_frame = false;
  bool needed = false;       ///< false: not needed by the targets, never constructed
  bool constructed = false;
  std::int64_t items = 0;    ///< 1 for a static node, the frame count for a per-frame one
  std::int64_t ran = 0;      ///< computed (cache misses)
  std::int64_t disk_hits = 0;
  std::int64_t memory_hits = 0;
  std::int64_t elided = 0;   ///< not loaded: everything downstream was a hit
  std::int64_t shared_loads = 0;  ///< distributed runs: loads of a value another rank computed in this run
  double wall_seconds = 0;     ///< time spent on this node in this run (compute, load, store)
  double compute_seconds = 0;  ///< compute time of its outputs, including the recorded time of cached ones
  std::uint64_t bytes = 0;     ///< size of the outputs produced or loaded
  std::map<std::string, MetricStats> metrics;
  std::vector<std::string> keys;  ///< cache keys (static nodes; the first frame's for per-frame ones)

  /// "run", "hit", "skipped" (not needed), "elided", or "mixed" for per-frame nodes with several.
  std::string status() const;
};

/// A file a writer node (NodeSpec::writes_files) wrote in this run, or found on disk as it had
/// written it (a cache hit): what a render farm checks before it moves the outputs on.
struct WrittenFile {
  std::string path;
  std::uint64_t bytes = 0;
  std::string checksum;  ///< XXH3-64 of the file's bytes, 16 hex digits (`xxhsum -H3` prints the same)
  std::string node;      ///< the writer node
  std::optional<std::int64_t> frame;  ///< the frame it was written for; nullopt for a static writer
  bool written = true;   ///< false: written by an earlier run and still as recorded (a cache hit)
};

struct RunReport {
  std::string graph;
  std::string command;  ///< "run" or "plan"
  std::optional<std::int64_t> first_frame, last_frame;
  std::string cache_dir;
  std::string cache_mode;
  int threads = 0;
  int ranks = 1;  ///< processes of a distributed run (threads is per rank)
  double wall_seconds = 0;
  std::vector<NodeReport> nodes;  ///< in the graph's file order
  std::vector<std::string> warnings;
  bool interrupted = false;
  std::string error;  ///< empty on success
  // For farms: who ran what, where, when, and what it left on disk.
  std::string version;                    ///< the program's, spillway::version()
  std::string start_time;                 ///< UTC, ISO 8601 to the second: "2026-12-18T06:05:00Z"
  std::string host;                       ///< gethostname(); rank 0's in a distributed run
  std::vector<std::string> command_line;  ///< the process's argv
  std::uint64_t peak_memory_bytes = 0;    ///< getrusage's ru_maxrss, the largest over the ranks
  std::vector<WrittenFile> files;         ///< sorted by path

  const NodeReport* find(const std::string& name) const;
  std::string to_json() const;
  /// A few lines for stderr.
  std::string summary() const;
  /// The plan as a table ("would run", "cache hit", "skipped").
  std::string plan_table() const;
};

}  // namespace spillway
