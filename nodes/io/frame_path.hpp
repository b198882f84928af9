// Frame-numbered output paths, shared by every node that writes files.
//
// Patterns understood in a path:
//   {frame}      the frame number as is                     12 -> "12"
//   {frame:0Nd}  zero-padded to N characters (printf %0Nd)  12 -> "0012" for {frame:04d}
//   #...#        a run of N '#', zero-padded to N           12 -> "0012" for ####
// A negative frame keeps its sign inside the width, as printf does (-3 -> "-003").
//
// Inline so that writers in any node library can use it without a new link dependency.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace spillway::io {

namespace detail {

inline constexpr std::string_view kFrameOpen = "{frame";
/// Widths beyond this are certainly a typo, and would make absurd file names.
inline constexpr std::size_t kMaxFrameWidth = 32;

/// Parses a `{frame...}` token at `pos`. Returns its length and sets `width`
/// (0: no padding); throws std::invalid_argument on a malformed token, because
/// leaving it in the file name would silently write every frame to one file.
inline std::size_t parse_frame_token(const std::string& pattern, std::size_t pos, std::size_t& width) {
  const std::size_t close = pattern.find('}', pos);
  if (close == std::string::npos) {
    throw std::invalid_argument("unterminated frame pattern in '" + pattern + "'");
  }
  const std::string_view token(pattern.data() + pos, close - pos + 1);
  width = 0;
  if (token == "{frame}") return token.size();
  // The only other form is {frame:0Nd}.
  const std::string_view spec = token.substr(kFrameOpen.size(), token.size() - kFrameOpen.size() - 1);
  const bool well_formed = spec.size() >= 4 && spec[0] == ':' && spec[1] == '0' && spec.back() == 'd' &&
                           spec.substr(2, spec.size() - 3).find_first_not_of("0123456789") == std::string_view::npos;
  if (!well_formed) {
    throw std::invalid_argument("unsupported frame pattern '" + std::string(token) + "' in '" + pattern +
                                "' (use {frame}, {frame:04d} or ####)");
  }
  width = static_cast<std::size_t>(std::strtoul(std::string(spec.substr(2, spec.size() - 3)).c_str(), nullptr, 10));
  if (width == 0 || width > kMaxFrameWidth) {
    throw std::invalid_argument("frame pattern '" + std::string(token) + "' has an unusable width");
  }
  return token.size();
}

inline std::string format_frame(std::int64_t frame, std::size_t width) {
  const bool negative = frame < 0;
  // Via unsigned, so that the most negative frame has a magnitude too.
  const std::uint64_t magnitude = negative ? 0 - static_cast<std::uint64_t>(frame) : static_cast<std::uint64_t>(frame);
  std::string digits = std::to_string(magnitude);
  const std::size_t used = digits.size() + (negative ? 1 : 0);
  if (used < width) digits.insert(0, width - used, '0');
  return negative ? "-" + digits : digits;
}

}  // namespace detail

/// Whether `path` holds a frame pattern ({frame}, {frame:0Nd} or a run of '#').
/// A malformed `{frame...}` token counts as a pattern, so that expanding it reports the error.
inline bool has_frame_pattern(const std::string& path) {
  return path.find('#') != std::string::npos || path.find(detail::kFrameOpen) != std::string::npos;
}

/// Replaces every frame pattern in `pattern` by `frame`. Without a frame the
/// pattern is returned unchanged (callers decide whether that is an error).
/// Throws std::invalid_argument on a malformed `{frame...}` token.
inline std::string expand_frame_pattern(const std::string& pattern, std::optional<std::int64_t> frame) {
  std::string out;
  out.reserve(pattern.size() + 8);
  std::size_t i = 0;
  while (i < pattern.size()) {
    if (pattern[i] == '#') {
      std::size_t run = 0;
      while (i + run < pattern.size() && pattern[i + run] == '#') ++run;
      out += frame ? detail::format_frame(*frame, run) : pattern.substr(i, run);
      i += run;
    } else if (pattern.compare(i, detail::kFrameOpen.size(), detail::kFrameOpen) == 0) {
      std::size_t width = 0;
      const std::size_t length = detail::parse_frame_token(pattern, i, width);
      out += frame ? detail::format_frame(*frame, width) : pattern.substr(i, length);
      i += length;
    } else {
      out += pattern[i];
      ++i;
    }
  }
  return out;
}

}  // namespace spillway::io
