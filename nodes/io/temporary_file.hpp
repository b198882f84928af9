// The Writer's temporary files: named beside their target so that the rename over it is atomic,
// short enough for any legal target name, and reclaimed when a killed run left them behind.
//
//   .NAME.tmp-PID-HEX            NAME the target's file name, PID the writing process, HEX random
//   .PREFIX~HASH.tmp-PID-HEX     when that would be longer than a file name may be (NAME_MAX):
//                                PREFIX the start of NAME, HASH 16 hex digits of the whole NAME
#pragma once

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>

#include "spillway/hash.hpp"

namespace spillway::io {

/// The longest file name in `dir` (255 bytes on the usual Linux file systems).
inline std::size_t name_max(const std::filesystem::path& dir) {
  const long n = ::pathconf(dir.empty() ? "." : dir.c_str(), _PC_NAME_MAX);
  return n > 0 ? static_cast<std::size_t>(n) : 255;
}

/// The temporary's name for target file name `name`, by process `pid`, with random part `random`
/// (hex), at most `max_length` bytes long.
inline std::string temporary_file_name(const std::string& name, long pid, const std::string& random,
                                  std::size_t max_length) {
  const std::string tail = ".tmp-" + std::to_string(pid) + "-" + random;
  std::string full = "." + name + tail;
  if (full.size() <= max_length) return full;
  // A legal name near the limit: keep its start (for a reader of the folder) and a hash of it all.
  const std::string hash = Hasher().str(name).hex().substr(0, 16);
  const std::size_t room = max_length > tail.size() + hash.size() + 2 ? max_length - tail.size() - hash.size() - 2 : 0;
  return "." + name.substr(0, room) + "~" + hash + tail;
}

/// The process that wrote `name`, if `name` has the form of temporary_file_name's names; else nullopt.
inline std::optional<long> temporary_owner(std::string_view name) {
  const std::size_t at = name.rfind(".tmp-");
  if (name.size() < 2 || name[0] != '.' || at == std::string_view::npos || at < 2) return std::nullopt;
  const std::string_view rest = name.substr(at + 5);  // PID-HEX
  const std::size_t dash = rest.find('-');
  if (dash == 0 || dash == std::string_view::npos || dash > 10) return std::nullopt;
  const std::string_view pid = rest.substr(0, dash), random = rest.substr(dash + 1);
  if (random.empty() || random.size() > 16) return std::nullopt;
  for (char c : pid)
    if (c < '0' || c > '9') return std::nullopt;
  for (char c : random)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return std::nullopt;
  return std::stol(std::string(pid));
}

/// Removes the temporaries in `dir` that a killed run left: files of temporary_file_name's form whose
/// process is not alive on this machine and which nobody modified for `min_age` (a process of
/// another machine writing into a shared folder keeps its file fresh). Nothing else is touched.
inline void reclaim_stale_temporaries(const std::filesystem::path& dir,
                                      std::chrono::seconds min_age = std::chrono::seconds(60)) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto now = fs::file_time_type::clock::now();
  for (fs::directory_iterator it(dir.empty() ? "." : dir, ec), end; !ec && it != end; it.increment(ec)) {
    const auto owner = temporary_owner(it->path().filename().string());
    if (!owner || *owner == ::getpid() || !it->is_regular_file(ec) || it->is_symlink(ec)) continue;
    if (::kill(static_cast<pid_t>(*owner), 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to tell
    const auto modified = fs::last_write_time(it->path(), ec);
    if (!ec && now - modified >= min_age) fs::remove(it->path(), ec);
  }
}

/// reclaim_stale_temporaries, once per folder and process: the first write into a folder pays
/// for one listing of it, later writes (the other frames) nothing.
inline void reclaim_once(const std::filesystem::path& dir) {
  static std::mutex mutex;
  static std::set<std::filesystem::path> done;
  {
    std::lock_guard lock(mutex);
    if (!done.insert(dir).second) return;
  }
  reclaim_stale_temporaries(dir);
}

}  // namespace spillway::io
