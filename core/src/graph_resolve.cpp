// Resolving a wired graph: parameters without a value, frame modes and selections, paths,
// the nodes' own checks, and the outputs.
#include <yaml-cpp/yaml.h>

#include <filesystem>

#include "graph_loader.hpp"

#include <map>

namespace spillway::detail {

namespace {

/// Why `p` is no input file a node can read ("not found", "is a folder", ...), or "" if it is one.
/// A FIFO must be refused here: a node opening it would block until someone writes to it.
std::string not_an_input_file(const std::filesystem::path& p) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(p, ec);
  if (fs::is_regular_file(st)) return "";
  if (st.type() == fs::file_type::not_found || (ec && ec == std::errc::no_such_file_or_directory)) {
    // The OS's reason where it says more than "No such file": a file named as a folder on the path.
    return ec && ec != std::errc::no_such_file_or_directory ? "not found: " + ec.message() : "not found";
  }
  if (ec) return "cannot be looked at: " + ec.message();
  if (fs::is_directory(st)) return "is a folder, not a file";
  if (fs::is_fifo(st)) return "is a named pipe (FIFO), not a regular file";
  if (fs::is_socket(st)) return "is a socket, not a regular file";
  if (fs::is_block_file(st) || fs::is_character_file(st)) return "is a device, not a regular file";
  return "is not a regular file";
}

}  // namespace

void Loader::report_missing_params(const GraphIR& g) {
  for (const auto& [node, param] : pending_.missing_params) {
    const NodeIR& n = g.nodes[*g.find(node)];
    const ParamSpec* spec = n.spec->find_param(param);
    error(n.loc, "node '" + node + "' (" + n.type + ") needs parameter '" + param + "'",
          "add '" + param + ": VALUE' under its 'params:' (" + std::string(to_string(spec->type)) +
              (spec->units.empty() || spec->units == "1" ? "" : ", in " + spec->units) +
              (spec->doc.empty() ? "" : ": " + spec->doc) + ")");
  }
}

void Loader::resolve(GraphIR& g) {
  resolve_frame_modes(g);
  resolve_paths(g);
  check_output_paths(g);
  run_node_checks(g);
  read_outputs(g);
}

// In topological order so that Inherit sees its inputs resolved.
void Loader::resolve_frame_modes(GraphIR& g) {
  std::vector<bool> gathered(g.nodes.size(), false);  // a Gather node or downstream of one
  for (std::size_t i : g.topological_order()) {
    NodeIR& n = g.nodes[i];
    bool any_per_frame = false;
    for (const auto& e : n.inputs) any_per_frame |= g.nodes[e.source].per_frame;
    for (const auto& e : n.inputs) gathered[i] = gathered[i] || gathered[e.source];
    switch (n.spec->frames) {
      case FrameMode::Static:
        n.per_frame = false;
        for (const auto& e : n.inputs)
          if (g.nodes[e.source].per_frame)
            error(e.loc, "node '" + n.name + "' (" + n.type + ") is computed once, but its input '" + e.port +
                             "' comes from per-frame node '" + g.nodes[e.source].name + "'",
                  "a node computed once cannot consume per-frame values: feed it from a static node");
        break;
      case FrameMode::PerFrame: n.per_frame = true; break;
      case FrameMode::Inherit: n.per_frame = any_per_frame; break;
      case FrameMode::Gather:
        n.per_frame = false;
        gathered[i] = true;
        if (!any_per_frame)
          error(n.loc, "node '" + n.name + "' (" + n.type + ") gathers a per-frame input over the frame range, "
                       "but none of its inputs comes from a per-frame node",
                "connect an output of a per-frame node (e.g. a Preview of each frame) to one of its inputs");
        break;
    }
    if (n.per_frame)
      for (const auto& e : n.inputs)
        if (gathered[e.source])
          error(e.loc, "node '" + n.name + "' (" + n.type + ") is computed per frame, but its input '" + e.port +
                           "' comes from '" + g.nodes[e.source].name + "', which is made once from the whole frame range",
                "a result over the whole range cannot feed a per-frame node: feed '" + n.name +
                    "' from elsewhere, or write the result with a node computed once");
    if (n.per_frame && cache_.per_frame && !cache_.explicit_nodes.count(n.name)) n.cache = *cache_.per_frame;
    // Frame selections: its own and those of its per-frame sources (a node cannot be
    // computed for a frame its inputs are not).
    n.frame_filters.clear();
    if (n.frame_selection && !n.per_frame)
      error(pending_.frames_locs.at(n.name), "node '" + n.name + "' (" + n.type + ") is computed once, so it cannot select frames",
            "remove 'frames:' from '" + n.name + "'; it applies to per-frame nodes (and those they feed)");
    if (n.per_frame) {
      if (n.frame_selection) n.frame_filters.push_back(*n.frame_selection);
      for (const auto& e : n.inputs)
        if (g.nodes[e.source].per_frame)
          for (const auto& f : g.nodes[e.source].frame_filters) {
            bool have = false;
            for (const auto& mine : n.frame_filters) have |= mine.str() == f.str();
            if (!have) n.frame_filters.push_back(f);
          }
    }
  }
}

// Paths resolve against the graph's folder; input files must exist.
void Loader::resolve_paths(GraphIR& g) {
  for (auto& n : g.nodes) {
    std::map<std::string, std::string> naming_several;  // name -> as written; checked once all paths are resolved
    for (auto& [name, entry] : n.params) {
      const ParamSpec* spec = n.spec->find_param(name);
      if (spec->type != ParamType::InputFile && spec->type != ParamType::OutputPath) continue;
      const std::string written = std::get<std::string>(entry.value);
      // An optional input file's "" default: no file (a written "" failed its check above).
      if (written.empty() && spec->type == ParamType::InputFile) continue;
      if (written.find('\0') != std::string::npos) {
        // The system would read the name only up to the NUL: another file than the one written.
        auto at = pending_.param_value_locs.find(n.name + "." + name);
        error(entry.overridden || at == pending_.param_value_locs.end() ? entry.loc : at->second,
              "parameter '" + name + "' of node '" + n.name + "' (" + n.type + "): the path '" + written +
                  "' holds a NUL character, which no file name can hold",
              "remove the \\0 from the path");
        continue;
      }
      std::filesystem::path p = written;
      if (p.is_relative()) p = g.base_dir / p;
      p = p.lexically_normal();
      entry.value = p.string();
      if (spec->type == ParamType::InputFile && spec->files_from) {
        naming_several.emplace(name, written);
      } else if (const std::string why = spec->type == ParamType::InputFile ? not_an_input_file(p) : "";
                 !why.empty()) {
        auto at = pending_.param_value_locs.find(n.name + "." + name);
        error(entry.overridden || at == pending_.param_value_locs.end() ? entry.loc : at->second,
              "parameter '" + name + "' of node '" + n.name + "' (" + n.type + "): input file '" + written + "' " +
                  why + (written == p.string() ? "" : " (looked for '" + p.string() + "')"),
              why == "not found" ? "relative paths are relative to the graph file's folder, " + g.base_dir.string()
                                 : "name a file on disk that the node can read; relative paths are relative to the "
                                   "graph file's folder, " + g.base_dir.string());
      }
    }
    for (const auto& [name, written] : naming_several) check_named_files(g, n, name, written);
  }
}

// A parameter that names several files (a frame pattern over a range): each must exist, and the
// first missing one is named with how many before it were found, which says what range is there.
void Loader::check_named_files(const GraphIR& g, const NodeIR& n, const std::string& name,
                               const std::string& written) {
  const ParamEntry& entry = n.params.at(name);
  auto at = pending_.param_value_locs.find(n.name + "." + name);
  const SourceLoc loc = entry.overridden || at == pending_.param_value_locs.end() ? entry.loc : at->second;
  const std::string what = "parameter '" + name + "' of node '" + n.name + "' (" + n.type + ")";
  const std::string& value = std::get<std::string>(entry.value);
  std::vector<std::string> files;
  try {
    files = n.spec->find_param(name)->files_from(value, n.resolved_params());
  } catch (const std::exception& e) {
    error(loc, what + ": " + e.what(), "check the path and the range of files it names");
    return;
  }
  for (std::size_t k = 0; k < files.size(); ++k) {
    const std::string why = not_an_input_file(files[k]);
    if (why.empty()) continue;
    error(loc, what + ": input file '" + files[k] + "' " + why + " (file " + std::to_string(k + 1) + " of the " +
                   std::to_string(files.size()) + " that '" + written + "' names; the " + std::to_string(k) +
                   " before it exist)",
          "shorten the range to the files that exist, or write the missing ones; relative paths are relative to "
          "the graph file's folder, " + g.base_dir.string());
    return;
  }
}

// No two nodes write one file (they would overwrite each other on every run), and none writes
// the graph file itself. Two nodes that both select frames may share a pattern (their frames may
// differ); one without a selection writes every frame.
void Loader::check_output_paths(const GraphIR& g) {
  std::map<std::string, const NodeIR*> writers;
  for (const auto& n : g.nodes)
    for (const auto& [name, entry] : n.params) {
      const ParamSpec* spec = n.spec->find_param(name);
      if (spec->type != ParamType::OutputPath) continue;
      const std::string path = std::get<std::string>(entry.value);
      if (path.empty()) continue;
      auto at = pending_.param_value_locs.find(n.name + "." + name);
      const SourceLoc loc = entry.overridden || at == pending_.param_value_locs.end() ? entry.loc : at->second;
      std::error_code ec;
      if (std::filesystem::equivalent(path, g.file, ec)) {
        error(loc, "parameter '" + name + "' of node '" + n.name + "' (" + n.type + ") names the graph file itself ('" +
                       path + "'): writing it would overwrite the graph",
              "write the output to another file, e.g. under out/");
        continue;
      }
      const auto [it, added] = writers.emplace(path, &n);
      const bool both_select = !it->second->frame_filters.empty() && !n.frame_filters.empty();
      if (!added && !both_select) {
        error(loc, "parameter '" + name + "' of node '" + n.name + "' (" + n.type + "): node '" + it->second->name +
                       "' writes the same file, '" + path + "'; each run would overwrite one with the other",
              "give each node its own path");
      }
    }
}

// The nodes' own checks across parameters and wiring.
void Loader::run_node_checks(const GraphIR& g) {
  for (const auto& n : g.nodes) {
    if (!n.spec->check) continue;
    std::map<std::string, std::string> input_types;
    for (const auto& e : n.inputs) input_types[e.port] = g.nodes[e.source].spec->find_output(e.source_port)->type;
    Params params = n.resolved_params();
    std::vector<ParamProblem> problems;
    try {
      problems = n.spec->check(NodeCheckContext{params, n.per_frame, input_types});
    } catch (const std::exception& e) {
      problems.push_back(ParamProblem{"", std::string("check failed: ") + e.what(),
                                      "this is a bug in the node type's own check: please report it"});
    }
    for (const auto& p : problems) {
      auto it = n.params.find(p.param);
      SourceLoc at = it != n.params.end() && !it->second.defaulted ? it->second.loc : n.loc;
      std::string what = p.param.empty() ? "node '" + n.name + "' (" + n.type + ")"
                                         : "parameter '" + p.param + "' of node '" + n.name + "' (" + n.type + ")";
      error(at, what + ": " + p.message, p.hint);
    }
  }
}

void Loader::read_outputs(GraphIR& g) {
  if (pending_.has_outputs) {
    const std::string hint = "list what to compute: 'outputs: [node, node.port]'";
    if (pending_.outputs.IsScalar()) {
      add_output(g, pending_.outputs.Scalar(), loc_of(pending_.outputs));
    } else if (pending_.outputs.IsSequence()) {
      for (std::size_t i = 0; i < pending_.outputs.size(); ++i) {
        const YAML::Node item = pending_.outputs[i];
        if (!item.IsScalar())
          error(loc_near(item, loc_of(pending_.outputs)), "an output must be 'node' or 'node.port', got " + describe(item), hint);
        else add_output(g, item.Scalar(), loc_of(item));
      }
    } else if (!pending_.outputs.IsNull()) {
      error(loc_of(pending_.outputs), "'outputs' must be a list of 'node' or 'node.port', got " + describe(pending_.outputs), hint);
    }
  }
}

void Loader::add_output(GraphIR& g, const std::string& text, const SourceLoc& loc) {
  try {
    g.outputs.push_back(parse_target(g, text, loc));
  } catch (const GraphError& e) {
    for (const auto& d : e.diagnostics) diags_.push_back(d);
  }
}

}  // namespace spillway::detail
