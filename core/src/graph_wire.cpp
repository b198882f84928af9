// Wiring a graph: each input connected to an output of the right type, every required input
// given, and no cycles.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>

#include "graph_loader.hpp"
#include "spillway/registry.hpp"

namespace spillway::detail {

namespace {

/// "; or put a X node between them (...)" when a registered node type takes `from` on its
/// one required input and gives `to`, else nothing. Any family's or plugin's converter, found by its
/// ports, so the engine needs no list of them.
std::string converter_hint(const Registry& registry, const std::string& from, const std::string& to,
                           const std::string& source) {
  for (const auto& type : registry.names()) {
    const NodeSpec& spec = registry.find(type)->spec;
    const PortSpec* in = nullptr;
    std::size_t required = 0;
    for (const auto& p : spec.inputs) {
      if (p.optional) continue;
      ++required;
      if (p.type == from) in = &p;
    }
    const auto out =
        std::find_if(spec.outputs.begin(), spec.outputs.end(), [&](const PortSpec& p) { return p.type == to; });
    if (in == nullptr || required != 1 || out == spec.outputs.end()) continue;
    std::string name = type.substr(type.rfind('.') + 1);  // "test.Sum" -> "sum": a valid node name
    std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
    return "; or put a " + type + " node between them (" + from + " in, " + to + " out): add '" + name +
           ": {type: " + type + ", inputs: {" + in->name + ": " + source + "}}' and connect '" + name + "." +
           out->name + "' here";
  }
  return {};
}

}  // namespace

void Loader::wire(GraphIR& g) {
  std::vector<std::string> names;
  for (const auto& n : g.nodes) names.push_back(n.name);
  for (const auto& raw : pending_.inputs) wire_input(g, raw, names);
  // A node whose inputs already failed above is not also told that they are missing.
  for (auto& n : g.nodes)
    for (const auto& p : n.spec->inputs)
      if (!p.optional && !n.find_input(p.name) && !pending_.input_errors.count(n.name))
        error(n.loc, "node '" + n.name + "' (" + n.type + ") needs input '" + p.name + "' (" + p.type + ")",
              "add 'inputs: {" + p.name + ": NODE.PORT}' with an output of type " + p.type);
}

// Connects one input, or reports why it cannot be; `names`: the graph's nodes, for suggestions.
void Loader::wire_input(GraphIR& g, const RawInput& raw, const std::vector<std::string>& names) {
  NodeIR& n = g.nodes[*g.find(raw.node)];
  const PortSpec* port = n.spec->find_input(raw.port);
  if (!port) {
    std::vector<std::string> ports;
    for (const auto& p : n.spec->inputs) ports.push_back(p.name);
    error(pending_.input_key_locs[raw.node + "." + raw.port],
          "node '" + n.name + "' (" + n.type + ") has no input port '" + raw.port + "'",
          suggestion(raw.port, ports, "input ports"));
    pending_.input_errors.insert(n.name);
    return;
  }
  auto dot = raw.source_text.rfind('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == raw.source_text.size()) {
    std::string hint = "write 'NODE.PORT', e.g. 'base.out'";
    if (auto named = g.find(raw.source_text); named && !g.nodes[*named].spec->outputs.empty())
      hint = "name one of its output ports: '" + raw.source_text + "." + g.nodes[*named].spec->outputs[0].name + "'";
    error(raw.loc, "input '" + raw.port + "' of node '" + n.name + "' must name 'node.port', got '" +
                       raw.source_text + "'",
          hint);
    pending_.input_errors.insert(n.name);
    return;
  }
  std::string src_name = raw.source_text.substr(0, dot), src_port = raw.source_text.substr(dot + 1);
  auto src = g.find(src_name);
  if (!src) {
    // A spelling suggestion compares with every node name: the first kSpelledNodeHints errors get one,
    // the rest the (short) list, so thousands of unknown names stay linear in the graph's size.
    constexpr std::size_t kSpelledNodeHints = 100;
    error(raw.loc, "input '" + raw.port + "' of node '" + n.name + "' names unknown node '" + src_name + "'",
          spelled_node_hints_++ < kSpelledNodeHints ? suggestion(src_name, names, "nodes")
                                                    : "known nodes: " + quoted_list(names));
    pending_.input_errors.insert(n.name);
    return;
  }
  const NodeIR& s = g.nodes[*src];
  const PortSpec* out = s.spec->find_output(src_port);
  if (!out) {
    std::vector<std::string> ports;
    for (const auto& p : s.spec->outputs) ports.push_back(p.name);
    error(raw.loc, "node '" + src_name + "' (" + s.type + ") has no output port '" + src_port + "'",
          suggestion(src_port, ports, "output ports"));
    pending_.input_errors.insert(n.name);
    return;
  }
  if (port->type != kAnyType && port->type != out->type) {
    std::vector<std::string> fitting;  // outputs in this graph that would fit
    for (const auto& other : g.nodes)
      for (const auto& p : other.spec->outputs)
        if (p.type == port->type && other.name != n.name && fitting.size() < 3)
          fitting.push_back(other.name + "." + p.name);
    error(raw.loc, "type mismatch: output '" + src_name + "." + src_port + "' (" + s.type + ") is " + out->type +
                       " but input '" + n.name + "." + raw.port + "' (" + n.type + ") takes " + port->type,
          "connect an output of type " + port->type +
              (fitting.empty() ? std::string(" ('spillway nodes' lists each type's ports)")
                               : ", e.g. " + quoted_list(fitting)) +
              converter_hint(registry_, out->type, port->type, src_name + "." + src_port));
    pending_.input_errors.insert(n.name);
    return;
  }
  n.inputs.push_back(InputEdge{raw.port, *src, src_port, raw.loc});
}

void Loader::check_cycles(const GraphIR& g) {
  // Depth-first search with an explicit stack (a recursive one overflowed on chains of
  // 50,000 nodes); a back edge closes a cycle, which is reported once with its path.
  std::vector<int> state(g.nodes.size(), 0);  // 0 new, 1 on the path, 2 done
  std::vector<std::size_t> path;              // the nodes on the current path
  std::vector<std::size_t> next_input;        // per path entry: the next of its inputs to follow
  for (std::size_t root = 0; root < g.nodes.size(); ++root) {
    if (state[root] != 0) continue;
    state[root] = 1;
    path.assign(1, root);
    next_input.assign(1, 0);
    while (!path.empty()) {
      const std::size_t i = path.back();
      const auto& inputs = g.nodes[i].inputs;
      if (next_input.back() == inputs.size()) {
        state[i] = 2;
        path.pop_back();
        next_input.pop_back();
        continue;
      }
      const auto& e = inputs[next_input.back()++];
      if (state[e.source] == 1) {
        report_cycle(g, path, e);
        return;
      }
      if (state[e.source] == 0) {
        state[e.source] = 1;
        path.push_back(e.source);
        next_input.push_back(0);
      }
    }
  }
}

void Loader::report_cycle(const GraphIR& g, const std::vector<std::size_t>& path, const InputEdge& e) {
  // Inputs point upstream, so the path lists the cycle against the data flow; print it along the flow.
  auto start = std::find(path.begin(), path.end(), e.source);
  std::vector<std::size_t> cyc(start, path.end());
  std::reverse(cyc.begin(), cyc.end());
  std::string text;
  for (std::size_t c : cyc) text += g.nodes[c].name + " -> ";
  text += g.nodes[cyc.front()].name;
  error(e.loc, "cycle in the graph: " + text, "a node cannot depend on its own output; remove one of these inputs");
}

}  // namespace spillway::detail
