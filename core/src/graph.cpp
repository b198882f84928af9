#include "spillway/graph.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <regex>
#include <set>
#include <sstream>

#include "spillway/registry.hpp"

namespace spillway {

std::string SourceLoc::str() const {
  std::string s = file.empty() ? "<graph>" : file;
  if (line > 0) s += ":" + std::to_string(line) + ":" + std::to_string(col);
  return s;
}

std::string Diagnostic::str() const {
  std::string s = loc.str() + ": error: " + message;
  if (!hint.empty()) s += "\n  hint: " + hint;
  return s;
}

namespace {
std::string join_diagnostics(const std::vector<Diagnostic>& diags) {
  std::string s;
  for (const auto& d : diags) s += (s.empty() ? "" : "\n") + d.str();
  return s;
}
}  // namespace

GraphError::GraphError(std::vector<Diagnostic> diags)
    : std::runtime_error(join_diagnostics(diags)), diagnostics(std::move(diags)) {}

std::optional<FrameRange> FrameRange::parse(const std::string& text, std::string* error) {
  static const std::regex single(R"(\s*(-?\d{1,18})\s*)");
  static const std::regex range(R"(\s*(-?\d{1,18})\s*:\s*(-?\d{1,18})\s*)");
  std::smatch m;
  FrameRange r;
  if (std::regex_match(text, m, single)) {
    r.first = r.last = std::stoll(m[1]);
  } else if (std::regex_match(text, m, range)) {
    r.first = std::stoll(m[1]);
    r.last = std::stoll(m[2]);
  } else {
    if (error) *error = "frame range '" + text + "' is not 'FIRST:LAST' or 'FRAME' (e.g. 0:999)";
    return std::nullopt;
  }
  if (r.first < 0) {
    if (error) *error = "frame range '" + text + "' starts below 0";
    return std::nullopt;
  }
  if (r.last < r.first) {
    if (error) *error = "frame range '" + text + "' ends before it starts";
    return std::nullopt;
  }
  return r;
}

std::string FrameRange::str() const {
  return first == last ? std::to_string(first) : std::to_string(first) + ":" + std::to_string(last);
}

const InputEdge* NodeIR::find_input(const std::string& port) const {
  for (const auto& e : inputs)
    if (e.port == port) return &e;
  return nullptr;
}

Params NodeIR::resolved_params() const {
  Params p;
  for (const auto& [name, entry] : params) p.set(name, entry.value);
  return p;
}

std::optional<std::size_t> GraphIR::find(const std::string& name) const {
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].name == name) return i;
  return std::nullopt;
}

std::vector<std::size_t> GraphIR::topological_order() const {
  // Kahn's algorithm, taking the lowest file index among ready nodes so the order is stable.
  std::vector<int> pending(nodes.size(), 0);
  std::vector<std::vector<std::size_t>> consumers(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i)
    for (const auto& e : nodes[i].inputs) {
      ++pending[i];
      consumers[e.source].push_back(i);
    }
  std::set<std::size_t> ready;
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (pending[i] == 0) ready.insert(i);
  std::vector<std::size_t> order;
  while (!ready.empty()) {
    std::size_t n = *ready.begin();
    ready.erase(ready.begin());
    order.push_back(n);
    for (std::size_t c : consumers[n])
      if (--pending[c] == 0) ready.insert(c);
  }
  return order;  // shorter than nodes.size() only for a cyclic graph, which validation rejects
}

std::optional<std::string> did_you_mean(const std::string& word, const std::vector<std::string>& candidates) {
  auto distance = [](const std::string& a, const std::string& b) {
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
      cur[0] = i;
      for (std::size_t j = 1; j <= b.size(); ++j) {
        std::size_t sub = prev[j - 1] + (std::tolower(a[i - 1]) == std::tolower(b[j - 1]) ? 0 : 1);
        cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
      }
      std::swap(prev, cur);
    }
    return prev[b.size()];
  };
  std::optional<std::string> best;
  std::size_t best_d = std::max<std::size_t>(2, word.size() / 3) + 1;
  for (const auto& c : candidates) {
    std::size_t d = distance(word, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return best;
}

namespace {

std::string quoted_list(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

std::string suggestion(const std::string& word, const std::vector<std::string>& candidates, const char* kind) {
  if (auto m = did_you_mean(word, candidates)) return "did you mean '" + *m + "'?";
  if (candidates.empty()) return std::string("this has no ") + kind;
  return std::string("known ") + kind + ": " + quoted_list(candidates);
}

bool valid_node_name(const std::string& name) {
  static const std::regex re(R"([A-Za-z_][A-Za-z0-9_\-]*)");
  return std::regex_match(name, re);
}

enum class ScalarKind { Bool, Int, Float, Text, Null };

struct ScalarInfo {
  ScalarKind kind;
  bool b = false;
  std::int64_t i = 0;
  double d = 0;
  std::string text;
};

// YAML 1.2 core-schema resolution of a plain scalar; quoted scalars are always text.
ScalarInfo classify(const YAML::Node& node) {
  ScalarInfo info{ScalarKind::Text, false, 0, 0, {}};
  if (node.IsNull()) {
    info.kind = ScalarKind::Null;
    return info;
  }
  info.text = node.Scalar();
  if (node.Tag() == "!") return info;  // quoted
  const std::string& s = info.text;
  if (s == "true" || s == "True" || s == "TRUE") return {ScalarKind::Bool, true, 0, 0, s};
  if (s == "false" || s == "False" || s == "FALSE") return {ScalarKind::Bool, false, 0, 0, s};
  if (s == "~" || s == "null" || s == "Null" || s == "NULL" || s.empty()) return {ScalarKind::Null, false, 0, 0, s};
  static const std::regex int_re(R"([-+]?[0-9]+)");
  static const std::regex float_re(R"([-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?)");
  if (std::regex_match(s, int_re)) {
    try {
      return {ScalarKind::Int, false, std::stoll(s), 0, s};
    } catch (const std::out_of_range&) {
      return {ScalarKind::Float, false, 0, std::stod(s), s};
    }
  }
  if (std::regex_match(s, float_re)) return {ScalarKind::Float, false, 0, std::stod(s), s};
  if (s == ".inf" || s == "+.inf" || s == ".Inf") return {ScalarKind::Float, false, 0, HUGE_VAL, s};
  if (s == "-.inf" || s == "-.Inf") return {ScalarKind::Float, false, 0, -HUGE_VAL, s};
  if (s == ".nan" || s == ".NaN" || s == ".NAN") return {ScalarKind::Float, false, 0, std::nan(""), s};
  return info;
}

class Loader {
 public:
  Loader(std::filesystem::path file, const Registry& registry) : file_(std::move(file)), registry_(registry) {
    display_ = file_.string();
  }

  GraphIR load(const std::string& text, const std::vector<Override>& overrides) {
    GraphIR g;
    g.file = file_.is_absolute() ? file_ : std::filesystem::absolute(file_);
    g.base_dir = g.file.parent_path();
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      error(mark_loc(e.mark), "invalid YAML: " + e.msg, "check indentation, colons and quotes near this point");
      throw GraphError(diags_);
    }
    if (!root.IsMap()) {
      error(loc_of(root), "a graph file must be a YAML mapping with keys 'spillway', 'nodes' and 'outputs'",
            "start the file with 'spillway: 1'");
      throw GraphError(diags_);
    }
    read_top_level(root, g);
    if (!diags_.empty()) throw GraphError(diags_);
    apply_overrides(g, overrides);
    if (!diags_.empty()) throw GraphError(diags_);
    resolve(g);
    if (!diags_.empty()) throw GraphError(diags_);
    return g;
  }

 private:
  SourceLoc mark_loc(const YAML::Mark& m) const {
    if (m.is_null()) return SourceLoc{display_, 0, 0};
    return SourceLoc{display_, m.line + 1, m.column + 1};
  }
  SourceLoc loc_of(const YAML::Node& n) const { return mark_loc(n.Mark()); }
  void error(SourceLoc loc, std::string message, std::string hint = {}) {
    diags_.push_back(Diagnostic{std::move(loc), std::move(message), std::move(hint)});
  }

  // Keys of a mapping with duplicates reported; returns (key, value) pairs in file order.
  std::vector<std::pair<YAML::Node, YAML::Node>> entries(const YAML::Node& map, const std::string& what) {
    std::vector<std::pair<YAML::Node, YAML::Node>> out;
    std::map<std::string, SourceLoc> seen;
    for (auto it = map.begin(); it != map.end(); ++it) {
      const YAML::Node& key = it->first;
      if (!key.IsScalar()) {
        error(loc_of(key), "a key in " + what + " must be a plain name");
        continue;
      }
      auto [pos, inserted] = seen.emplace(key.Scalar(), loc_of(key));
      if (!inserted) {
        error(loc_of(key), "duplicate " + what + " key '" + key.Scalar() + "' (first defined at " + pos->second.str() + ")",
              "give each a unique name");
        continue;
      }
      out.emplace_back(key, it->second);
    }
    return out;
  }

  void read_top_level(const YAML::Node& root, GraphIR& g) {
    static const std::vector<std::string> known = {"spillway", "description", "nodes", "outputs", "frames"};
    YAML::Node version, nodes, outputs;
    SourceLoc version_key_loc;
    for (const auto& [key, value] : entries(root, "top-level")) {
      const std::string k = key.Scalar();
      if (k == "spillway") {
        version = value;
        version_key_loc = loc_of(key);
      } else if (k == "description") {
        if (!value.IsScalar()) error(loc_of(value), "'description' must be text");
        else g.description = value.Scalar();
      } else if (k == "nodes") {
        nodes = value;
      } else if (k == "outputs") {
        outputs = value;
      } else if (k == "frames") {
        std::string err;
        if (!value.IsScalar()) {
          error(loc_of(value), "'frames' must be a range like 0:99");
        } else if (auto r = FrameRange::parse(value.Scalar(), &err)) {
          g.frames = r;
        } else {
          error(loc_of(value), err, "write FIRST:LAST with FIRST <= LAST, both >= 0");
        }
      } else {
        error(loc_of(key), "unknown top-level key '" + k + "'", suggestion(k, known, "keys"));
      }
    }
    if (!version) {
      error(SourceLoc{display_, 1, 1}, "missing schema version", "add 'spillway: 1' as the first line");
    } else {
      ScalarInfo s = version.IsScalar() ? classify(version) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
      if (s.kind != ScalarKind::Int) {
        error(loc_of(version), "schema version must be an integer, got '" + s.text + "'", "write 'spillway: 1'");
      } else if (s.i != kGraphSchemaVersion) {
        error(loc_of(version), "unknown schema version " + std::to_string(s.i) + "; this spillway reads version " +
                                   std::to_string(kGraphSchemaVersion),
              "write 'spillway: 1', or upgrade spillway");
      } else {
        g.schema = static_cast<int>(s.i);
      }
    }
    if (!nodes) {
      error(SourceLoc{display_, 1, 1}, "missing 'nodes' section", "add 'nodes:' with at least one node");
      return;
    }
    if (!nodes.IsMap() || nodes.size() == 0) {
      error(loc_of(nodes), "'nodes' must be a mapping of node names to nodes",
            "write each node as 'name:' followed by an indented 'type:'");
      return;
    }
    for (const auto& [key, value] : entries(nodes, "node")) read_node(key, value, g);
    raw_outputs_ = outputs;
  }

  void read_node(const YAML::Node& key, const YAML::Node& value, GraphIR& g) {
    static const std::vector<std::string> known = {"type", "params", "inputs", "cache", "doc"};
    NodeIR n;
    n.name = key.Scalar();
    n.loc = loc_of(key);
    if (!valid_node_name(n.name)) {
      error(n.loc, "invalid node name '" + n.name + "'",
            "use letters, digits, '_' and '-', starting with a letter or '_' ('.' separates node and port)");
    }
    if (!value.IsMap()) {
      error(loc_of(value), "node '" + n.name + "' must be a mapping with at least a 'type'", "add 'type: NodeType'");
      return;
    }
    YAML::Node params, inputs;
    SourceLoc type_loc = n.loc;
    for (const auto& [k, v] : entries(value, "node '" + n.name + "'")) {
      const std::string field = k.Scalar();
      if (field == "type") {
        if (!v.IsScalar()) error(loc_of(v), "'type' of node '" + n.name + "' must be a node type name");
        else {
          n.type = v.Scalar();
          type_loc = loc_of(v);
        }
      } else if (field == "params") {
        params = v;
      } else if (field == "inputs") {
        inputs = v;
      } else if (field == "cache") {
        if (v.IsScalar() && v.Scalar() == "disk") n.cache = CachePolicy::Disk;
        else if (v.IsScalar() && v.Scalar() == "memory") n.cache = CachePolicy::Memory;
        else error(loc_of(v), "'cache' of node '" + n.name + "' must be 'disk' or 'memory'",
                   "'memory' keeps a cheap stage out of the disk cache");
      } else if (field == "doc") {
        // free text for humans
      } else {
        error(loc_of(k), "unknown key '" + field + "' in node '" + n.name + "'", suggestion(field, known, "keys"));
      }
    }
    if (n.type.empty()) {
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
    if (!reg->spec.disk_cache) n.cache = CachePolicy::Memory;
    if (value["cache"] && value["cache"].IsScalar() && value["cache"].Scalar() == "disk") n.cache = CachePolicy::Disk;
    read_params(n, params);
    read_inputs_raw(n, inputs);
    g.nodes.push_back(std::move(n));
  }

  std::vector<std::string> param_names(const NodeSpec& spec) const {
    std::vector<std::string> names;
    for (const auto& p : spec.params) names.push_back(p.name);
    return names;
  }

  // Converts a YAML value to a parameter value of the spec's type; nullopt after reporting.
  std::optional<ParamValue> convert(const NodeIR& n, const ParamSpec& spec, const YAML::Node& v, SourceLoc loc) {
    const std::string what = "parameter '" + spec.name + "' of node '" + n.name + "' (" + n.type + ")";
    auto fail = [&](const std::string& msg) {
      std::string hint = std::string("give a ") + to_string(spec.type);
      if (!spec.units.empty()) hint += " in " + spec.units;
      if (spec.min || spec.max) {
        hint += " in [" + (spec.min ? format_param(*spec.min) : std::string("-inf")) + ", " +
                (spec.max ? format_param(*spec.max) : std::string("inf")) + "]";
      }
      if (spec.type == ParamType::Enum) hint = "choose one of: " + quoted_list(spec.choices);
      error(loc, what + ": " + msg, hint);
      return std::nullopt;
    };
    auto scalar_text = [&]() -> std::string {
      if (v.IsScalar()) return "'" + v.Scalar() + "'";
      if (v.IsSequence()) return "a list";
      if (v.IsMap()) return "a mapping";
      return "nothing";
    };
    ParamValue value;
    switch (spec.type) {
      case ParamType::Bool: {
        ScalarInfo s = v.IsScalar() ? classify(v) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
        if (s.kind != ScalarKind::Bool) return fail("expected true or false, got " + scalar_text());
        value = s.b;
        break;
      }
      case ParamType::Int: {
        ScalarInfo s = v.IsScalar() ? classify(v) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
        if (s.kind != ScalarKind::Int) return fail("expected an integer, got " + scalar_text());
        value = s.i;
        break;
      }
      case ParamType::Float: {
        ScalarInfo s = v.IsScalar() ? classify(v) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
        if (s.kind == ScalarKind::Int) value = static_cast<double>(s.i);
        else if (s.kind == ScalarKind::Float) value = s.d;
        else return fail("expected a number, got " + scalar_text());
        break;
      }
      case ParamType::String:
      case ParamType::Enum:
      case ParamType::InputFile:
      case ParamType::OutputPath: {
        if (!v.IsScalar() || v.IsNull()) return fail("expected text, got " + scalar_text());
        value = v.Scalar();
        break;
      }
      case ParamType::FloatList:
      case ParamType::IntList: {
        if (!v.IsSequence()) return fail("expected a list like [1, 2, 3], got " + scalar_text());
        std::vector<double> ds;
        std::vector<std::int64_t> is;
        for (std::size_t i = 0; i < v.size(); ++i) {
          ScalarInfo s = v[i].IsScalar() ? classify(v[i]) : ScalarInfo{ScalarKind::Null, false, 0, 0, {}};
          if (spec.type == ParamType::IntList) {
            if (s.kind != ScalarKind::Int) return fail("element " + std::to_string(i) + " is not an integer");
            is.push_back(s.i);
          } else {
            if (s.kind == ScalarKind::Int) ds.push_back(static_cast<double>(s.i));
            else if (s.kind == ScalarKind::Float) ds.push_back(s.d);
            else return fail("element " + std::to_string(i) + " is not a number");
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

  void read_params(NodeIR& n, const YAML::Node& params) {
    std::map<std::string, ParamEntry> given;
    if (params) {
      if (!params.IsMap()) {
        if (!params.IsNull()) error(loc_of(params), "'params' of node '" + n.name + "' must be a mapping of name: value");
      } else {
        for (const auto& [k, v] : entries(params, "parameter of node '" + n.name + "'")) {
          const std::string name = k.Scalar();
          const ParamSpec* spec = n.spec->find_param(name);
          if (!spec) {
            error(loc_of(k), "unknown parameter '" + name + "' of node '" + n.name + "' (" + n.type + ")",
                  suggestion(name, param_names(*n.spec), "parameters"));
            continue;
          }
          if (auto value = convert(n, *spec, v, loc_of(v))) given[name] = ParamEntry{*value, loc_of(k)};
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
        missing_params_.push_back({n.name, spec.name});
      }
    }
  }

  struct RawInput {
    std::string node, port, source_text;
    SourceLoc loc;
  };

  void read_inputs_raw(NodeIR& n, const YAML::Node& inputs) {
    if (!inputs) return;
    if (!inputs.IsMap()) {
      if (!inputs.IsNull())
        error(loc_of(inputs), "'inputs' of node '" + n.name + "' must be a mapping of port: node.port");
      return;
    }
    for (const auto& [k, v] : entries(inputs, "input of node '" + n.name + "'")) {
      if (!v.IsScalar() || v.IsNull()) {
        error(loc_of(v), "input '" + k.Scalar() + "' of node '" + n.name + "' must be 'node.port'");
        continue;
      }
      raw_inputs_.push_back(RawInput{n.name, k.Scalar(), v.Scalar(), loc_of(v)});
      input_key_locs_[n.name + "." + k.Scalar()] = loc_of(k);
    }
  }

  void apply_overrides(GraphIR& g, const std::vector<Override>& overrides) {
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
        error(loc, "override value '" + value_text + "' is not valid YAML: " + e.msg);
        continue;
      }
      if (auto value = convert(n, *spec, v, loc)) {
        n.params[param] = ParamEntry{*value, loc, false, true};
        missing_params_.erase(std::remove_if(missing_params_.begin(), missing_params_.end(),
                                             [&](const auto& m) { return m.first == node && m.second == param; }),
                              missing_params_.end());
      }
    }
  }

  void resolve(GraphIR& g) {
    for (const auto& [node, param] : missing_params_) {
      const NodeIR& n = g.nodes[*g.find(node)];
      const ParamSpec* spec = n.spec->find_param(param);
      error(n.loc, "node '" + node + "' (" + n.type + ") needs parameter '" + param + "'",
            "add it under 'params:' (" + std::string(to_string(spec->type)) +
                (spec->units.empty() ? "" : ", " + spec->units) + (spec->doc.empty() ? "" : ": " + spec->doc) + ")");
    }
    std::vector<std::string> names;
    for (const auto& n : g.nodes) names.push_back(n.name);

    // Wire inputs.
    for (const auto& raw : raw_inputs_) {
      NodeIR& n = g.nodes[*g.find(raw.node)];
      const PortSpec* port = n.spec->find_input(raw.port);
      if (!port) {
        std::vector<std::string> ports;
        for (const auto& p : n.spec->inputs) ports.push_back(p.name);
        error(input_key_locs_[raw.node + "." + raw.port],
              "node '" + n.name + "' (" + n.type + ") has no input port '" + raw.port + "'",
              suggestion(raw.port, ports, "input ports"));
        continue;
      }
      auto dot = raw.source_text.rfind('.');
      if (dot == std::string::npos || dot == 0 || dot + 1 == raw.source_text.size()) {
        error(raw.loc, "input '" + raw.port + "' of node '" + n.name + "' must name 'node.port', got '" +
                           raw.source_text + "'",
              "e.g. 'sim.frames'");
        continue;
      }
      std::string src_name = raw.source_text.substr(0, dot), src_port = raw.source_text.substr(dot + 1);
      auto src = g.find(src_name);
      if (!src) {
        error(raw.loc, "input '" + raw.port + "' of node '" + n.name + "' names unknown node '" + src_name + "'",
              suggestion(src_name, names, "nodes"));
        continue;
      }
      const NodeIR& s = g.nodes[*src];
      const PortSpec* out = s.spec->find_output(src_port);
      if (!out) {
        std::vector<std::string> ports;
        for (const auto& p : s.spec->outputs) ports.push_back(p.name);
        error(raw.loc, "node '" + src_name + "' (" + s.type + ") has no output port '" + src_port + "'",
              suggestion(src_port, ports, "output ports"));
        continue;
      }
      if (port->type != kAnyType && port->type != out->type) {
        error(raw.loc, "type mismatch: output '" + src_name + "." + src_port + "' is " + out->type + " but input '" +
                           n.name + "." + raw.port + "' (" + n.type + ") takes " + port->type,
              "connect an output of type " + port->type);
        continue;
      }
      n.inputs.push_back(InputEdge{raw.port, *src, src_port, raw.loc});
    }
    for (auto& n : g.nodes)
      for (const auto& p : n.spec->inputs)
        if (!p.optional && !n.find_input(p.name))
          error(n.loc, "node '" + n.name + "' (" + n.type + ") needs input '" + p.name + "' (" + p.type + ")",
                "add 'inputs: {" + p.name + ": node.port}'");
    if (!diags_.empty()) return;

    check_cycles(g);
    if (!diags_.empty()) return;

    // Frame modes, in topological order so Inherit sees its inputs resolved.
    for (std::size_t i : g.topological_order()) {
      NodeIR& n = g.nodes[i];
      bool any_per_frame = false;
      for (const auto& e : n.inputs) any_per_frame |= g.nodes[e.source].per_frame;
      switch (n.spec->frames) {
        case FrameMode::Static:
          n.per_frame = false;
          for (const auto& e : n.inputs)
            if (g.nodes[e.source].per_frame)
              error(e.loc, "node '" + n.name + "' (" + n.type + ") is computed once, but its input '" + e.port +
                               "' comes from per-frame node '" + g.nodes[e.source].name + "'",
                    "a static node cannot consume per-frame values");
          break;
        case FrameMode::PerFrame: n.per_frame = true; break;
        case FrameMode::Inherit: n.per_frame = any_per_frame; break;
      }
    }

    // Paths resolve against the graph's folder; input files must exist.
    for (auto& n : g.nodes)
      for (auto& [name, entry] : n.params) {
        const ParamSpec* spec = n.spec->find_param(name);
        if (spec->type != ParamType::InputFile && spec->type != ParamType::OutputPath) continue;
        std::filesystem::path p = std::get<std::string>(entry.value);
        if (p.is_relative()) p = g.base_dir / p;
        p = p.lexically_normal();
        entry.value = p.string();
        std::error_code ec;
        if (spec->type == ParamType::InputFile && !std::filesystem::is_regular_file(p, ec))
          error(entry.loc, "parameter '" + name + "' of node '" + n.name + "': file '" + p.string() + "' not found",
                "relative paths are relative to the graph file's folder");
      }

    // Outputs.
    if (raw_outputs_) {
      if (raw_outputs_.IsScalar()) {
        add_output(g, raw_outputs_.Scalar(), loc_of(raw_outputs_));
      } else if (raw_outputs_.IsSequence()) {
        for (std::size_t i = 0; i < raw_outputs_.size(); ++i) {
          if (!raw_outputs_[i].IsScalar()) error(loc_of(raw_outputs_[i]), "an output must be 'node' or 'node.port'");
          else add_output(g, raw_outputs_[i].Scalar(), loc_of(raw_outputs_[i]));
        }
      } else if (!raw_outputs_.IsNull()) {
        error(loc_of(raw_outputs_), "'outputs' must be a list of 'node' or 'node.port'");
      }
    }
  }

  void add_output(GraphIR& g, const std::string& text, const SourceLoc& loc) {
    try {
      g.outputs.push_back(parse_target(g, text, loc));
    } catch (const GraphError& e) {
      for (const auto& d : e.diagnostics) diags_.push_back(d);
    }
  }

  void check_cycles(const GraphIR& g) {
    // Depth-first search; a back edge closes a cycle, which is reported once with its path.
    std::vector<int> state(g.nodes.size(), 0);  // 0 new, 1 on stack, 2 done
    std::vector<std::size_t> stack;
    std::function<bool(std::size_t)> visit = [&](std::size_t i) -> bool {
      state[i] = 1;
      stack.push_back(i);
      for (const auto& e : g.nodes[i].inputs) {
        if (state[e.source] == 1) {
          auto start = std::find(stack.begin(), stack.end(), e.source);
          std::string path;
          // Inputs point upstream, so the stack lists the cycle against the data flow; print it along the flow.
          std::vector<std::size_t> cyc(start, stack.end());
          std::reverse(cyc.begin(), cyc.end());
          for (std::size_t c : cyc) path += g.nodes[c].name + " -> ";
          path += g.nodes[cyc.front()].name;
          error(e.loc, "cycle in the graph: " + path, "a node cannot depend on its own output; remove one of these inputs");
          return true;
        }
        if (state[e.source] == 0 && visit(e.source)) return true;
      }
      stack.pop_back();
      state[i] = 2;
      return false;
    };
    for (std::size_t i = 0; i < g.nodes.size(); ++i)
      if (state[i] == 0 && visit(i)) return;
  }

  std::filesystem::path file_;
  std::string display_;
  const Registry& registry_;
  std::vector<Diagnostic> diags_;
  std::vector<std::pair<std::string, std::string>> missing_params_;
  std::vector<RawInput> raw_inputs_;
  std::map<std::string, SourceLoc> input_key_locs_;
  YAML::Node raw_outputs_;
};

}  // namespace

Target parse_target(const GraphIR& g, const std::string& text, const SourceLoc& loc) {
  std::vector<std::string> names;
  for (const auto& n : g.nodes) names.push_back(n.name);
  std::string node = text, port;
  if (!g.find(text)) {
    auto dot = text.rfind('.');
    if (dot != std::string::npos) {
      node = text.substr(0, dot);
      port = text.substr(dot + 1);
    }
  }
  auto idx = g.find(node);
  if (!idx)
    throw GraphError({Diagnostic{loc, "output names unknown node '" + node + "'", suggestion(node, names, "nodes")}});
  if (!port.empty() && !g.nodes[*idx].spec->find_output(port)) {
    std::vector<std::string> ports;
    for (const auto& p : g.nodes[*idx].spec->outputs) ports.push_back(p.name);
    throw GraphError({Diagnostic{loc, "node '" + node + "' has no output port '" + port + "'",
                                 suggestion(port, ports, "output ports")}});
  }
  return Target{*idx, port, loc};
}

GraphIR parse_graph(const std::string& text, const std::filesystem::path& file, const Registry& registry,
                    const std::vector<Override>& overrides) {
  Loader loader(file, registry);
  return loader.load(text, overrides);
}

GraphIR load_graph(const std::filesystem::path& file, const Registry& registry, const std::vector<Override>& overrides) {
  std::ifstream in(file, std::ios::binary);
  if (!in)
    throw GraphError({Diagnostic{SourceLoc{file.string(), 0, 0}, "cannot open graph file", "check the path"}});
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_graph(ss.str(), file, registry, overrides);
}

}  // namespace spillway
