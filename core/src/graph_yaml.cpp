// Reading YAML text into positioned nodes: the YAML 1.2 scalar resolver, how a value is
// shown in messages, and where a syntax error most likely is (the error heuristics).
#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string_view>

#include "graph_loader.hpp"

namespace spillway::detail {

std::string quoted_list(const std::vector<std::string>& names) {
  // At most 20 names: a hint under every error of a graph with thousands of nodes must not list them all.
  constexpr std::size_t kMost = 20;
  std::string s;
  for (std::size_t i = 0; i < names.size() && i < kMost; ++i) s += (s.empty() ? "" : ", ") + names[i];
  if (names.size() > kMost) s += " and " + std::to_string(names.size() - kMost) + " more";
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

namespace {

// strtod, not std::stod (which throws on overflow, underflow and even denormals): the
// caller reports a number that does not fit, with the number as written.
void parse_double(const std::string& s, ScalarInfo& info) {
  errno = 0;
  info.d = std::strtod(s.c_str(), nullptr);
  info.out_of_range = errno == ERANGE && (info.d == 0 || std::isinf(info.d));
}

}  // namespace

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

namespace {

struct TextPos {
  std::size_t pos;
  int line, col;  ///< 0-based, like yaml-cpp's marks
};

/// The flow brackets ('[' and '{') of a text: those still open at some offset, and the deepest
/// run of them (its outermost bracket and its depth); and the quote still open there, if any.
struct FlowScan {
  std::vector<TextPos> open;
  std::optional<TextPos> deepest_outer;
  std::size_t deepest = 0;
  std::optional<TextPos> open_quote;
};

// The flow brackets open at offset `until`, skipping quoted text and comments.
FlowScan scan_flow(const std::string& text, std::size_t until) {
  FlowScan scan;
  std::vector<TextPos>& open = scan.open;
  int line = 0, col = 0;
  char quote = 0;
  TextPos quote_start{0, 0, 0};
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
    // A quote opens quoted text only where a value may start: after ':', '[', '{', ',' or at a
    // line's start, and after a '- ' or '? ' (in a-'b' it is a plain letter).
    const bool value_start = std::string_view(":[{,\n").find(prev) != std::string_view::npos ||
                             ((prev == '-' || prev == '?') && blank_before);
    if ((c == '"' || c == '\'') && value_start) {
      quote = c;
      quote_start = TextPos{i, line, col - 1};
    } else if (c == '[' || c == '{') {
      open.push_back(TextPos{i, line, col - 1});
      if (open.size() > scan.deepest) {
        scan.deepest = open.size();
        scan.deepest_outer = open.front();
      }
    } else if ((c == ']' || c == '}') && !open.empty()) {
      open.pop_back();
    }
    if (c != ' ' && c != '\t') prev = c;
  }
  if (quote != 0) scan.open_quote = quote_start;
  return scan;
}

// The last '[' or '{' still open at offset `until`.
std::optional<TextPos> unclosed_flow(const std::string& text, std::size_t until) {
  FlowScan scan = scan_flow(text, until);
  if (scan.open.empty()) return std::nullopt;
  return scan.open.back();
}

/// Records where a document starts and nothing else: enough to tell whether a file holds a second one.
class DocumentStart final : public YAML::EventHandler {
 public:
  std::optional<YAML::Mark> mark;
  void OnDocumentStart(const YAML::Mark& m) override { mark = m; }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t, const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// Whether `root` holds a quoted scalar (a value or a key) that starts at offset `pos`. Iterative:
/// the depth is bounded by the YAML reader's, but a graph's nodes are many.
bool quoted_scalar_at(const YAML::Node& root, std::size_t pos) {
  std::vector<YAML::Node> unvisited{root};
  while (!unvisited.empty()) {
    const YAML::Node n = unvisited.back();
    unvisited.pop_back();
    if (n.IsScalar()) {
      if (n.Tag() == "!" && !n.Mark().is_null() && static_cast<std::size_t>(n.Mark().pos) == pos) return true;
    } else if (n.IsSequence()) {
      for (const auto& item : n) unvisited.push_back(item);
    } else if (n.IsMap()) {
      for (auto it = n.begin(); it != n.end(); ++it) {
        unvisited.push_back(it->first);
        unvisited.push_back(it->second);
      }
    }
  }
  return false;
}

const char* const kUnterminatedQuoteHint =
    "close the quoted text with a matching quote where it ends: quoted text may run on over several lines, so "
    "a missing closing quote takes in all that follows (inside '...' a quote is written '', inside \"...\" as \\\")";

}  // namespace

// yaml-cpp reads the first document only; the rest of a file after '---' (a second graph pasted
// below the first, two files joined) would be ignored without a word.
void Loader::check_one_document(const std::string& text) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  DocumentStart first, second;
  try {
    parser.HandleNextDocument(first);
    if (!parser.HandleNextDocument(second) && !second.mark) return;
  } catch (const YAML::Exception&) {
    if (!second.mark) return;  // the first document parsed once already; a broken second is still a second
  }
  SourceLoc at = mark_loc(*second.mark);
  if (at.line == 0) at = SourceLoc{src_.display, 1, 1};
  const bool dashes = second.mark->pos >= 0 && text.compare(static_cast<std::size_t>(second.mark->pos), 3, "---") == 0;
  error(at,
        std::string("the graph file holds a second YAML document, starting here") + (dashes ? " with '---'" : "") +
            ": a graph file is one document, and all from here on would be ignored",
        "remove the '---' and what follows it, or put the second graph in a file of its own (a '---' before the "
        "graph, on its first line, is allowed)");
}

// yaml-cpp reads a quoted scalar whose closing quote is missing on to the end of the file and
// takes it as one long text: the message was then about that text ("unknown node type 'test.Constant
// params: ...'"), far from the quote.
void Loader::check_quotes_closed(const std::string& text, const YAML::Node& root) {
  const FlowScan scan = scan_flow(text, text.size());
  if (!scan.open_quote || !quoted_scalar_at(root, scan.open_quote->pos)) return;
  const char quote = text[scan.open_quote->pos];
  error(SourceLoc{src_.display, scan.open_quote->line + 1, scan.open_quote->col + 1},
        std::string("unterminated quote: the opening ") + quote + " here is never closed, so the rest of the file "
            "was read as its text",
        kUnterminatedQuoteHint);
}

YAML::Node Loader::parse_yaml(const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    yaml_syntax_error(text, e);
    throw GraphError(diags_);
  }
  check_quotes_closed(text, root);
  if (diags_.empty()) check_one_document(text);
  if (!diags_.empty()) throw GraphError(diags_);
  return root;
}

std::size_t utf8_length(std::string_view s, std::size_t pos) {
  const auto byte = [&](std::size_t k) { return pos + k < s.size() ? static_cast<unsigned char>(s[pos + k]) : 0u; };
  const auto cont = [&](std::size_t k) { return (byte(k) & 0xC0u) == 0x80u; };
  const unsigned c = byte(0);
  if (pos >= s.size()) return 0;
  if (c < 0x80) return 1;
  if (c >= 0xC2 && c <= 0xDF) return cont(1) ? 2 : 0;
  if (c >= 0xE0 && c <= 0xEF) {
    // E0 needs A0.. (no overlong form), ED at most 9F (no surrogate halves).
    const unsigned b = byte(1);
    const bool ok = cont(1) && cont(2) && !(c == 0xE0 && b < 0xA0) && !(c == 0xED && b > 0x9F);
    return ok ? 3 : 0;
  }
  if (c >= 0xF0 && c <= 0xF4) {
    const unsigned b = byte(1);  // F0 needs 90.. (no overlong form), F4 at most 8F (U+10FFFF)
    const bool ok = cont(1) && cont(2) && cont(3) && !(c == 0xF0 && b < 0x90) && !(c == 0xF4 && b > 0x8F);
    return ok ? 4 : 0;
  }
  return 0;
}

std::string escape_for_terminal(std::string_view text) {
  static const char* const hex = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    const std::size_t n = utf8_length(text, i);
    const bool control = n == 1 && ((c < 0x20 && c != '\n' && c != '\t') || c == 0x7F);
    if (n != 0 && !control) {
      out.append(text.substr(i, n));
      i += n;
      continue;
    }
    if (c == 0) out += "\\0";
    else if (c == '\r') out += "\\r";
    else out += std::string("\\x") + hex[c >> 4] + hex[c & 15];
    ++i;
  }
  return out;
}

namespace {

/// A control character's name for messages.
std::string control_name(unsigned char c) {
  if (c == 0) return "NUL";
  if (c == 0x7F) return "DEL";
  if (c == 0x1B) return "ESC";
  return "a control character";
}

}  // namespace

// yaml-cpp passes any bytes through to the strings it makes, so a Latin-1 byte reached messages
// raw and a NUL cut them short: the first byte that is no UTF-8 text is reported where it is.
bool Loader::check_text(const std::string& text) {
  const auto starts = [&](std::string_view bom) { return std::string_view(text).substr(0, bom.size()) == bom; };
  // UTF-16 and UTF-32 with a byte-order mark are YAML too; yaml-cpp converts them.
  if (starts("\xFE\xFF") || starts("\xFF\xFE") || starts(std::string_view("\0\0\xFE\xFF", 4))) return true;
  int line = 1, col = 1;
  std::size_t line_start = 0;
  for (std::size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    const std::size_t n = utf8_length(text, i);
    const bool control = n == 1 && ((c < 0x20 && c != '\n' && c != '\t' && c != '\r') || c == 0x7F);
    if (n != 0 && !control) {
      if (c == '\n') {
        ++line, col = 0;
        line_start = i + 1;
      }
      i += n, ++col;
      continue;
    }
    std::size_t line_end = text.find('\n', i);
    if (line_end == std::string::npos) line_end = text.size();
    std::string_view shown = std::string_view(text).substr(line_start, std::min<std::size_t>(line_end - line_start, 80));
    const std::size_t first = shown.find_first_not_of(" ");
    shown = first == std::string_view::npos ? shown : shown.substr(first);
    const std::string in = " (in '" + escape_for_terminal(shown) + "')";
    const SourceLoc at{src_.display, line, col};
    if (control) {
      error(at, "the graph file holds " + control_name(c) + ", " + escape_for_terminal(text.substr(i, 1)) +
                    ", which YAML does not allow in a file" + in,
            "remove it: a graph file is UTF-8 text (a file saved as UTF-16 without a byte-order mark, or a binary "
            "file, looks like this); inside double quotes a control character is written as an escape such as \\t");
    } else {
      std::size_t end = i + 1;
      while (end < text.size() && end < i + 4 && utf8_length(text, end) == 0) ++end;
      error(at, "the graph file is not valid UTF-8: the bytes " + escape_for_terminal(text.substr(i, end - i)) +
                    " here are no UTF-8 character" + in,
            "save the file as UTF-8 (in Latin-1 or another 8-bit encoding, letters such as 'é' are single bytes "
            "like these), or replace the character");
    }
    return false;
  }
  return true;
}

// yaml-cpp gives up at 500 levels of lists and mappings inside one another (its DepthGuard, which
// keeps its recursive parser on the stack) and says only "bad file".
void Loader::deep_nesting_error(const std::string& text, const YAML::Exception& e) {
  SourceLoc at = mark_loc(e.mark);
  if (at.line == 0) at = SourceLoc{src_.display, 1, 1};
  std::string message = "invalid YAML: lists and mappings are nested too deep here, more than the " +
                        std::to_string(kYamlDepthLimit) + " levels the YAML reader allows";
  // Runaway nesting is usually a run of brackets, and yaml-cpp's mark is then where its scanner had
  // read to, past the run's end: point at the run's outermost bracket.
  const FlowScan scan = scan_flow(text, text.size());
  if (scan.deepest_outer && scan.deepest >= kYamlDepthLimit / 2) {
    at = SourceLoc{src_.display, scan.deepest_outer->line + 1, scan.deepest_outer->col + 1};
    message += " (the '" + std::string(1, text[scan.deepest_outer->pos]) + "' here opens " +
               std::to_string(scan.deepest) + " inside one another)";
  }
  error(at, message,
        "a graph needs a few levels: look for a bracket or '- ' repeated by mistake (or by a generator) and close "
        "each '[' and '{' where its value ends");
}

SourceLoc Loader::mark_loc(const YAML::Mark& m) const {
  if (m.is_null()) return SourceLoc{src_.display, 0, 0};
  return SourceLoc{src_.display, m.line + 1, m.column + 1};
}

// A YAML syntax error, located where the mistake most likely is (yaml-cpp's mark is
// where it noticed), with a hint for the usual causes.
void Loader::yaml_syntax_error(const std::string& text, const YAML::Exception& e) {
  if (dynamic_cast<const YAML::DeepRecursion*>(&e) != nullptr) return deep_nesting_error(text, e);
  // yaml-cpp's mark at the end of the input has the right offset but line and column 0.
  YAML::Mark mark = e.mark;
  if (mark.line == 0 && mark.column == 0 && mark.pos > 0 && static_cast<std::size_t>(mark.pos) <= text.size()) {
    mark.line = static_cast<int>(std::count(text.begin(), text.begin() + mark.pos, '\n'));
    mark.column = static_cast<int>(mark.pos - (text.rfind('\n', mark.pos == 0 ? 0 : mark.pos - 1) + 1));
    if (mark.line == 0) mark.column = mark.pos;
  }
  SourceLoc at = mark_loc(mark);
  if (at.line == 0) at = SourceLoc{src_.display, 1, 1};
  std::string message = "invalid YAML: " + e.msg;
  std::string hint = "check indentation, colons, quotes and brackets near this point";
  const std::string noticed = " (noticed at " + std::to_string(at.line) + ":" + std::to_string(at.col) + ")";
  if (const FlowScan scan = scan_flow(text, text.size()); scan.open_quote) {
    // A quote left open takes in the brackets, colons and document markers after it: yaml-cpp
    // notices only where they stop making sense (or at the end of the file).
    const char quote = text[scan.open_quote->pos];
    error(SourceLoc{src_.display, scan.open_quote->line + 1, scan.open_quote->col + 1},
          std::string("invalid YAML: unterminated quote: the opening ") + quote + " here is never closed (noticed at " +
              std::to_string(at.line) + ":" + std::to_string(at.col) + ": " + e.msg + ")",
          kUnterminatedQuoteHint);
    return;
  }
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
      at = SourceLoc{src_.display, open->line + 1, open->col + 1};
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
      at = SourceLoc{src_.display, static_cast<int>(prev) + 1, static_cast<int>(indent) + 1};
      hint = "write 'key: value', with a space after the ':'";
    } else {
      hint = "a ':' appears where no key may start: check for a missing ':' above, or quote text that holds ': '";
    }
  } else if (line < lines.size() && indent_of(lines[line]) != std::string_view::npos &&
             lines[line].substr(0, indent_of(lines[line])).find('\t') != std::string_view::npos) {
    message += ": this line is indented with a tab";
    at = SourceLoc{src_.display, static_cast<int>(line) + 1, 1};
    hint = "YAML indents with spaces only: replace the tab with spaces";
  } else if (e.msg.find("end of map not found") != std::string::npos ||
             e.msg.find("end of sequence not found") != std::string::npos) {
    hint = "check the indentation here: the keys of one mapping (and the '- ' of one list) must line up";
  }
  error(at, message, hint);
}

/// The node's location; `fallback` (usually its key's) for an empty value, whose mark
/// yaml-cpp puts on the next token, or none at the end of the file.
SourceLoc Loader::loc_near(const YAML::Node& n, const SourceLoc& fallback) const {
  const YAML::Mark m = n.Mark();
  if (m.is_null() || m.pos < 0) return fallback;
  if (n.IsNull()) {  // only a written '~' or 'null' is where its mark says
    std::string_view at = std::string_view(src_.text).substr(std::min<std::size_t>(static_cast<std::size_t>(m.pos), src_.text.size()));
    bool written = at.substr(0, 1) == "~" || at.substr(0, 4) == "null" || at.substr(0, 4) == "Null" || at.substr(0, 4) == "NULL";
    if (!written) return fallback;
  }
  return loc_of(n);
}

void Loader::error(SourceLoc loc, std::string message, std::string hint) {
  diags_.push_back(Diagnostic{std::move(loc), std::move(message), std::move(hint)});
}

// Keys of a mapping with duplicates reported; returns (key, value) pairs in file order.
// `what` names a key ("parameter"), `owner` where it is ("of node 'sim'"), for messages.
std::vector<std::pair<YAML::Node, YAML::Node>> Loader::entries(const YAML::Node& map, const std::string& what,
                                                               const std::string& owner) {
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

}  // namespace spillway::detail
