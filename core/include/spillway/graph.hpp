// Graph files: YAML in, a validated IR out. Every item of the IR keeps the
// file:line:col it came from, so any later error can point at the source.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "spillway/node.hpp"
#include "spillway/param.hpp"

namespace spillway {

class Registry;

inline constexpr int kGraphSchemaVersion = 1;

struct SourceLoc {
  std::string file;  ///< graph file, or "--set" for command-line overrides
  int line = 0;      ///< 1-based; 0 if unknown
  int col = 0;       ///< 1-based; 0 if unknown
  std::string str() const;  ///< "file:line:col"
};

struct Diagnostic {
  SourceLoc loc;
  std::string message;
  std::string hint;  ///< what to change; may be empty
  std::string str() const;  ///< "file:line:col: error: message\n  hint: ..."
};

/// Raised when a graph does not load or validate; holds every problem found, not just the first.
class GraphError : public std::runtime_error {
 public:
  explicit GraphError(std::vector<Diagnostic> diags);
  std::vector<Diagnostic> diagnostics;
};

/// An inclusive range of frames, "0:999" or "12".
struct FrameRange {
  std::int64_t first = 0;
  std::int64_t last = 0;
  std::int64_t count() const { return last - first + 1; }
  /// Parses "A:B" or "N"; nullopt and `error` set if malformed.
  static std::optional<FrameRange> parse(const std::string& text, std::string* error);
  std::string str() const;
};

/// The frames a per-frame node is restricted to: a node's `frames:` key, e.g. `0:299:50`,
/// `150` or `[0, 150, 299]`. A union of inclusive stepped spans; the node is computed for the
/// frames of the run's range that it contains (and so are nodes fed by it).
struct FrameSelection {
  struct Span {
    std::int64_t first = 0, last = 0, step = 1;
  };
  std::vector<Span> spans;
  bool contains(std::int64_t frame) const;
  /// Parses one span, "A:B:S", "A:B" or "N"; nullopt and `error` set if malformed.
  static std::optional<Span> parse_span(const std::string& text, std::string* error);
  std::string str() const;  ///< e.g. "0:299:50" or "[0, 150, 299]"
};

struct ParamEntry {
  ParamValue value;
  SourceLoc loc;          ///< where it was set; the node's location if defaulted
  bool defaulted = false;
  bool overridden = false;  ///< set by --set
};

struct InputEdge {
  std::string port;      ///< input port of this node
  std::size_t source;    ///< index of the source node in GraphIR::nodes
  std::string source_port;
  SourceLoc loc;
};

enum class CachePolicy { Disk, Memory };

struct NodeIR {
  std::string name;
  std::string type;
  SourceLoc loc;             ///< the node's key in `nodes:`
  const NodeSpec* spec = nullptr;
  std::map<std::string, ParamEntry> params;  ///< every parameter of the spec, defaults applied
  std::vector<InputEdge> inputs;
  CachePolicy cache = CachePolicy::Disk;
  bool per_frame = false;    ///< resolved (FrameMode::Inherit looks at the inputs)
  /// The node's own `frames:` key, if any (per-frame nodes only).
  std::optional<FrameSelection> frame_selection;
  /// Resolved: its own selection and those of every per-frame node upstream; the node is
  /// computed for a frame exactly when all of them contain it (none: every frame).
  std::vector<FrameSelection> frame_filters;
  bool computes_frame(std::int64_t frame) const;

  const InputEdge* find_input(const std::string& port) const;
  Params resolved_params() const;
};

struct Target {
  std::size_t node;
  std::string port;  ///< empty: the whole node
  SourceLoc loc;
};

struct GraphIR {
  std::filesystem::path file;      ///< absolute path of the graph file
  std::filesystem::path base_dir;  ///< its folder: relative paths resolve here
  int schema = kGraphSchemaVersion;
  std::string description;
  std::vector<NodeIR> nodes;       ///< in file order
  std::vector<Target> outputs;
  std::optional<FrameRange> frames;

  std::unordered_map<std::string, std::size_t> index;  ///< name -> position, filled by the loader

  /// The node of that name; uses `index`, and a scan when the index is out of date.
  std::optional<std::size_t> find(const std::string& name) const;
  /// Indices in an order where every node follows its inputs (file order breaks ties).
  std::vector<std::size_t> topological_order() const;
};

/// A `--set node.param=value` override; `value` is parsed as YAML.
struct Override {
  std::string text;  ///< as typed, "node.param=value"
};

/// Loads and validates a graph file. Throws GraphError listing every problem.
GraphIR load_graph(const std::filesystem::path& file, const Registry& registry,
                   const std::vector<Override>& overrides = {});
/// Same from text in memory; `file` is used in messages and for relative paths.
GraphIR parse_graph(const std::string& text, const std::filesystem::path& file, const Registry& registry,
                    const std::vector<Override>& overrides = {});

/// Parses a target given as "node" or "node.port" against a loaded graph.
Target parse_target(const GraphIR& graph, const std::string& text, const SourceLoc& loc);

/// The closest candidate by edit distance, if close enough to be a plausible typo.
std::optional<std::string> did_you_mean(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace spillway
