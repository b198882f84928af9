// libFuzzer target for the graph loader: YAML text in, a validated graph or a GraphError out.
//
// Anything else is a bug: another exception type escaping (libFuzzer reports it as a
// crash), a sanitizer report, or a diagnostic that breaks the loader's promise that
// every error in a file names file:line:col and says what to change.
//
// Lines of the input that start with "#set " (YAML comments, so the graph is unchanged)
// are passed as --set overrides, so that override parsing is fuzzed too.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "spillway/graph.hpp"
#include "spillway/registry.hpp"

namespace {

[[noreturn]] void fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_graph_loader: %s\n%s\n", what, detail.c_str());
  std::abort();
}

std::vector<spillway::Override> overrides_in(const std::string& text) {
  std::vector<spillway::Override> out;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    if (text.compare(start, 5, "#set ") == 0) out.push_back(spillway::Override{text.substr(start + 5, end - start - 5)});
    start = end + 1;
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  spillway::Registry::instance().check();  // a bad registration is a bug of its own, not the loader's
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::vector<spillway::Override> overrides = overrides_in(text);
  const int lines = 1 + static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  try {
    spillway::GraphIR g = spillway::parse_graph(text, "fuzz.yaml", spillway::Registry::instance(), overrides);
    // A graph that loads must be usable by what runs it next.
    if (g.topological_order().size() != g.nodes.size()) fail("a loaded graph has a cycle", text);
    for (const auto& n : g.nodes) {
      if (!n.spec) fail("a loaded node has no spec", n.name);
      for (const auto& [name, entry] : n.params) (void)spillway::format_param(entry.value);
      (void)n.resolved_params();
      for (const auto& e : n.inputs)
        if (e.source >= g.nodes.size()) fail("an input edge points outside the graph", n.name);
    }
    for (const auto& t : g.outputs)
      if (t.node >= g.nodes.size()) fail("an output points outside the graph", t.port);
  } catch (const spillway::GraphError& e) {
    if (e.diagnostics.empty()) fail("GraphError without diagnostics", e.what());
    for (const auto& d : e.diagnostics) {
      const std::string s = d.str();
      if (d.message.empty()) fail("a diagnostic without a message", s);
      if (d.hint.empty()) fail("a diagnostic without a hint", s);
      // Errors in the file point into it; only --set errors name the override instead.
      if (d.loc.file == "fuzz.yaml" && (d.loc.line < 1 || d.loc.col < 1)) fail("a diagnostic without line:col", s);
      if (d.loc.file == "fuzz.yaml" && d.loc.line > lines) fail("a diagnostic past the end of the file", s);
    }
  }
  return 0;
}
