// Helpers for tests that watch a running `spillway` from outside: what /proc says of it (its state,
// CPU time, peak memory so far) and the temporaries it leaves in a folder.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

namespace spillway::testing {

inline bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

/// The files under `root` whose names have a temporary's ".tmp-" in them.
inline std::vector<std::string> temporaries(const std::filesystem::path& root) {
  namespace fs = std::filesystem;
  std::vector<std::string> found;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    if (contains(it->path().filename().string(), ".tmp-")) found.push_back(it->path().string());
  }
  return found;
}

/// The fields of /proc/PID/stat after the process's name, from the state (field 3) on; empty once
/// the process is gone.
inline std::vector<std::string> stat_fields(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t paren = text.rfind(')');  // the name may hold spaces and parentheses
  std::vector<std::string> fields;
  if (paren == std::string::npos || paren + 2 > text.size()) return fields;
  std::istringstream rest(text.substr(paren + 2));
  for (std::string field; rest >> field;) fields.push_back(field);
  return fields;
}

/// The process's state letter ('R', 'S', 'T' when stopped, 'Z' when ended but not waited for), or 0
/// once it is gone.
inline char process_state(pid_t pid) {
  const auto fields = stat_fields(pid);
  return fields.empty() || fields[0].empty() ? 0 : fields[0][0];
}

/// Whether process `pid` has ended (a zombie, not yet waited for) or is gone.
inline bool ended(pid_t pid) {
  const char state = process_state(pid);
  return state == 0 || state == 'Z';
}

/// The CPU seconds the process has used so far; negative once it has ended.
inline double cpu_seconds(pid_t pid) {
  const auto fields = stat_fields(pid);
  if (fields.size() < 13 || fields[0] == "Z") return -1.0;
  // utime and stime are fields 14 and 15 of the line, 11 and 12 from the state.
  return (std::stod(fields[11]) + std::stod(fields[12])) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

/// The process's peak resident memory so far (VmHWM), in KB; 0 if unreadable.
inline long peak_so_far_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  }
  return 0;
}

}  // namespace spillway::testing
