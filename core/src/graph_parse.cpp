// Reading a graph's sections into the IR: the top level, each node with its parameters and
// (still unwired) inputs, and the --set overrides.
#include <yaml-cpp/yaml.h>

#include <algorithm>

#include "graph_loader.hpp"
#include "spillway/registry.hpp"

namespace spillway::detail {

void Loader::read_top_level(const YAML::Node& root, GraphIR& g) {
  static const std::vector<std::string> known = {"spillway", "description", "nodes", "outputs", "frames", "cache"};
  // A default-constructed YAML::Node is a defined null, not "absent": presence is tracked apart.
  YAML::Node version, nodes, outputs;
  bool has_version = false, has_nodes = false, has_outputs = false;
  SourceLoc version_key_loc, nodes_key_loc;
  const SourceLoc file_start = loc_near(root, SourceLoc{src_.display, 1, 1});  // the first key
  for (const auto& [key, value] : entries(root, "top-level key")) {
    const std::string k = key.Scalar();
    if (k == "spillway") {
      version = value;
      has_version = true;
      version_key_loc = loc_of(key);
    } else if (k == "description") {
      if (!value.IsScalar() && !value.IsNull())
        error(loc_of(value), "'description' must be text, not a list or mapping",
              "write it on one line, or as a block after 'description: |'");
      else g.description = value.Scalar();
    } else if (k == "nodes") {
      nodes = value;
      has_nodes = true;
      nodes_key_loc = loc_of(key);
    } else if (k == "outputs") {
      outputs = value;
      has_outputs = true;
    } else if (k == "cache") {
      read_graph_cache(key, value);
    } else if (k == "frames") {
      std::string err;
      if (!value.IsScalar()) {
        error(loc_near(value, loc_of(key)), "'frames' must be a range like 0:99, got " + describe(value),
              "write 'frames: FIRST:LAST' (inclusive) or 'frames: FRAME'");
      } else if (auto r = FrameRange::parse(value.Scalar(), &err)) {
        g.frames = r;
      } else {
        error(loc_of(value), err, "write FIRST:LAST with FIRST <= LAST, both >= 0");
      }
    } else {
      error(loc_of(key), "unknown top-level key '" + k + "'", suggestion(k, known, "keys"));
    }
  }
  read_schema_version(version, has_version, version_key_loc, file_start, g);
  if (!has_nodes) {
    error(file_start, "missing 'nodes' section", "add 'nodes:' with at least one node");
    return;
  }
  if (nodes.IsNull() || (nodes.IsMap() && nodes.size() == 0)) {
    error(loc_near(nodes, nodes_key_loc), "'nodes' is empty: a graph needs at least one node",
          "add an indented entry 'name: {type: NodeType}' under 'nodes:'; 'spillway nodes' lists the types");
    return;
  }
  if (!nodes.IsMap()) {
    error(loc_of(nodes), "'nodes' must be a mapping of node names to nodes, got " + describe(nodes),
          "write each node as 'name:' followed by an indented 'type:' (no '- ' list dashes)");
    return;
  }
  for (const auto& [key, value] : entries(nodes, "node")) read_node(key, value, g);
  pending_.outputs = outputs;
  pending_.has_outputs = has_outputs;
}

// `spillway: 1`: present, an integer, and the version this program reads.
void Loader::read_schema_version(const YAML::Node& version, bool has_version, const SourceLoc& version_key_loc,
                                 const SourceLoc& file_start, GraphIR& g) {
  if (!has_version) {
    error(file_start, "missing schema version", "add 'spillway: " + std::to_string(kGraphSchemaVersion) +
                                                    "' as the first line");
  } else {
    ScalarInfo s = version.IsScalar() ? classify(version) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
    if (s.kind != ScalarKind::Int) {
      error(loc_near(version, version_key_loc),
            "schema version must be an integer, got " + describe(version) + quoted_note(version),
            "write 'spillway: " + std::to_string(kGraphSchemaVersion) + "'");
    } else if (s.i != kGraphSchemaVersion) {
      error(loc_of(version), "unknown schema version " + std::to_string(s.i) + "; this spillway reads version " +
                                 std::to_string(kGraphSchemaVersion),
            "write 'spillway: " + std::to_string(kGraphSchemaVersion) + "', or upgrade spillway");
    } else {
      g.schema = static_cast<int>(s.i);
    }
  }
}

// Graph-level cache policy: `cache: {per_frame: memory}` keeps every per-frame stage out of
// the disk cache (a node's own `cache:` still wins).
void Loader::read_graph_cache(const YAML::Node& key, const YAML::Node& value) {
  const std::string hint =
      "write 'cache: {per_frame: memory}', or 'disk' to put every per-frame stage in the disk cache";
  if (!value.IsMap()) {
    error(loc_near(value, loc_of(key)), "'cache' must be a mapping, got " + describe(value), hint);
    return;
  }
  for (const auto& [k, v] : entries(value, "key", "in 'cache'")) {
    if (k.Scalar() != "per_frame") {
      error(loc_of(k), "unknown key '" + k.Scalar() + "' in 'cache'", suggestion(k.Scalar(), {"per_frame"}, "keys"));
      continue;
    }
    if (v.IsScalar() && v.Scalar() == "disk") cache_.per_frame = CachePolicy::Disk;
    else if (v.IsScalar() && v.Scalar() == "memory") cache_.per_frame = CachePolicy::Memory;
    else error(loc_near(v, loc_of(k)), "'per_frame' must be 'disk' or 'memory', got " + describe(v), hint);
  }
}

void Loader::read_node(const YAML::Node& key, const YAML::Node& value, GraphIR& g) {
  static const std::vector<std::string> known = {"type", "params", "inputs", "cache", "frames", "doc"};
  NodeIR n;
  n.name = key.Scalar();
  n.loc = loc_of(key);
  if (!valid_node_name(n.name)) {
    error(n.loc, "invalid node name '" + n.name + "'",
          "use letters, digits, '_' and '-', starting with a letter or '_' ('.' separates node and port)");
  }
  if (!value.IsMap()) {
    error(loc_near(value, n.loc), "node '" + n.name + "' must be a mapping with at least a 'type', got " + describe(value),
          "write 'type: NodeType' indented under '" + n.name + ":'");
    return;
  }
  YAML::Node params, inputs;
  SourceLoc type_loc = n.loc;
  bool type_reported = false;
  for (const auto& [k, v] : entries(value, "key", "in node '" + n.name + "'")) {
    const std::string field = k.Scalar();
    if (field == "type") {
      if (!v.IsScalar() || v.IsNull()) {
        error(loc_near(v, loc_of(k)), "'type' of node '" + n.name + "' must be a node type name, got " + describe(v),
              "write e.g. 'type: Writer'; 'spillway nodes' lists the types");
        type_reported = true;
      } else {
        n.type = v.Scalar();
        type_loc = loc_of(v);
      }
    } else if (field == "params") {
      params = v;
    } else if (field == "inputs") {
      inputs = v;
    } else if (field == "cache") {
      if (v.IsScalar() && v.Scalar() == "disk") cache_.explicit_nodes.insert(n.name), n.cache = CachePolicy::Disk;
      else if (v.IsScalar() && v.Scalar() == "memory") cache_.explicit_nodes.insert(n.name), n.cache = CachePolicy::Memory;
      else error(loc_near(v, loc_of(k)), "'cache' of node '" + n.name + "' must be 'disk' or 'memory', got " + describe(v),
                 "write 'cache: disk' (the default) or 'cache: memory' to keep a cheap stage out of the disk cache");
    } else if (field == "frames") {
      read_node_frames(n, k, v);
    } else if (field == "doc") {
      // free text for humans
    } else {
      error(loc_of(k), "unknown key '" + field + "' in node '" + n.name + "'", suggestion(field, known, "keys"));
    }
  }
  if (n.type.empty()) {
    if (type_reported) return;
    error(n.loc, "node '" + n.name + "' has no 'type'", "add 'type: NodeType'; 'spillway nodes' lists them");
    return;
  }
  const RegisteredNode* reg = registry_.find(n.type);
  if (!reg) {
    error(type_loc, "unknown node type '" + n.type + "' for node '" + n.name + "'",
          suggestion(n.type, registry_.names(), "node types") + " (a plugin's types need --plugin or SPILLWAY_PLUGIN_PATH)");
    return;
  }
  n.spec = &reg->spec;
  if (!reg->spec.disk_cache && !cache_.explicit_nodes.count(n.name)) n.cache = CachePolicy::Memory;
  read_params(n, params);
  read_inputs_raw(n, inputs);
  g.nodes.push_back(std::move(n));
  g.index.emplace(g.nodes.back().name, g.nodes.size() - 1);
}

// A node's `frames:` key: one span ("0:299:50", "150") or a list of them.
void Loader::read_node_frames(NodeIR& n, const YAML::Node& key, const YAML::Node& v) {
  const std::string hint =
      "write e.g. 'frames: 0:299:50' (FIRST:LAST:STEP, inclusive), 'frames: 150' or 'frames: [0, 150, 299]'";
  FrameSelection sel;
  auto one = [&](const YAML::Node& item) {
    std::string err;
    if (!item.IsScalar() || item.IsNull()) {
      error(loc_near(item, loc_of(key)), "'frames' of node '" + n.name + "' must be frames, got " + describe(item), hint);
    } else if (auto s = FrameSelection::parse_span(item.Scalar(), &err)) {
      sel.spans.push_back(*s);
    } else {
      error(loc_of(item), err + " (node '" + n.name + "')", hint);
    }
  };
  if (v.IsSequence()) {
    if (v.size() == 0) error(loc_near(v, loc_of(key)), "'frames' of node '" + n.name + "' is an empty list", hint);
    for (const auto& item : v) one(item);
  } else {
    one(v);
  }
  n.frame_selection = sel;
  pending_.frames_locs[n.name] = loc_of(key);
}

std::vector<std::string> Loader::param_names(const NodeSpec& spec) const {
  std::vector<std::string> names;
  for (const auto& p : spec.params) names.push_back(p.name);
  return names;
}

// What to write instead, e.g. "give a float in [-1000, 1000], in m".
std::string Loader::param_hint(const ParamSpec& spec) {
  if (spec.type == ParamType::Enum) return "choose one of: " + quoted_list(enum_choices(spec));
  if (spec.type == ParamType::Bool) return "give true or false";
  const std::string type = to_string(spec.type);
  std::string hint = std::string("give ") + (type[0] == 'i' || type[0] == 'e' || type[0] == 'o' ? "an " : "a ") + type;
  if ((spec.type == ParamType::FloatList || spec.type == ParamType::IntList) && spec.size)
    hint += " of " + std::to_string(spec.size) + " elements";
  if (spec.min && spec.max) hint += " in [" + format_param(*spec.min) + ", " + format_param(*spec.max) + "]";
  else if (spec.min) hint += " >= " + format_param(*spec.min);
  else if (spec.max) hint += " <= " + format_param(*spec.max);
  if (!spec.units.empty() && spec.units != "1") hint += ", in " + spec.units;  // "1": dimensionless
  if (!spec.doc.empty()) hint += " (" + spec.doc + ")";
  return hint;
}

// Converts a YAML value to a parameter value of the spec's type; nullopt after reporting.
std::optional<ParamValue> Loader::convert(const NodeIR& n, const ParamSpec& spec, const YAML::Node& v, SourceLoc loc) {
  const std::string what = "parameter '" + spec.name + "' of node '" + n.name + "' (" + n.type + ")";
  auto fail_at = [&](const SourceLoc& at, const std::string& msg) {
    error(at, what + ": " + msg, param_hint(spec));
    return std::nullopt;
  };
  auto fail = [&](const std::string& msg) { return fail_at(loc, msg); };
  auto scalar = [](const YAML::Node& node) {
    return node.IsScalar() ? classify(node) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
  };
  ParamValue value;
  switch (spec.type) {
    case ParamType::Bool: {
      ScalarInfo s = scalar(v);
      if (s.kind != ScalarKind::Bool) return fail("expected true or false, got " + describe(v) + quoted_note(v));
      value = s.b;
      break;
    }
    case ParamType::Int: {
      ScalarInfo s = scalar(v);
      if (s.int_overflow) return fail("integer " + describe(v) + " is too large");
      if (s.kind != ScalarKind::Int) return fail("expected an integer, got " + describe(v) + quoted_note(v));
      value = s.i;
      break;
    }
    case ParamType::Float: {
      ScalarInfo s = scalar(v);
      if (s.out_of_range) return fail("number " + describe(v) + " is outside the range of a double");
      if (s.kind == ScalarKind::Int) value = static_cast<double>(s.i);
      else if (s.kind == ScalarKind::Float) value = s.d;
      else return fail("expected a number, got " + describe(v) + quoted_note(v));
      break;
    }
    case ParamType::String:
    case ParamType::Enum:
    case ParamType::InputFile:
    case ParamType::OutputPath: {
      if (!v.IsScalar() || v.IsNull()) return fail("expected text, got " + describe(v));
      value = v.Scalar();
      break;
    }
    case ParamType::FloatList:
    case ParamType::IntList: {
      if (!v.IsSequence()) return fail("expected a list like [1, 2, 3], got " + describe(v));
      std::vector<double> ds;
      std::vector<std::int64_t> is;
      for (std::size_t i = 0; i < v.size(); ++i) {
        const YAML::Node element = v[i];
        ScalarInfo s = scalar(element);
        // An override's value was parsed from the command line: its marks are not in the file.
        const SourceLoc at = loc.line > 0 ? loc_near(element, loc) : loc;
        const std::string which = "element " + std::to_string(i) + " (" + describe(element) + ")";
        if (spec.type == ParamType::IntList) {
          if (s.int_overflow) return fail_at(at, which + " is too large");
          if (s.kind != ScalarKind::Int) return fail_at(at, which + " is not an integer");
          is.push_back(s.i);
        } else {
          if (s.out_of_range) return fail_at(at, which + " is outside the range of a double");
          if (s.kind == ScalarKind::Int) ds.push_back(static_cast<double>(s.i));
          else if (s.kind == ScalarKind::Float) ds.push_back(s.d);
          else return fail_at(at, which + " is not a number");
        }
      }
      if (spec.type == ParamType::IntList) value = std::move(is);
      else value = std::move(ds);
      break;
    }
  }
  if (auto e = check_param(spec, value)) return fail(*e);
  return value;
}

void Loader::read_params(NodeIR& n, const YAML::Node& params) {
  std::map<std::string, ParamEntry> given;
  if (params) {
    if (!params.IsMap()) {
      if (!params.IsNull())
        error(loc_of(params), "'params' of node '" + n.name + "' must be a mapping of name: value, got " + describe(params),
              "write e.g. 'params: {" + (n.spec->params.empty() ? std::string("name") : n.spec->params[0].name) +
                  ": VALUE}'" + (n.spec->params.empty() ? "; this node type has no parameters" : ""));
    } else {
      for (const auto& [k, v] : entries(params, "parameter", "of node '" + n.name + "'")) {
        const std::string name = k.Scalar();
        const ParamSpec* spec = n.spec->find_param(name);
        if (!spec) {
          error(loc_of(k), "unknown parameter '" + name + "' of node '" + n.name + "' (" + n.type + ")",
                suggestion(name, param_names(*n.spec), "parameters"));
          continue;
        }
        const SourceLoc value_loc = loc_near(v, loc_of(k));
        pending_.param_value_locs[n.name + "." + name] = value_loc;
        if (auto value = convert(n, *spec, v, value_loc)) given[name] = ParamEntry{*value, loc_of(k)};
      }
    }
  }
  for (const auto& spec : n.spec->params) {
    auto it = given.find(spec.name);
    if (it != given.end()) {
      n.params[spec.name] = it->second;
    } else if (spec.default_value) {
      n.params[spec.name] = ParamEntry{*spec.default_value, n.loc, true};
    } else {
      pending_.missing_params.push_back({n.name, spec.name});
    }
  }
}

void Loader::read_inputs_raw(NodeIR& n, const YAML::Node& inputs) {
  if (!inputs) return;
  if (!inputs.IsMap()) {
    if (!inputs.IsNull()) {
      error(loc_of(inputs), "'inputs' of node '" + n.name + "' must be a mapping of port: node.port, got " + describe(inputs),
            "write e.g. 'inputs: {" + (n.spec->inputs.empty() ? std::string("port") : n.spec->inputs[0].name) +
                ": node.port}'" + (n.spec->inputs.empty() ? "; this node type has no inputs" : ""));
      pending_.input_errors.insert(n.name);
    }
    return;
  }
  for (const auto& [k, v] : entries(inputs, "input", "of node '" + n.name + "'")) {
    if (!v.IsScalar() || v.IsNull()) {
      error(loc_near(v, loc_of(k)), "input '" + k.Scalar() + "' of node '" + n.name + "' must be 'node.port', got " + describe(v),
            "connect one output per input port, e.g. '" + k.Scalar() + ": source.out'");
      pending_.input_errors.insert(n.name);
      continue;
    }
    pending_.inputs.push_back(RawInput{n.name, k.Scalar(), v.Scalar(), loc_of(v)});
    pending_.input_key_locs[n.name + "." + k.Scalar()] = loc_of(k);
  }
}

void Loader::apply_overrides(GraphIR& g, const std::vector<Override>& overrides) {
  for (const auto& o : overrides) {
    SourceLoc loc{"--set " + o.text, 0, 0};
    auto eq = o.text.find('=');
    auto dot = o.text.find('.');
    if (eq == std::string::npos || dot == std::string::npos || dot > eq) {
      error(loc, "an override must look like node.param=value", "e.g. --set sim.particle_radius=0.02");
      continue;
    }
    std::string node = o.text.substr(0, dot), param = o.text.substr(dot + 1, eq - dot - 1);
    std::string value_text = o.text.substr(eq + 1);
    auto idx = g.find(node);
    if (!idx) {
      std::vector<std::string> names;
      for (const auto& n : g.nodes) names.push_back(n.name);
      error(loc, "override names unknown node '" + node + "'", suggestion(node, names, "nodes"));
      continue;
    }
    NodeIR& n = g.nodes[*idx];
    const ParamSpec* spec = n.spec->find_param(param);
    if (!spec) {
      error(loc, "override names unknown parameter '" + param + "' of node '" + node + "' (" + n.type + ")",
            suggestion(param, param_names(*n.spec), "parameters"));
      continue;
    }
    YAML::Node v;
    try {
      v = YAML::Load(value_text);
    } catch (const YAML::Exception& e) {
      error(loc, "override value '" + value_text + "' is not valid YAML: " + e.msg,
            "VALUE is YAML: 0.5, true, [0, 1, 0], or \"text\" in quotes (quote the whole --set for the shell)");
      continue;
    }
    if (auto value = convert(n, *spec, v, loc)) {
      n.params[param] = ParamEntry{*value, loc, false, true};
      pending_.missing_params.erase(std::remove_if(pending_.missing_params.begin(), pending_.missing_params.end(),
                                           [&](const auto& m) { return m.first == node && m.second == param; }),
                            pending_.missing_params.end());
    }
  }
}

}  // namespace spillway::detail
