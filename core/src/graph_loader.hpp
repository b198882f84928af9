// The graph loader, private to the core library. Loading a graph file goes in stages, each
// reporting every problem it finds before the next begins:
//   parse   (graph_yaml.cpp, graph_parse.cpp): YAML text -> nodes with their parameters,
//           located in the file; the scalar resolver; the syntax-error heuristics
//   wire    (graph_wire.cpp): inputs connected to outputs of the right type; no cycles
//   resolve (graph_resolve.cpp): missing parameters, frame modes, paths, the nodes' own
//           checks, the outputs
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "spillway/graph.hpp"

namespace spillway::detail {

inline bool is_digit(char c) { return c >= '0' && c <= '9'; }

enum class ScalarKind { Bool, Int, Float, Text, Null };

struct ScalarInfo {
  ScalarKind kind;
  bool b = false;
  std::int64_t i = 0;
  double d = 0;
  std::string text;
  bool int_overflow = false;  ///< an integer literal outside the 64-bit range
  bool out_of_range = false;  ///< a number a double cannot hold: `d` became infinite or 0
};

/// YAML 1.2 core-schema resolution of a plain scalar; quoted scalars are always text.
ScalarInfo classify(const YAML::Node& node);
/// A value as a message shows it: 'text' (shortened if long), "a list", "a mapping" or "nothing".
std::string describe(const YAML::Node& v);
/// " (in quotes, so it is text: ...)" for a quoted scalar that would read as a number or bool unquoted.
std::string quoted_note(const YAML::Node& v);
/// "a, b, c".
std::string quoted_list(const std::vector<std::string>& names);
/// "did you mean 'x'?", else the candidates of that `kind` ("nodes", "parameters", ...).
std::string suggestion(const std::string& word, const std::vector<std::string>& candidates, const char* kind);
bool valid_node_name(const std::string& name);
/// The length (1 to 4) of the UTF-8 character at `pos`, or 0 where the bytes are none: strict, so no
/// overlong form, surrogate half, code point above U+10FFFF or cut-off sequence.
std::size_t utf8_length(std::string_view s, std::size_t pos);
/// `text` as a terminal can show it: control characters other than newline and tab, and bytes that
/// are no UTF-8, escaped (\0, \r, \xff); every message about a graph goes through it.
std::string escape_for_terminal(std::string_view text);
/// yaml-cpp's limit on lists and mappings inside one another (DepthGuard<500> in its parser).
inline constexpr std::size_t kYamlDepthLimit = 500;

class Loader {
 public:
  Loader(std::filesystem::path file, const Registry& registry);
  GraphIR load(const std::string& text, const std::vector<Override>& overrides);

 private:
  struct RawInput {
    std::string node, port, source_text;
    SourceLoc loc;
  };

  // Parse: locations and messages (graph_yaml.cpp).
  SourceLoc mark_loc(const YAML::Mark& m) const;
  SourceLoc loc_of(const YAML::Node& n) const { return mark_loc(n.Mark()); }
  void yaml_syntax_error(const std::string& text, const YAML::Exception& e);
  void deep_nesting_error(const std::string& text, const YAML::Exception& e);
  bool check_text(const std::string& text);
  YAML::Node parse_yaml(const std::string& text);
  void check_one_document(const std::string& text);
  void check_quotes_closed(const std::string& text, const YAML::Node& root);
  SourceLoc loc_near(const YAML::Node& n, const SourceLoc& fallback) const;
  void error(SourceLoc loc, std::string message, std::string hint = {});
  std::vector<std::pair<YAML::Node, YAML::Node>> entries(const YAML::Node& map, const std::string& what,
                                                         const std::string& owner = {});
  // Parse: the sections (graph_parse.cpp).
  void read_top_level(const YAML::Node& root, GraphIR& g);
  void read_schema_version(const YAML::Node& version, bool has_version, const SourceLoc& version_key_loc,
                           const SourceLoc& file_start, GraphIR& g);
  void read_graph_cache(const YAML::Node& key, const YAML::Node& value);
  void read_node(const YAML::Node& key, const YAML::Node& value, GraphIR& g);
  void read_node_frames(NodeIR& n, const YAML::Node& key, const YAML::Node& v);
  std::vector<std::string> param_names(const NodeSpec& spec) const;
  static std::string param_hint(const ParamSpec& spec);
  std::optional<ParamValue> convert(const NodeIR& n, const ParamSpec& spec, const YAML::Node& v, SourceLoc loc);
  void read_params(NodeIR& n, const YAML::Node& params);
  void read_inputs_raw(NodeIR& n, const YAML::Node& inputs);
  void apply_overrides(GraphIR& g, const std::vector<Override>& overrides);
  // Wire (graph_wire.cpp).
  void wire(GraphIR& g);
  void wire_input(GraphIR& g, const RawInput& raw, const std::vector<std::string>& names);
  void check_cycles(const GraphIR& g);
  void report_cycle(const GraphIR& g, const std::vector<std::size_t>& path, const InputEdge& e);
  // Resolve (graph_resolve.cpp).
  void report_missing_params(const GraphIR& g);
  void resolve(GraphIR& g);
  void resolve_frame_modes(GraphIR& g);
  void resolve_paths(GraphIR& g);
  void check_named_files(const GraphIR& g, const NodeIR& n, const std::string& name, const std::string& written);
  void check_output_paths(const GraphIR& g);
  void run_node_checks(const GraphIR& g);
  void read_outputs(GraphIR& g);
  void add_output(GraphIR& g, const std::string& text, const SourceLoc& loc);

  /// The file being read: its name for messages, and its text, to look at what a mark points to.
  struct Source {
    std::filesystem::path file;
    std::string display;
    std::string text;
  };
  /// Cache choices that need the whole file: the graph's per-frame policy, and the nodes that
  /// set their own (which it does not override).
  struct CacheChoices {
    std::optional<CachePolicy> per_frame;
    std::set<std::string> explicit_nodes;
  };
  /// What parsing leaves for wiring and resolving, with where it was written (for their messages).
  struct Pending {
    std::vector<std::pair<std::string, std::string>> missing_params;  ///< (node, param): no value, no default
    std::vector<RawInput> inputs;
    std::map<std::string, SourceLoc> input_key_locs;    ///< "node.port" -> where its key is
    std::map<std::string, SourceLoc> param_value_locs;  ///< "node.param" -> where its value is written
    std::map<std::string, SourceLoc> frames_locs;       ///< where each node's `frames:` key is
    std::set<std::string> input_errors;  ///< nodes whose inputs were reported: not also told they are missing
    YAML::Node outputs;
    bool has_outputs = false;
  };

  Source src_;
  const Registry& registry_;
  std::vector<Diagnostic> diags_;
  CacheChoices cache_;
  Pending pending_;
  std::size_t spelled_node_hints_ = 0;  ///< unknown-node errors given a did-you-mean so far
};

}  // namespace spillway::detail
