// The content-addressed cache: on disk (one folder per entry, HDF5 data plus a
// JSON manifest, published by an atomic rename) and in memory (a byte-budgeted LRU).
//
// Layout: <cache_dir>/<NodeType>/<key>/{data.h5, manifest.json}, and per node type a frame
// index <cache_dir>/<NodeType>/.frames (docs/formats.md).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <list>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "spillway/value.hpp"

namespace spillway {

/// 2: every stored value is finite (checked when computed); entries of format 1 are recomputed.
inline constexpr int kCacheFormatVersion = 2;

enum class CacheMode {
  Auto,      ///< read hits, write misses
  ReadOnly,  ///< read hits, never write
  Refresh,   ///< ignore what is there, write fresh entries
  Off,       ///< neither read nor write the disk cache
};
std::optional<CacheMode> parse_cache_mode(const std::string& text);
const char* to_string(CacheMode mode);

using Outputs = std::map<std::string, ValuePtr>;

/// What the manifest of an entry records.
struct EntryManifest {
  int format = kCacheFormatVersion;
  std::string key;
  std::string node_type;
  std::string node_version;
  std::string node_name;            ///< the graph's name for the node when it was computed
  std::optional<std::int64_t> frame;
  std::string params_json;          ///< {"name": value, ...} of every parameter
  std::map<std::string, std::string> inputs;   ///< port -> key of the source entry
  std::map<std::string, std::string> outputs;  ///< port -> type name
  std::map<std::string, double> metrics;
  std::vector<std::string> warnings;  ///< the node's warnings when it was computed (repeated on a hit)
  double compute_seconds = 0;
  std::uint64_t bytes = 0;          ///< size of data.h5
  std::string checksum;             ///< XXH3-64 of data.h5
  std::string created;              ///< ISO 8601 UTC
};

struct CacheEntryInfo {
  std::filesystem::path dir;
  EntryManifest manifest;
  std::uint64_t disk_bytes = 0;
  std::filesystem::file_time_type last_used;
};

class DiskCache {
 public:
  DiskCache(std::filesystem::path dir, CacheMode mode);
  const std::filesystem::path& dir() const { return dir_; }
  CacheMode mode() const { return mode_; }
  bool reads() const { return mode_ == CacheMode::Auto || mode_ == CacheMode::ReadOnly; }
  bool writes() const { return mode_ == CacheMode::Auto || mode_ == CacheMode::Refresh; }

  /// Cheap check: the entry exists and its manifest is readable, of this format, for this
  /// key, and data.h5 has the recorded size. The checksum is verified by load().
  /// Returns the manifest, or nullopt with `why` set when an entry exists but is unusable.
  std::optional<EntryManifest> probe(const std::string& node_type, const std::string& key, std::string* why) const;
  /// probe() plus the checksum of the data file (or its verification stamp, below).
  bool verified(const std::string& node_type, const std::string& key) const;
  /// probe() plus the checksum of the whole data file, whatever its stamp says; stamps it when it
  /// matches (where the mode writes). False with `why` set when the entry is unusable.
  bool verify(const std::string& node_type, const std::string& key, std::string* why) const;
  /// Full load with checksum verification; nullopt with `why` set if the entry is unusable.
  /// The checksum is read from data.h5 once per file: a stamp beside it (data.h5.verified, written
  /// where the mode writes) records the file's device, inode, size and change times with the
  /// checksum it had, and a later load of the file with those unchanged trusts it
  /// (core/src/cache_stamp.hpp).
  /// `touch`: mark the entry used (for gc's least-recently-used order).
  std::optional<Outputs> load(const std::string& node_type, const std::string& key, EntryManifest* manifest,
                              std::string* why, bool touch = true) const;
  /// Writes an entry atomically. If another process published the same key first, keeps theirs;
  /// an unusable entry already there is moved aside and replaced.
  void store(EntryManifest manifest, const Outputs& outputs) const;

  /// What frame each entry of `node_type` holds, as its type's frame index (`.frames`) records
  /// it: calls `fn(key, frame)` for every line that checks out (frame nullopt: an entry of no
  /// frame), in file order; a line that does not (torn by a crash or a full disk, edited) is
  /// skipped. The index is a shortcut past the manifests, not the truth: a line may name an entry
  /// since removed, and an entry may have no line (stored by an older version, or a crash between
  /// its publication and its line), so a reader looks at the folder and reads the manifests of
  /// the entries without a line. No index, or an unreadable one, is no line.
  void read_frame_index(const std::string& node_type,
                        const std::function<void(std::string_view key, std::optional<std::int64_t> frame)>& fn) const;
  /// Appends the lines of `entries` (key, frame) to the frame index of `node_type`, each line
  /// within one O_APPEND write, so that concurrent runs interleave whole lines. Nothing where the
  /// mode does not write (`--cache read-only`); failures are ignored (an entry without a line
  /// costs a reader its manifest).
  void append_frame_index(const std::string& node_type,
                          const std::vector<std::pair<std::string, std::optional<std::int64_t>>>& entries) const;

  /// Every valid-looking entry, oldest use first.
  std::vector<CacheEntryInfo> list() const;
  /// Removes least recently used entries until the total is at most `max_bytes`; returns bytes freed.
  /// gc and clear rewrite each node type's frame index from the entries that remain.
  std::uint64_t gc(std::uint64_t max_bytes) const;
  /// Removes every entry; returns their count.
  std::size_t clear() const;
  /// Removes temporary folders left by processes that were killed (older than `min_age`).
  void remove_stale_temporaries(std::chrono::seconds min_age) const;

  std::filesystem::path entry_dir(const std::string& node_type, const std::string& key) const;

  /// While held, no other holder computes an item of the same key: processes sharing the
  /// cache folder (the ranks of a distributed run, the points of a distributed sweep, two
  /// runs at once) take a claim before computing an item they will store. An advisory lock
  /// (flock) on one of 4096 files in `.claims/` picked by the key, released when the claim
  /// goes out of scope or its process dies. A holder never waits for a second claim. Having
  /// taken it, a holder looks in the cache again before computing: another process may have
  /// published the entry since this one planned (waiting for it or not).
  class Claim {
   public:
    Claim() = default;
    Claim(Claim&& o) noexcept : fd_(o.fd_), waited_(o.waited_) { o.fd_ = -1; }
    Claim& operator=(Claim&& o) noexcept {
      std::swap(fd_, o.fd_);
      std::swap(waited_, o.waited_);
      return *this;
    }
    Claim(const Claim&) = delete;
    Claim& operator=(const Claim&) = delete;
    ~Claim();
    /// Whether another holder had it first (so the entry may now be in the cache).
    bool waited() const { return waited_; }

   private:
    friend class DiskCache;
    int fd_ = -1;
    bool waited_ = false;
  };
  /// Waits while another holder has the claim on `key` (as long as that holder lives; Ctrl-C
  /// ends the wait). A claim that cannot be taken (e.g. a read-only folder), or a wait ended
  /// by Ctrl-C, is an empty Claim: computing goes on unguarded, or stops at its first check.
  Claim claim(const std::string& key) const;

 private:
  std::filesystem::path dir_;
  CacheMode mode_;
};

/// Outputs with what was recorded when they were computed.
struct Recorded {
  Outputs outputs;
  std::map<std::string, double> metrics;
  double compute_seconds = 0;
};

/// In-memory store of recent outputs by key, evicting least recently used past a byte budget.
/// Thread-safe. Shared by consecutive runs in one process (e.g. the points of a sweep).
class MemoryStore {
 public:
  explicit MemoryStore(std::uint64_t budget_bytes) : budget_(budget_bytes) {}
  std::optional<Recorded> get(const std::string& key);
  bool contains(const std::string& key) const;
  void put(const std::string& key, Recorded recorded);
  std::uint64_t bytes() const;
  std::uint64_t budget() const { return budget_; }

 private:
  struct Item {
    std::string key;
    Recorded recorded;
    std::uint64_t bytes;
  };
  mutable std::mutex mutex_;
  std::list<Item> lru_;  // front: most recent
  std::unordered_map<std::string, std::list<Item>::iterator> index_;
  std::uint64_t budget_;
  std::uint64_t used_ = 0;
};

/// Parses sizes like "500M", "2G", "1024" (bytes).
std::optional<std::uint64_t> parse_size(const std::string& text);
std::string format_bytes(std::uint64_t bytes);

}  // namespace spillway
