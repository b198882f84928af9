// The temporaries of the nodes that write files outside the cache (the Writer, FileSeries, Movie):
// named beside their target so that the rename over it is atomic, short enough for any legal target
// name, removed by a second Ctrl-C (spillway/exit_cleanup.hpp), and reclaimed when a killed run left
// them behind. One class for all, so that none of them forgets a step.
//
//   .NAME.tmp-PID-HEX            NAME the target's file name, PID the writing process, HEX random
//   .PREFIX~HASH.tmp-PID-HEX     when that would be longer than a file name may be (NAME_MAX):
//                                PREFIX the start of NAME, HASH 16 hex digits of the whole NAME
#pragma once

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <string_view>

#include "spillway/exit_cleanup.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"

namespace spillway::nodes {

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

/// The temporary's name for `target`: unique per process (pid) and per call (random), so that
/// parallel frames and concurrent runs into one folder never share one.
inline std::filesystem::path temporary_beside(const std::filesystem::path& target) {
  thread_local std::mt19937_64 generator{std::random_device{}()};
  char hex[17];
  const auto end = std::to_chars(hex, hex + 16, generator(), 16).ptr;
  return target.parent_path() / temporary_file_name(target.filename().string(), ::getpid(), std::string(hex, end),
                                                    name_max(target.parent_path()));
}

/// A file written to a temporary beside `target` and renamed over it: removed unless committed,
/// also by a second Ctrl-C, and what a killed run left in the folder is reclaimed first.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::filesystem::path target) : target_(std::move(target)) {
    if (target_.has_parent_path()) std::filesystem::create_directories(target_.parent_path());
    reclaim_once(target_.parent_path());
    temporary_ = temporary_beside(target_);
    slot_ = exit_cleanup::track(temporary_);
  }
  ~AtomicOutput() {
    if (!committed_) {
      std::error_code ignored;
      std::filesystem::remove(temporary_, ignored);
    }
    exit_cleanup::untrack(slot_);
  }
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const std::filesystem::path& temporary() const { return temporary_; }

  /// Renames the temporary over the target; the last chance to honour Ctrl-C.
  void commit(const ComputeContext& ctx) {
    ctx.check_cancelled();
    std::filesystem::rename(temporary_, target_);
    committed_ = true;
  }

 private:
  std::filesystem::path target_;
  std::filesystem::path temporary_;
  bool committed_ = false;
  int slot_ = -1;
};

}  // namespace spillway::nodes
