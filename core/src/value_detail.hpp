// Helpers shared by the value types' implementations (value.cpp, particles.cpp). Internal.
#pragma once

#include <charconv>
#include <cmath>
#include <string>

#include "spillway/h5.hpp"

namespace spillway::detail {

/// The shortest text that reads back to the same double.
inline std::string format_number(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

inline std::string describe_non_finite(double v) {
  if (std::isnan(v)) return "NaN";
  return v > 0 ? "+inf" : "-inf";
}

/// A stored group that does not hold what its type promises: reported as an HDF5
/// error, so the cache treats it like any other unreadable entry.
[[noreturn]] inline void corrupt(const h5::Group& group, const std::string& why) {
  throw h5::Error(group.where() + ": " + why);
}

}  // namespace spillway::detail
