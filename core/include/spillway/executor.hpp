// Evaluation: pull-based from the requested targets, static nodes once (independent
// ones in parallel), per-frame nodes for each frame of a range (frames in parallel).
//
// A run has two phases, kept apart so that a distributed executor can reuse the
// first: plan() decides, from cache keys and the cache's contents, what each
// (node, frame) item needs (run, load, or nothing); execute() carries that out.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/cache.hpp"
#include "spillway/communicator.hpp"
#include "spillway/graph.hpp"
#include "spillway/observer.hpp"
#include "spillway/progress.hpp"
#include "spillway/report.hpp"

namespace spillway {

struct RunOptions {
  std::vector<std::string> targets;      ///< "node" or "node.port"; empty: the graph's outputs
  std::optional<FrameRange> frames;      ///< overrides the graph's `frames:`
  std::filesystem::path cache_dir;       ///< empty: <graph folder>/.spillway/cache
  CacheMode cache_mode = CacheMode::Auto;
  int threads = 0;                       ///< 0: all cores
  std::uint64_t memory_budget = 2ull << 30;
  ProgressSink* progress = nullptr;      ///< may be null
  MemoryStore* memory = nullptr;         ///< shared store (sweeps); null: a private one per run
  /// The ranks of a distributed run (null or size 1: one process). Each rank computes its
  /// block of the frames; static items run once, on one rank, and reach the others through
  /// the (shared) disk cache; collective nodes run on all ranks at once. Every rank must call
  /// run() with the same graph and options; all return the same merged report.
  Communicator* comm = nullptr;
  /// Told of every item planned and done, beside the run's report (may be null; see observer.hpp).
  RunObserver* observer = nullptr;
};

/// A failure while running: names the node (and frame) and what to change.
class RunError : public std::runtime_error {
 public:
  RunError(std::string node, std::optional<std::int64_t> frame, const std::string& message, std::string hint);
  std::string node;
  std::optional<std::int64_t> frame;
  std::string hint;
  int rank = -1;  ///< the rank it failed on, in a distributed run (-1: one process)
};

/// Thrown when the run was interrupted (SIGINT); the report says what was done.
class Interrupted : public std::runtime_error {
 public:
  Interrupted() : std::runtime_error("interrupted") {}
};

/// The default cache folder for a graph file.
std::filesystem::path default_cache_dir(const GraphIR& graph);

/// Works out what a run would do, touching nothing (no node is constructed or run).
/// Throws GraphError for bad targets or a missing frame range.
RunReport plan(const GraphIR& graph, const RunOptions& options);

/// Runs the graph. Throws GraphError (bad targets/frames), RunError (a node failed) or
/// Interrupted; `report`, if given, is filled in whatever happens.
RunReport run(const GraphIR& graph, const RunOptions& options, RunReport* report_on_failure = nullptr);

}  // namespace spillway
