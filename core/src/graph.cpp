#include "spillway/graph.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstdlib>
#include <cmath>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string_view>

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

namespace {
// Hand-written scanners rather than std::regex: libstdc++'s regex recurses once per
// character, so a long scalar in a graph file would overflow the stack.
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }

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
  auto distance = [](const std::string& a, const std::string& b) {
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
      cur[0] = i;
      for (std::size_t j = 1; j <= b.size(); ++j) {
        // unsigned char: std::tolower of a negative char (UTF-8 bytes) is undefined.
        std::size_t sub = prev[j - 1] + (std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                                                 std::tolower(static_cast<unsigned char>(b[j - 1]))
                                             ? 0
                                             : 1);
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
  auto alpha = [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; };
  if (name.empty() || !alpha(name[0])) return false;
  return std::all_of(name.begin(), name.end(), [&](char c) { return alpha(c) || is_digit(c) || c == '-'; });
}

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

// strtod, not std::stod (which throws on overflow, underflow and even denormals): the
// caller reports a number that does not fit, with the number as written.
void parse_double(const std::string& s, ScalarInfo& info) {
  errno = 0;
  info.d = std::strtod(s.c_str(), nullptr);
  info.out_of_range = errno == ERANGE && (info.d == 0 || std::isinf(info.d));
}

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
  // [-+]?[0-9]+ is an integer; [-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)? a float.
  std::size_t pos = (!s.empty() && (s[0] == '-' || s[0] == '+')) ? 1 : 0;
  auto digits = [&]() {
    std::size_t start = pos;
    while (pos < s.size() && is_digit(s[pos])) ++pos;
    return pos - start;
  };
  std::size_t int_digits = digits();
  bool is_int = int_digits > 0 && pos == s.size();
  bool is_float = false;
  if (!is_int) {
    std::size_t frac_digits = 0;
    bool dot = pos < s.size() && s[pos] == '.';
    if (dot) {
      ++pos;
      frac_digits = digits();
    }
    bool mantissa = int_digits > 0 || (dot && frac_digits > 0);
    bool exponent_ok = true;
    if (mantissa && pos < s.size() && (s[pos] == 'e' || s[pos] == 'E')) {
      ++pos;
      if (pos < s.size() && (s[pos] == '-' || s[pos] == '+')) ++pos;
      exponent_ok = digits() > 0;
    }
    is_float = mantissa && exponent_ok && pos == s.size();
  }
  if (is_int) {
    std::int64_t v = 0;
    const char* first = s.data() + (s[0] == '+' ? 1 : 0);
    auto [end, ec] = std::from_chars(first, s.data() + s.size(), v);
    if (ec == std::errc() && end == s.data() + s.size()) return {ScalarKind::Int, false, v, 0, s};
    // Too large for 64 bits: a float to the caller, flagged so an int parameter can say why.
    ScalarInfo big{ScalarKind::Float, false, 0, 0, s};
    parse_double(s, big);
    big.int_overflow = true;
    return big;
  }
  if (is_float) {
    ScalarInfo f{ScalarKind::Float, false, 0, 0, s};
    parse_double(s, f);
    return f;
  }
  if (s == ".inf" || s == "+.inf" || s == ".Inf") return {ScalarKind::Float, false, 0, HUGE_VAL, s};
  if (s == "-.inf" || s == "-.Inf") return {ScalarKind::Float, false, 0, -HUGE_VAL, s};
  if (s == ".nan" || s == ".NaN" || s == ".NAN") return {ScalarKind::Float, false, 0, std::nan(""), s};
  return info;
}

// A value as a message shows it: 'text' (shortened if long), "a list", "a mapping" or "nothing".
std::string describe(const YAML::Node& v) {
  if (v.IsScalar()) {
    const std::string& t = v.Scalar();
    return "'" + (t.size() > 60 ? t.substr(0, 57) + "..." : t) + "'";
  }
  if (v.IsSequence()) return "a list";
  if (v.IsMap()) return "a mapping";
  return "nothing";
}

// " (quoted, so it is text)" for a quoted scalar that would read as a number or bool unquoted.
std::string quoted_note(const YAML::Node& v) {
  if (!v.IsScalar() || v.Tag() != "!") return "";
  YAML::Node plain(v.Scalar());  // a node built from a string has the plain tag "?"
  ScalarKind k = classify(plain).kind;
  if (k == ScalarKind::Int || k == ScalarKind::Float || k == ScalarKind::Bool)
    return " (in quotes, so it is text: remove the quotes)";
  return "";
}

struct TextPos {
  std::size_t pos;
  int line, col;  ///< 0-based, like yaml-cpp's marks
};

// The last '[' or '{' still open at offset `until`, skipping quoted text and comments.
std::optional<TextPos> unclosed_flow(const std::string& text, std::size_t until) {
  std::vector<TextPos> open;
  int line = 0, col = 0;
  char quote = 0;
  bool comment = false;
  char prev = '\n';  // last character that was not a blank
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (i >= until) break;
    const char c = text[i];
    if (c == '\n') {
      ++line;
      col = 0;
      comment = false;
      if (quote == 0) prev = '\n';
      continue;
    }
    ++col;
    if (comment) continue;
    if (quote == '"') {
      if (c == '\\' && i + 1 < text.size() && text[i + 1] != '\n') {
        ++i;
        ++col;
      } else if (c == '"') {
        quote = 0;
      }
      prev = c;
      continue;
    }
    if (quote == '\'') {
      if (c == '\'') quote = 0;  // '' inside is an escaped quote: closes and reopens, same effect
      prev = c;
      continue;
    }
    const bool blank_before = i == 0 || text[i - 1] == ' ' || text[i - 1] == '\t' || text[i - 1] == '\n';
    if (c == '#' && blank_before) {
      comment = true;
      continue;
    }
    if ((c == '"' || c == '\'') && std::string_view(":[{,-\n?").find(prev) != std::string_view::npos) {
      quote = c;
    } else if (c == '[' || c == '{') {
      open.push_back(TextPos{i, line, col - 1});
    } else if ((c == ']' || c == '}') && !open.empty()) {
      open.pop_back();
    }
    if (c != ' ' && c != '\t') prev = c;
  }
  if (open.empty()) return std::nullopt;
  return open.back();
}

class Loader {
 public:
  Loader(std::filesystem::path file, const Registry& registry) : file_(std::move(file)), registry_(registry) {
    display_ = file_.string();
  }

  GraphIR load(const std::string& text, const std::vector<Override>& overrides) {
    text_ = text;
    GraphIR g;
    g.file = file_.is_absolute() ? file_ : std::filesystem::absolute(file_);
    g.base_dir = g.file.parent_path();
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      yaml_syntax_error(text, e);
      throw GraphError(diags_);
    }
    if (!root.IsMap()) {
      // An empty file (or one of only comments) has no mark: point at its start.
      error(root.IsNull() ? SourceLoc{display_, 1, 1} : loc_near(root, SourceLoc{display_, 1, 1}),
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

  // A YAML syntax error, located where the mistake most likely is (yaml-cpp's mark is
  // where it noticed), with a hint for the usual causes.
  void yaml_syntax_error(const std::string& text, const YAML::Exception& e) {
    // yaml-cpp's mark at the end of the input has the right offset but line and column 0.
    YAML::Mark mark = e.mark;
    if (mark.line == 0 && mark.column == 0 && mark.pos > 0 && static_cast<std::size_t>(mark.pos) <= text.size()) {
      mark.line = static_cast<int>(std::count(text.begin(), text.begin() + mark.pos, '\n'));
      mark.column = static_cast<int>(mark.pos - (text.rfind('\n', mark.pos == 0 ? 0 : mark.pos - 1) + 1));
      if (mark.line == 0) mark.column = mark.pos;
    }
    SourceLoc at = mark_loc(mark);
    if (at.line == 0) at = SourceLoc{display_, 1, 1};
    std::string message = "invalid YAML: " + e.msg;
    std::string hint = "check indentation, colons, quotes and brackets near this point";
    const std::string noticed = " (noticed at " + std::to_string(at.line) + ":" + std::to_string(at.col) + ")";
    std::vector<std::string_view> lines;  // the file's lines, to look around the mark
    for (std::size_t start = 0; start <= text.size();) {
      std::size_t end = text.find('\n', start);
      if (end == std::string::npos) end = text.size();
      lines.emplace_back(text.data() + start, end - start);
      start = end + 1;
    }
    auto indent_of = [](std::string_view l) { return l.find_first_not_of(" \t"); };
    const std::size_t line = mark.is_null() ? 0 : static_cast<std::size_t>(mark.line);
    if (e.msg.find("flow not found") != std::string::npos) {
      // yaml-cpp notices an unclosed '[' or '{' only where the file ends or the next block
      // starts; the bracket itself is what to fix.
      if (auto open = unclosed_flow(text, mark.pos >= 0 ? static_cast<std::size_t>(mark.pos) : text.size())) {
        message += ": the '" + std::string(1, text[open->pos]) + "' here is never closed" + noticed;
        at = SourceLoc{display_, open->line + 1, open->col + 1};
        hint = std::string("close it with '") + (text[open->pos] == '[' ? ']' : '}') + "'";
      }
    } else if (e.msg.find("illegal flow end") != std::string::npos) {
      hint = "this ']' or '}' closes nothing, or closes a bracket of the other kind: match each '[' with ']' and '{' with '}'";
    } else if (e.msg.find("illegal map value") != std::string::npos && line > 0 && line < lines.size()) {
      // "key value" without ':' on the line above makes that line and this key one plain scalar.
      std::size_t prev = line - 1;
      while (prev > 0 && (indent_of(lines[prev]) == std::string_view::npos || lines[prev][indent_of(lines[prev])] == '#'))
        --prev;
      std::string_view above = lines[prev];
      const std::size_t indent = indent_of(above);
      if (indent != std::string_view::npos && indent == indent_of(lines[line]) && above.find(':') == std::string_view::npos &&
          above[indent] != '-' && above[indent] != '#') {
        std::string_view content = above.substr(indent);
        if (content.size() > 40) content = content.substr(0, 40);
        message += ": missing ':' after the key in '" + std::string(content) + "'?" + noticed;
        at = SourceLoc{display_, static_cast<int>(prev) + 1, static_cast<int>(indent) + 1};
        hint = "write 'key: value', with a space after the ':'";
      } else {
        hint = "a ':' appears where no key may start: check for a missing ':' above, or quote text that holds ': '";
      }
    } else if (line < lines.size() && indent_of(lines[line]) != std::string_view::npos &&
               lines[line].substr(0, indent_of(lines[line])).find('\t') != std::string_view::npos) {
      message += ": this line is indented with a tab";
      at = SourceLoc{display_, static_cast<int>(line) + 1, 1};
      hint = "YAML indents with spaces only: replace the tab with spaces";
    } else if (e.msg.find("end of map not found") != std::string::npos ||
               e.msg.find("end of sequence not found") != std::string::npos) {
      hint = "check the indentation here: the keys of one mapping (and the '- ' of one list) must line up";
    }
    error(at, message, hint);
  }
  /// The node's location; `fallback` (usually its key's) for an empty value, whose mark
  /// yaml-cpp puts on the next token, or none at the end of the file.
  SourceLoc loc_near(const YAML::Node& n, const SourceLoc& fallback) const {
    const YAML::Mark m = n.Mark();
    if (m.is_null() || m.pos < 0) return fallback;
    if (n.IsNull()) {  // only a written '~' or 'null' is where its mark says
      std::string_view at = std::string_view(text_).substr(std::min<std::size_t>(static_cast<std::size_t>(m.pos), text_.size()));
      bool written = at.substr(0, 1) == "~" || at.substr(0, 4) == "null" || at.substr(0, 4) == "Null" || at.substr(0, 4) == "NULL";
      if (!written) return fallback;
    }
    return loc_of(n);
  }
  void error(SourceLoc loc, std::string message, std::string hint = {}) {
    diags_.push_back(Diagnostic{std::move(loc), std::move(message), std::move(hint)});
  }

  // Keys of a mapping with duplicates reported; returns (key, value) pairs in file order.
  // `what` names a key ("parameter"), `owner` where it is ("of node 'sim'"), for messages.
  std::vector<std::pair<YAML::Node, YAML::Node>> entries(const YAML::Node& map, const std::string& what,
                                                         const std::string& owner = {}) {
    std::vector<std::pair<YAML::Node, YAML::Node>> out;
    std::map<std::string, SourceLoc> seen;
    const std::string where = owner.empty() ? "" : " " + owner;
    for (auto it = map.begin(); it != map.end(); ++it) {
      // Copies: yaml-cpp's iterator yields a temporary pair, so a reference to
      // it->first dangles after this statement (found by the fuzzer, under ASan).
      const YAML::Node key = it->first;
      const YAML::Node value = it->second;
      if (!key.IsScalar()) {
        error(loc_near(key, loc_near(value, loc_of(map))),
              "a " + what + where + " must be named by text, got " + describe(key),
              "write the name as plain text followed by ': ' (quote it if it is 'null' or '~')");
        continue;
      }
      auto [pos, inserted] = seen.emplace(key.Scalar(), loc_of(key));
      if (!inserted) {
        error(loc_of(key), "duplicate " + what + " '" + key.Scalar() + "'" + where + " (first defined at " +
                               pos->second.str() + ")",
              "each name may appear once: remove one or rename it");
        continue;
      }
      out.emplace_back(key, value);
    }
    return out;
  }

  void read_top_level(const YAML::Node& root, GraphIR& g) {
    static const std::vector<std::string> known = {"spillway", "description", "nodes", "outputs", "frames", "cache"};
    // A default-constructed YAML::Node is a defined null, not "absent": presence is tracked apart.
    YAML::Node version, nodes, outputs;
    bool has_version = false, has_nodes = false, has_outputs = false;
    SourceLoc version_key_loc, nodes_key_loc;
    const SourceLoc file_start = loc_near(root, SourceLoc{display_, 1, 1});  // the first key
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
    raw_outputs_ = outputs;
    has_outputs_ = has_outputs;
  }

  // Graph-level cache policy: `cache: {per_frame: memory}` keeps every per-frame stage out of
  // the disk cache (a node's own `cache:` still wins).
  void read_graph_cache(const YAML::Node& key, const YAML::Node& value) {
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
      if (v.IsScalar() && v.Scalar() == "disk") per_frame_cache_ = CachePolicy::Disk;
      else if (v.IsScalar() && v.Scalar() == "memory") per_frame_cache_ = CachePolicy::Memory;
      else error(loc_near(v, loc_of(k)), "'per_frame' must be 'disk' or 'memory', got " + describe(v), hint);
    }
  }

  void read_node(const YAML::Node& key, const YAML::Node& value, GraphIR& g) {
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
        if (v.IsScalar() && v.Scalar() == "disk") explicit_cache_.insert(n.name), n.cache = CachePolicy::Disk;
        else if (v.IsScalar() && v.Scalar() == "memory") explicit_cache_.insert(n.name), n.cache = CachePolicy::Memory;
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
    if (!reg->spec.disk_cache && !explicit_cache_.count(n.name)) n.cache = CachePolicy::Memory;
    read_params(n, params);
    read_inputs_raw(n, inputs);
    g.nodes.push_back(std::move(n));
    g.index.emplace(g.nodes.back().name, g.nodes.size() - 1);
  }

  // A node's `frames:` key: one span ("0:299:50", "150") or a list of them.
  void read_node_frames(NodeIR& n, const YAML::Node& key, const YAML::Node& v) {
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
    frames_loc_[n.name] = loc_of(key);
  }

  std::vector<std::string> param_names(const NodeSpec& spec) const {
    std::vector<std::string> names;
    for (const auto& p : spec.params) names.push_back(p.name);
    return names;
  }

  // What to write instead, e.g. "give a float in [-1000, 1000], in m".
  static std::string param_hint(const ParamSpec& spec) {
    if (spec.type == ParamType::Enum) return "choose one of: " + quoted_list(spec.choices);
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
  std::optional<ParamValue> convert(const NodeIR& n, const ParamSpec& spec, const YAML::Node& v, SourceLoc loc) {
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

  void read_params(NodeIR& n, const YAML::Node& params) {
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
          param_value_locs_[n.name + "." + name] = value_loc;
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
      if (!inputs.IsNull()) {
        error(loc_of(inputs), "'inputs' of node '" + n.name + "' must be a mapping of port: node.port, got " + describe(inputs),
              "write e.g. 'inputs: {" + (n.spec->inputs.empty() ? std::string("port") : n.spec->inputs[0].name) +
                  ": node.port}'" + (n.spec->inputs.empty() ? "; this node type has no inputs" : ""));
        nodes_with_input_errors_.insert(n.name);
      }
      return;
    }
    for (const auto& [k, v] : entries(inputs, "input", "of node '" + n.name + "'")) {
      if (!v.IsScalar() || v.IsNull()) {
        error(loc_near(v, loc_of(k)), "input '" + k.Scalar() + "' of node '" + n.name + "' must be 'node.port', got " + describe(v),
              "connect one output per input port, e.g. '" + k.Scalar() + ": source.out'");
        nodes_with_input_errors_.insert(n.name);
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
        error(loc, "override value '" + value_text + "' is not valid YAML: " + e.msg,
              "VALUE is YAML: 0.5, true, [0, 1, 0], or \"text\" in quotes (quote the whole --set for the shell)");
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
            "add '" + param + ": VALUE' under its 'params:' (" + std::string(to_string(spec->type)) +
                (spec->units.empty() || spec->units == "1" ? "" : ", in " + spec->units) +
                (spec->doc.empty() ? "" : ": " + spec->doc) + ")");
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
        nodes_with_input_errors_.insert(n.name);
        continue;
      }
      auto dot = raw.source_text.rfind('.');
      if (dot == std::string::npos || dot == 0 || dot + 1 == raw.source_text.size()) {
        std::string hint = "write 'NODE.PORT', e.g. 'base.out'";
        if (auto named = g.find(raw.source_text); named && !g.nodes[*named].spec->outputs.empty())
          hint = "name one of its output ports: '" + raw.source_text + "." + g.nodes[*named].spec->outputs[0].name + "'";
        error(raw.loc, "input '" + raw.port + "' of node '" + n.name + "' must name 'node.port', got '" +
                           raw.source_text + "'",
              hint);
        nodes_with_input_errors_.insert(n.name);
        continue;
      }
      std::string src_name = raw.source_text.substr(0, dot), src_port = raw.source_text.substr(dot + 1);
      auto src = g.find(src_name);
      if (!src) {
        error(raw.loc, "input '" + raw.port + "' of node '" + n.name + "' names unknown node '" + src_name + "'",
              suggestion(src_name, names, "nodes"));
        nodes_with_input_errors_.insert(n.name);
        continue;
      }
      const NodeIR& s = g.nodes[*src];
      const PortSpec* out = s.spec->find_output(src_port);
      if (!out) {
        std::vector<std::string> ports;
        for (const auto& p : s.spec->outputs) ports.push_back(p.name);
        error(raw.loc, "node '" + src_name + "' (" + s.type + ") has no output port '" + src_port + "'",
              suggestion(src_port, ports, "output ports"));
        nodes_with_input_errors_.insert(n.name);
        continue;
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
                                   : ", e.g. " + quoted_list(fitting)));
        nodes_with_input_errors_.insert(n.name);
        continue;
      }
      n.inputs.push_back(InputEdge{raw.port, *src, src_port, raw.loc});
    }
    // A node whose inputs already failed above is not also told that they are missing.
    for (auto& n : g.nodes)
      for (const auto& p : n.spec->inputs)
        if (!p.optional && !n.find_input(p.name) && !nodes_with_input_errors_.count(n.name))
          error(n.loc, "node '" + n.name + "' (" + n.type + ") needs input '" + p.name + "' (" + p.type + ")",
                "add 'inputs: {" + p.name + ": NODE.PORT}' with an output of type " + p.type);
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
                    "a node computed once cannot consume per-frame values: feed it from a static node");
          break;
        case FrameMode::PerFrame: n.per_frame = true; break;
        case FrameMode::Inherit: n.per_frame = any_per_frame; break;
      }
      if (n.per_frame && per_frame_cache_ && !explicit_cache_.count(n.name)) n.cache = *per_frame_cache_;
      // Frame selections: its own and those of its per-frame sources (a node cannot be
      // computed for a frame its inputs are not).
      n.frame_filters.clear();
      if (n.frame_selection && !n.per_frame)
        error(frames_loc_.at(n.name), "node '" + n.name + "' (" + n.type + ") is computed once, so it cannot select frames",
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

    // Paths resolve against the graph's folder; input files must exist.
    for (auto& n : g.nodes)
      for (auto& [name, entry] : n.params) {
        const ParamSpec* spec = n.spec->find_param(name);
        if (spec->type != ParamType::InputFile && spec->type != ParamType::OutputPath) continue;
        const std::string written = std::get<std::string>(entry.value);
        // An optional input file's "" default: no file (a written "" failed its check above).
        if (written.empty() && spec->type == ParamType::InputFile) continue;
        std::filesystem::path p = written;
        if (p.is_relative()) p = g.base_dir / p;
        p = p.lexically_normal();
        entry.value = p.string();
        std::error_code ec;
        if (spec->type == ParamType::InputFile && !std::filesystem::is_regular_file(p, ec)) {
          auto at = param_value_locs_.find(n.name + "." + name);
          error(entry.overridden || at == param_value_locs_.end() ? entry.loc : at->second,
                "parameter '" + name + "' of node '" + n.name + "' (" + n.type + "): input file '" + written +
                    "' not found" + (written == p.string() ? "" : " (looked for '" + p.string() + "')"),
                "relative paths are relative to the graph file's folder, " + g.base_dir.string());
        }
      }

    // The nodes' own checks across parameters and wiring.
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

    // Outputs.
    if (has_outputs_) {
      const std::string hint = "list what to compute: 'outputs: [node, node.port]'";
      if (raw_outputs_.IsScalar()) {
        add_output(g, raw_outputs_.Scalar(), loc_of(raw_outputs_));
      } else if (raw_outputs_.IsSequence()) {
        for (std::size_t i = 0; i < raw_outputs_.size(); ++i) {
          const YAML::Node item = raw_outputs_[i];
          if (!item.IsScalar())
            error(loc_near(item, loc_of(raw_outputs_)), "an output must be 'node' or 'node.port', got " + describe(item), hint);
          else add_output(g, item.Scalar(), loc_of(item));
        }
      } else if (!raw_outputs_.IsNull()) {
        error(loc_of(raw_outputs_), "'outputs' must be a list of 'node' or 'node.port', got " + describe(raw_outputs_), hint);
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
  std::string text_;  ///< the file's text, to look at what a mark points to
  const Registry& registry_;
  std::vector<Diagnostic> diags_;
  std::vector<std::pair<std::string, std::string>> missing_params_;
  std::vector<RawInput> raw_inputs_;
  std::map<std::string, SourceLoc> input_key_locs_;
  std::map<std::string, SourceLoc> param_value_locs_;  ///< "node.param" -> where its value is written
  std::set<std::string> nodes_with_input_errors_;
  YAML::Node raw_outputs_;
  bool has_outputs_ = false;
  std::optional<CachePolicy> per_frame_cache_;
  std::map<std::string, SourceLoc> frames_loc_;  ///< where each node's `frames:` key is
  std::set<std::string> explicit_cache_;  ///< nodes with their own `cache:`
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
    throw GraphError({Diagnostic{loc, std::string(loc.file.rfind("--target", 0) == 0 ? "target" : "output") +
                                          " names unknown node '" + node + "'",
                                 suggestion(node, names, "nodes")}});
  if (!port.empty() && !g.nodes[*idx].spec->find_output(port)) {
    std::vector<std::string> ports;
    for (const auto& p : g.nodes[*idx].spec->outputs) ports.push_back(p.name);
    throw GraphError({Diagnostic{loc, "node '" + node + "' (" + g.nodes[*idx].type + ") has no output port '" + port + "'",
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
