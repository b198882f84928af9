// JSON text of values that may hold paths and messages. A path on Linux is a string of bytes,
// not necessarily UTF-8 (a Latin-1 folder name, a byte 0xff), and JSON text must be UTF-8:
// nlohmann-json refuses to write such a string (type_error 316), which lost the report and the
// cache entry of a run whose files were already written. Here every byte that is not part of a
// valid UTF-8 sequence is written as the four characters \xHH instead (docs/formats.md), so the
// text is always written and a reader still sees which byte it was.
// Public for the program's own JSON (the sweep table, runner/sweep.cpp); core's sources include it
// through core/src/json_text.hpp.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace spillway::detail {

/// The length of the valid UTF-8 sequence starting at s[i], or 0 if none starts there
/// (the rules of RFC 3629: no overlong forms, no surrogates, nothing above U+10FFFF).
inline std::size_t utf8_sequence_length(std::string_view s, std::size_t i) {
  const auto at = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = at(i);
  if (c < 0x80) return 1;
  std::size_t n = 0;
  unsigned char lo = 0x80, hi = 0xBF;  // the range of the second byte
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (i + n > s.size() || at(i + 1) < lo || at(i + 1) > hi) return 0;
  for (std::size_t k = 2; k < n; ++k)
    if ((at(i + k) & 0xC0) != 0x80) return 0;
  return n;
}

/// `text` with every byte that is not part of valid UTF-8 written as "\xHH" (lower-case hex).
inline std::string escape_non_utf8(std::string_view text) {
  static const char* const kHex = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t n = utf8_sequence_length(text, i);
    if (n == 0) {
      const auto b = static_cast<unsigned char>(text[i]);
      out += "\\x";
      out += kHex[b >> 4];
      out += kHex[b & 0xF];
      ++i;
    } else {
      out.append(text.substr(i, n));
      i += n;
    }
  }
  return out;
}

/// `j` with escape_non_utf8 applied to every string and object key.
inline nlohmann::json escaped_json(const nlohmann::json& j) {
  if (j.is_string()) return escape_non_utf8(j.get_ref<const std::string&>());
  if (j.is_array()) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& v : j) out.push_back(escaped_json(v));
    return out;
  }
  if (j.is_object()) {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& [k, v] : j.items()) out[escape_non_utf8(k)] = escaped_json(v);
    return out;
  }
  return j;
}

/// j.dump(indent), escaping what is not UTF-8 rather than throwing. The copy is only made
/// when needed: nearly every document is UTF-8 already.
inline std::string dump_json(const nlohmann::json& j, int indent = -1) {
  try {
    return j.dump(indent);
  } catch (const nlohmann::json::type_error& e) {
    if (e.id != 316) throw;
    return escaped_json(j).dump(indent);
  }
}

}  // namespace spillway::detail
