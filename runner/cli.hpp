// The `spillway` program: shared option parsing for its subcommands.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/executor.hpp"
#include "spillway/graph.hpp"

namespace spillway::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

/// Bad command-line usage: printed with the subcommand's usage line, exit 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Options common to the subcommands that take a graph.
struct GraphOptions {
  std::string graph;
  std::vector<Override> overrides;
  std::vector<std::string> targets;
  std::optional<FrameRange> frames;
  std::string cache_dir;
  CacheMode cache_mode = CacheMode::Auto;
  int threads = 0;
  std::uint64_t memory_budget = 2ull << 30;
  std::string report_path;
  bool quiet = false;
};

/// Walks argv; each subcommand asks for the options it knows, the rest is an error.
class Args {
 public:
  Args(std::vector<std::string> args) : args_(std::move(args)) {}
  bool empty() const { return pos_ >= args_.size(); }
  const std::string& peek() const { return args_[pos_]; }
  std::string next() { return args_[pos_++]; }
  /// The value of an option given as "--name value" or "--name=value".
  std::string value_of(const std::string& option);
  bool is_option() const { return !empty() && peek().size() > 1 && peek()[0] == '-'; }
  std::string inline_value;  // value after '=' of the option just read, if any

 private:
  std::vector<std::string> args_;
  std::size_t pos_ = 0;
};

/// Tries to consume one graph option at `args`; returns false if the option is not one.
bool parse_graph_option(Args& args, const std::string& option, GraphOptions& out);
RunOptions to_run_options(const GraphOptions& g, const GraphIR& graph, ProgressSink* progress);
GraphIR load(const GraphOptions& g);
/// Writes a file atomically (temporary name, then rename).
void write_file_atomic(const std::string& path, const std::string& content);
/// Prints an exception as the user should see it and returns the exit code for it.
int report_error(const std::exception& e);

int cmd_run(Args& args, bool plan_only);
int cmd_validate(Args& args);
int cmd_nodes(Args& args);
int cmd_formats(Args& args);
int cmd_dot(Args& args);
int cmd_cache(Args& args);
int cmd_sweep(Args& args);

extern const char* const kGraphOptionsHelp;

}  // namespace spillway::cli
