#include "spillway/graph.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "graph_loader.hpp"
#include "spillway/registry.hpp"

namespace spillway {

std::string SourceLoc::str() const {
  std::string s = file.empty() ? "<graph>" : file;
  if (line > 0) s += ":" + std::to_string(line) + ":" + std::to_string(col);
  return s;
}

std::string Diagnostic::str() const {
  std::string s = detail::escape_for_terminal(loc.str()) + ": error: " + detail::escape_for_terminal(message);
  if (!hint.empty()) s += "\n  hint: " + detail::escape_for_terminal(hint);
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

namespace {
// Hand-written scanners rather than std::regex: libstdc++'s regex recurses once per
// character, so a long scalar in a graph file would overflow the stack.
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }
using detail::is_digit;

// Reads "-?\d{1,18}" at `pos`, skipping blanks around it.
bool scan_frame(const std::string& s, std::size_t& pos, std::int64_t& out) {
  while (pos < s.size() && is_space(s[pos])) ++pos;
  bool negative = pos < s.size() && s[pos] == '-';
  if (negative) ++pos;
  std::size_t start = pos;
  std::int64_t v = 0;
  while (pos < s.size() && is_digit(s[pos]) && pos - start < 18) v = v * 10 + (s[pos++] - '0');
  if (pos == start || (pos < s.size() && is_digit(s[pos]))) return false;
  while (pos < s.size() && is_space(s[pos])) ++pos;
  out = negative ? -v : v;
  return true;
}
}  // namespace

namespace {
// "A", "A:B" or (with `allow_step`) "A:B:S", blanks allowed around the numbers.
bool scan_span(const std::string& text, bool allow_step, std::int64_t& first, std::int64_t& last, std::int64_t& step) {
  std::size_t pos = 0;
  bool ok = scan_frame(text, pos, first);
  last = first;
  step = 1;
  if (ok && pos < text.size() && text[pos] == ':') {
    ++pos;
    ok = scan_frame(text, pos, last);
    if (ok && allow_step && pos < text.size() && text[pos] == ':') {
      ++pos;
      ok = scan_frame(text, pos, step);
    }
  }
  return ok && pos == text.size();
}
}  // namespace

std::optional<FrameRange> FrameRange::parse(const std::string& text, std::string* error) {
  FrameRange r;
  std::int64_t step = 1;
  if (!scan_span(text, false, r.first, r.last, step)) {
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

std::optional<FrameSelection::Span> FrameSelection::parse_span(const std::string& text, std::string* error) {
  Span r;
  std::string problem;
  if (!scan_span(text, true, r.first, r.last, r.step))
    problem = "are not 'FIRST:LAST:STEP', 'FIRST:LAST' or 'FRAME' (e.g. 0:299:50)";
  else if (r.first < 0) problem = "start below 0";
  else if (r.last < r.first) problem = "end before they start";
  else if (r.step < 1) problem = "have a step below 1";
  if (problem.empty()) return r;
  if (error) *error = "frames '" + text + "' " + problem;
  return std::nullopt;
}

bool FrameSelection::contains(std::int64_t frame) const {
  for (const auto& s : spans)
    if (frame >= s.first && frame <= s.last && (frame - s.first) % s.step == 0) return true;
  return false;
}

std::string FrameSelection::str() const {
  auto one = [](const Span& s) {
    std::string t = std::to_string(s.first);
    if (s.last != s.first) t += ":" + std::to_string(s.last);
    if (s.last != s.first && s.step != 1) t += ":" + std::to_string(s.step);
    return t;
  };
  if (spans.size() == 1) return one(spans[0]);
  std::string t = "[";
  for (std::size_t i = 0; i < spans.size(); ++i) t += (i ? ", " : "") + one(spans[i]);
  return t + "]";
}

bool NodeIR::computes_frame(std::int64_t frame) const {
  for (const auto& f : frame_filters)
    if (!f.contains(frame)) return false;
  return true;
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
  auto it = index.find(name);
  if (it != index.end() && it->second < nodes.size() && nodes[it->second].name == name) return it->second;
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
  // Levenshtein distance, case-insensitive, given up as soon as it cannot beat `limit`: a candidate
  // whose length differs by `limit` or more, or a row whose every entry has reached it, is skipped
  // (so 10,000 missing names among 10,000 nodes cost milliseconds, not seconds).
  auto lower = [](char c) { return std::tolower(static_cast<unsigned char>(c)); };  // UTF-8 bytes: unsigned
  std::vector<std::size_t> prev, cur;
  auto distance = [&](const std::string& a, const std::string& b, std::size_t limit) {
    const std::size_t diff = a.size() > b.size() ? a.size() - b.size() : b.size() - a.size();
    if (diff >= limit) return limit;
    prev.resize(b.size() + 1);
    cur.resize(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
      cur[0] = i;
      std::size_t row_min = cur[0];
      for (std::size_t j = 1; j <= b.size(); ++j) {
        const std::size_t sub = prev[j - 1] + (lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1);
        cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
        row_min = std::min(row_min, cur[j]);
      }
      if (row_min >= limit) return limit;
      std::swap(prev, cur);
    }
    return std::min(prev[b.size()], limit);
  };
  std::optional<std::string> best;
  std::size_t best_d = std::max<std::size_t>(2, word.size() / 3) + 1;
  auto same_but_case = [&](const std::string& c) {
    if (c.size() != word.size()) return false;
    for (std::size_t i = 0; i < c.size(); ++i)
      if (lower(c[i]) != lower(word[i])) return false;
    return true;
  };
  for (const auto& c : candidates) {
    // At distance 1 only a spelling that differs in case alone (distance 0) is closer: test just that.
    const std::size_t d = best_d == 1 ? (same_but_case(c) ? 0 : 1) : distance(word, c, best_d);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return best;
}


namespace detail {

Loader::Loader(std::filesystem::path file, const Registry& registry) : registry_(registry) {
  src_.file = std::move(file);
  src_.display = src_.file.string();
}

// The stages in order; each reports every problem it finds, and the next starts only when none was.
GraphIR Loader::load(const std::string& text, const std::vector<Override>& overrides) {
  src_.text = text;
  GraphIR g;
  g.file = src_.file.is_absolute() ? src_.file : std::filesystem::absolute(src_.file);
  g.base_dir = g.file.parent_path();
  if (!check_text(text)) throw GraphError(diags_);
  const YAML::Node root = parse_yaml(text);
  if (!root.IsMap()) {
    // An empty file (or one of only comments) has no mark: point at its start.
    error(root.IsNull() ? SourceLoc{src_.display, 1, 1} : loc_near(root, SourceLoc{src_.display, 1, 1}),
          root.IsNull() ? "the graph file is empty"
                        : "a graph file must be a YAML mapping with keys 'spillway', 'nodes' and 'outputs', got " +
                              describe(root),
          "start the file with 'spillway: 1', then 'nodes:' with one indented entry per node");
    throw GraphError(diags_);
  }
  read_top_level(root, g);
  if (!diags_.empty()) throw GraphError(diags_);
  apply_overrides(g, overrides);
  if (!diags_.empty()) throw GraphError(diags_);
  report_missing_params(g);  // reported together with the wiring's problems
  wire(g);
  if (!diags_.empty()) throw GraphError(diags_);
  check_cycles(g);
  if (!diags_.empty()) throw GraphError(diags_);
  resolve(g);
  if (!diags_.empty()) throw GraphError(diags_);
  return g;
}

}  // namespace detail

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
    throw GraphError({Diagnostic{loc, std::string(loc.file.rfind("--target", 0) == 0 ? "target" : "output") +
                                          " names unknown node '" + node + "'",
                                 detail::suggestion(node, names, "nodes")}});
  if (!port.empty() && !g.nodes[*idx].spec->find_output(port)) {
    std::vector<std::string> ports;
    for (const auto& p : g.nodes[*idx].spec->outputs) ports.push_back(p.name);
    throw GraphError({Diagnostic{loc, "node '" + node + "' (" + g.nodes[*idx].type + ") has no output port '" + port + "'",
                                 detail::suggestion(port, ports, "output ports")}});
  }
  return Target{*idx, port, loc};
}

GraphIR parse_graph(const std::string& text, const std::filesystem::path& file, const Registry& registry,
                    const std::vector<Override>& overrides) {
  detail::Loader loader(file, registry);
  return loader.load(text, overrides);
}

namespace {

/// A graph file is a regular file of at most kMaxGraphBytes: a FIFO would block the read forever and a
/// device such as /dev/zero would fill memory, so both are refused before a byte is read.
constexpr std::uintmax_t kMaxGraphBytes = 64ull << 20;

std::string read_graph_file(const std::filesystem::path& file) {
  const auto fail = [&](const std::string& what, const std::string& hint) {
    throw GraphError({Diagnostic{SourceLoc{file.string(), 0, 0}, what, hint}});
  };
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status)) {
    // The OS's reason: "No such file or directory" and "Permission denied" ask for different fixes.
    const std::string why = ec ? ec.message() : "No such file or directory";
    const bool missing = !ec || ec == std::errc::no_such_file_or_directory;
    fail("cannot open graph file: " + why,
         missing ? "check the path; a relative path is relative to the current folder, " +
                       std::filesystem::current_path(ec).string()
                 : "check the path and the permissions of the folders on it");
  }
  if (std::filesystem::is_directory(status)) fail("the graph path is a folder, not a file", "name the .yaml file in it");
  if (!std::filesystem::is_regular_file(status)) {
    fail("the graph path is not a regular file (a pipe, socket or device)", "give the path of a .yaml file on disk");
  }
  const std::uintmax_t size = std::filesystem::file_size(file, ec);
  if (!ec && size > kMaxGraphBytes) {
    fail("the graph file is " + std::to_string(size >> 20) + " MiB, over the 64 MiB a graph file may be",
         "check that this is a graph file; a graph of a million nodes is about 60 MiB");
  }
  errno = 0;
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    fail("cannot open graph file: " + std::string(errno != 0 ? std::strerror(errno) : "unknown reason"),
         "check the path and its permissions");
  }
  std::string text;
  text.resize(static_cast<std::size_t>(ec ? 0 : size));
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  return text;
}

}  // namespace

GraphIR load_graph(const std::filesystem::path& file, const Registry& registry, const std::vector<Override>& overrides) {
  return parse_graph(read_graph_file(file), file, registry, overrides);
}

}  // namespace spillway
