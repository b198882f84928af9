// Numbers in messages, shared by the nodes (e.g. the memory guards' estimates).
#pragma once

#include <sstream>
#include <string>

namespace spillway::nodes {

/// Bytes as megabytes: "12.34 MB" below 10 MB, "123 MB" above.
inline std::string megabytes(double bytes) {
  std::ostringstream s;
  s.precision(bytes < 1e7 ? 2 : 0);
  s << std::fixed << bytes / (1024.0 * 1024.0) << " MB";
  return s.str();
}

/// A number as the default stream formats it (6 significant digits).
inline std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace spillway::nodes
