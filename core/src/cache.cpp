#include "spillway/cache.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "cache_stamp.hpp"
#include "json_text.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/progress.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace spillway {

std::optional<CacheMode> parse_cache_mode(const std::string& text) {
  if (text == "auto") return CacheMode::Auto;
  if (text == "read-only") return CacheMode::ReadOnly;
  if (text == "refresh") return CacheMode::Refresh;
  if (text == "off") return CacheMode::Off;
  return std::nullopt;
}

const char* to_string(CacheMode mode) {
  switch (mode) {
    case CacheMode::Auto: return "auto";
    case CacheMode::ReadOnly: return "read-only";
    case CacheMode::Refresh: return "refresh";
    case CacheMode::Off: return "off";
  }
  return "?";
}

namespace {

constexpr const char* kManifest = "manifest.json";
constexpr const char* kData = "data.h5";

std::string unique_suffix() {
  static std::atomic<std::uint64_t> counter{0};
  static const std::uint64_t salt = std::random_device{}();
  return std::to_string(getpid()) + "-" + std::to_string(salt % 100000) + "-" + std::to_string(counter++);
}

json manifest_to_json(const EntryManifest& m) {
  json j;
  j["format"] = m.format;
  j["key"] = m.key;
  j["node_type"] = m.node_type;
  j["node_version"] = m.node_version;
  j["node_name"] = m.node_name;
  j["frame"] = m.frame ? json(*m.frame) : json(nullptr);
  j["params"] = m.params_json.empty() ? json::object() : json::parse(m.params_json);
  j["inputs"] = m.inputs;
  j["outputs"] = m.outputs;
  json metrics = json::object();
  for (const auto& [k, v] : m.metrics) metrics[k] = std::isfinite(v) ? json(v) : json(nullptr);
  j["metrics"] = metrics;
  if (!m.warnings.empty()) j["warnings"] = m.warnings;
  j["compute_seconds"] = m.compute_seconds;
  j["bytes"] = m.bytes;
  j["checksum"] = m.checksum;
  j["created"] = m.created;
  return j;
}

EntryManifest manifest_from_json(const json& j) {
  EntryManifest m;
  m.format = j.at("format").get<int>();
  m.key = j.at("key").get<std::string>();
  m.node_type = j.at("node_type").get<std::string>();
  m.node_version = j.at("node_version").get<std::string>();
  m.node_name = j.value("node_name", "");
  if (!j.at("frame").is_null()) m.frame = j.at("frame").get<std::int64_t>();
  m.params_json = j.at("params").dump();
  m.inputs = j.at("inputs").get<std::map<std::string, std::string>>();
  m.outputs = j.at("outputs").get<std::map<std::string, std::string>>();
  for (const auto& [k, v] : j.at("metrics").items()) m.metrics[k] = v.is_null() ? std::nan("") : v.get<double>();
  if (j.contains("warnings")) m.warnings = j.at("warnings").get<std::vector<std::string>>();
  m.compute_seconds = j.at("compute_seconds").get<double>();
  m.bytes = j.at("bytes").get<std::uint64_t>();
  m.checksum = j.at("checksum").get<std::string>();
  m.created = j.value("created", "");
  return m;
}

std::string now_iso8601() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::optional<EntryManifest> read_manifest(const fs::path& dir, std::string* why) {
  std::ifstream in(dir / kManifest);
  if (!in) {
    if (why) *why = "manifest missing";
    return std::nullopt;
  }
  try {
    json j = json::parse(in);
    return manifest_from_json(j);
  } catch (const std::exception& e) {
    // A corrupt manifest is a miss; the parser quotes what it read, which may be any bytes.
    if (why) *why = "manifest unreadable (" + detail::escape_non_utf8(e.what()) + ")";
    return std::nullopt;
  }
}

// Moves a folder aside under a unique name, then deletes it: a concurrent reader sees
// either the whole entry or none.
void remove_entry_dir(const fs::path& dir) {
  std::error_code ec;
  fs::path trash = dir.parent_path() / (".trash-" + dir.filename().string() + "-" + unique_suffix());
  fs::rename(dir, trash, ec);
  if (!ec) fs::remove_all(trash, ec);
}

/// The process that made folder `name`, if it is an entry in flight (".tmp-KEY-" + unique_suffix())
/// or one being removed (".trash-KEY-" + unique_suffix()); else nullopt.
std::optional<pid_t> folder_owner(const std::string& name) {
  if (!name.starts_with(".tmp-") && !name.starts_with(".trash-")) return std::nullopt;
  // From the end: -PID-SALT-COUNTER, three runs of digits.
  std::size_t end = name.size();
  std::string pid;
  for (int field = 0; field < 3; ++field) {
    const std::size_t dash = name.rfind('-', end - 1);
    if (dash == std::string::npos || dash + 1 == end || end - dash > 21) return std::nullopt;
    const std::string digits = name.substr(dash + 1, end - dash - 1);
    if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return std::nullopt;
    if (field == 2) pid = digits;
    end = dash;
  }
  if (pid.size() > 9) return std::nullopt;
  return static_cast<pid_t>(std::stol(pid));
}

/// The newest modification time of `dir` and the files in it: writing an entry's data file
/// changes the file's time, not the folder's.
fs::file_time_type newest_change(const fs::path& dir, std::error_code& ec) {
  fs::file_time_type newest = fs::last_write_time(dir, ec);
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code ignored;
    newest = std::max(newest, fs::last_write_time(it->path(), ignored));
  }
  return newest;
}

/// Removes the entries in flight (and the half-removed ones) in a node type's folder that a killed
/// run left, by the rule of the output temporaries (nodes/common/temporary_file.hpp): the process
/// that made the folder is not alive on this machine, and nothing in it changed for a minute (a
/// process of another machine writing into a shared cache keeps its folder fresh). Before this,
/// only `spillway cache gc` removed them.
void reclaim_stale_in_flight(const fs::path& type_dir) {
  constexpr auto kMinAge = std::chrono::seconds(60);
  std::error_code ec;
  const auto now = fs::file_time_type::clock::now();
  for (fs::directory_iterator it(type_dir, ec), end; !ec && it != end; it.increment(ec)) {
    const auto owner = folder_owner(it->path().filename().string());
    std::error_code entry_ec;
    if (!owner || *owner == ::getpid() || !it->is_directory(entry_ec) || it->is_symlink(entry_ec)) continue;
    if (::kill(*owner, 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to tell
    const auto changed = newest_change(it->path(), entry_ec);
    if (!entry_ec && now - changed >= kMinAge) fs::remove_all(it->path(), entry_ec);
  }
}

/// reclaim_stale_in_flight, once per folder and process: the first entry stored for a node type
/// pays for one listing of its folder, later ones nothing.
void reclaim_once(const fs::path& type_dir) {
  static std::mutex mutex;
  static std::set<fs::path> done;
  {
    std::lock_guard lock(mutex);
    if (!done.insert(type_dir).second) return;
  }
  reclaim_stale_in_flight(type_dir);
}

constexpr const char* kFrameIndex = ".frames";
// Longer than any line of the index (a key is 32 hex digits, a checkpoint's some 20 more): such a
// line is garbage, skipped without being held.
constexpr std::size_t kMaxIndexLine = 256;

std::string index_check(std::string_view body) {
  return checksum64(std::as_bytes(std::span<const char>(body.data(), body.size())));
}

// "KEY FRAME CHECK": FRAME is "-" for an entry of no frame, CHECK the XXH3-64 of "KEY FRAME", so
// that a line torn by a crash or a full disk, glued to the next, or edited is no line rather
// than a wrong frame (which would plan a cached frame as uncached).
std::string index_line(std::string_view key, std::optional<std::int64_t> frame) {
  std::string body = std::string(key) + " " + (frame ? std::to_string(*frame) : std::string("-"));
  std::string check = index_check(body);
  return body + " " + check + "\n";
}

bool parse_index_line(std::string_view line, std::string_view& key, std::optional<std::int64_t>& frame) {
  const std::size_t last = line.rfind(' ');
  if (last == std::string_view::npos) return false;
  const std::string_view body = line.substr(0, last);
  if (line.substr(last + 1) != index_check(body)) return false;
  const std::size_t space = body.find(' ');
  if (space == 0 || space == std::string_view::npos || space != body.rfind(' ')) return false;
  key = body.substr(0, space);
  const std::string_view f = body.substr(space + 1);
  if (f == "-") {
    frame.reset();
    return true;
  }
  std::int64_t value = 0;
  const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), value);
  if (ec != std::errc() || end != f.data() + f.size()) return false;
  frame = value;
  return true;
}

// A regular file opened without blocking on it (a FIFO put in its place is no index), or -1.
int open_regular(const fs::path& file, int flags) {
  const int fd = ::open(file.c_str(), flags | O_CLOEXEC | O_NONBLOCK, 0644);
  struct stat st {};
  if (fd >= 0 && (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Writes `text` (whole lines) in writes of whole lines of at most 4 KiB each, so that appends of
// concurrent processes interleave lines; false on a failed or short write.
bool write_lines(int fd, std::string_view text) {
  while (!text.empty()) {
    std::size_t end = text.rfind('\n', std::min<std::size_t>(4096, text.size()) - 1);
    if (end == std::string_view::npos) end = text.find('\n');  // a line past 4 KiB: none of ours
    const std::size_t size = end == std::string_view::npos ? text.size() : end + 1;
    if (::write(fd, text.data(), size) != static_cast<ssize_t>(size)) return false;
    text.remove_prefix(size);
  }
  return true;
}

// Rewrites the frame index of each node type folder under `dir` from `entries`, those that remain
// after gc or clear: written beside it and renamed over it, so that a reader sees one index or
// the other. A line that a concurrent run appends in between is lost, which costs readers that
// entry's manifest (until the next gc); an index with no entries left is removed.
void rewrite_frame_indexes(const fs::path& dir, const std::vector<const CacheEntryInfo*>& entries) {
  std::map<fs::path, std::string> lines;  // type folder -> its index
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code type_ec;
    if (it->is_directory(type_ec) && it->path().filename().string().front() != '.') lines[it->path()];
  }
  for (const CacheEntryInfo* e : entries)
    lines[e->dir.parent_path()] += index_line(e->dir.filename().string(), e->manifest.frame);
  for (const auto& [type_dir, text] : lines) {
    std::error_code file_ec;
    if (text.empty()) {
      fs::remove(type_dir / kFrameIndex, file_ec);
      continue;
    }
    const fs::path tmp = type_dir / (".tmp-frames-" + unique_suffix());
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) continue;
    const bool written = write_lines(fd, text);
    if (::close(fd) == 0 && written) fs::rename(tmp, type_dir / kFrameIndex, file_ec);
    else file_ec = std::make_error_code(std::errc::io_error);
    if (file_ec) fs::remove(tmp, file_ec);
  }
}

}  // namespace

DiskCache::DiskCache(fs::path dir, CacheMode mode) : dir_(std::move(dir)), mode_(mode) {}

void DiskCache::read_frame_index(
    const std::string& node_type,
    const std::function<void(std::string_view key, std::optional<std::int64_t> frame)>& fn) const {
  const int fd = open_regular(dir_ / node_type / kFrameIndex, O_RDONLY);
  if (fd < 0) return;
  std::string line;
  bool overlong = false;  // the line read so far passed kMaxIndexLine: skipped to its end
  const auto finish_line = [&] {
    std::string_view key;
    std::optional<std::int64_t> frame;
    if (!overlong && parse_index_line(line, key, frame)) fn(key, frame);
    line.clear();
    overlong = false;
  };
  char buf[1 << 16];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0 || (n < 0 && errno == EINTR);) {
    for (ssize_t k = 0; k < n; ++k) {
      if (buf[k] == '\n') finish_line();
      else if (line.size() < kMaxIndexLine) line.push_back(buf[k]);
      else overlong = true;
    }
  }
  ::close(fd);
  if (!line.empty()) finish_line();  // a last line without its newline: torn, unless it checks out
}

void DiskCache::append_frame_index(
    const std::string& node_type, const std::vector<std::pair<std::string, std::optional<std::int64_t>>>& entries) const {
  if (!writes() || entries.empty()) return;
  std::string text;
  for (const auto& [key, frame] : entries) text += index_line(key, frame);
  const int fd = open_regular(dir_ / node_type / kFrameIndex, O_WRONLY | O_APPEND | O_CREAT);
  if (fd < 0) return;
  write_lines(fd, text);
  ::close(fd);
}

fs::path DiskCache::entry_dir(const std::string& node_type, const std::string& key) const {
  return dir_ / node_type / key;
}

std::optional<EntryManifest> DiskCache::probe(const std::string& node_type, const std::string& key,
                                              std::string* why) const {
  if (why) why->clear();
  fs::path dir = entry_dir(node_type, key);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return std::nullopt;
  auto m = read_manifest(dir, why);
  if (!m) return std::nullopt;
  if (m->format != kCacheFormatVersion) {
    if (why) *why = "cache format " + std::to_string(m->format) + ", expected " + std::to_string(kCacheFormatVersion);
    return std::nullopt;
  }
  if (m->key != key || m->node_type != node_type) {
    if (why) *why = "manifest is for another entry (" + m->node_type + "/" + m->key + ")";
    return std::nullopt;
  }
  auto size = fs::file_size(dir / kData, ec);
  if (ec) {
    if (why) *why = "data file missing";
    return std::nullopt;
  }
  if (size != m->bytes) {
    if (why) *why = "data file is " + std::to_string(size) + " bytes, manifest says " + std::to_string(m->bytes) +
                    " (truncated?)";
    return std::nullopt;
  }
  return m;
}

std::optional<Outputs> DiskCache::load(const std::string& node_type, const std::string& key, EntryManifest* out_manifest,
                                       std::string* why, bool touch) const {
  auto m = probe(node_type, key, why);
  if (!m) return std::nullopt;
  fs::path dir = entry_dir(node_type, key);
  try {
    // Read whole once per file: later loads of the same, untouched file trust its stamp (a run that
    // writes nothing in the cache, `--cache read-only`, uses a stamp but never writes one).
    std::string sum = detail::entry_checksum(dir / kData, m->checksum, writes());
    if (sum != m->checksum) {
      if (why) *why = "checksum mismatch (data " + sum + ", manifest " + m->checksum + ")";
      return std::nullopt;
    }
    h5::File file = h5::File::open(dir / kData);
    Outputs outputs;
    for (const auto& [port, type] : m->outputs) {
      h5::Group g = file.open_group(port);
      outputs[port] = load_value(type, g);
    }
    // Touch the manifest so that gc keeps recently used entries; a read-only cache (a shared
    // one on a farm) is never written to, so its use is not recorded.
    std::error_code ec;
    if (touch && mode_ != CacheMode::ReadOnly)
      fs::last_write_time(dir / kManifest, fs::file_time_type::clock::now(), ec);
    if (out_manifest) *out_manifest = *m;
    return outputs;
  } catch (const std::exception& e) {
    if (why) *why = std::string("unreadable: ") + e.what();
    return std::nullopt;
  }
}

bool DiskCache::verified(const std::string& node_type, const std::string& key) const {
  auto m = probe(node_type, key, nullptr);
  if (!m) return false;
  try {
    return detail::entry_checksum(entry_dir(node_type, key) / kData, m->checksum, writes()) == m->checksum;
  } catch (const std::exception&) {
    return false;
  }
}

bool DiskCache::verify(const std::string& node_type, const std::string& key, std::string* why) const {
  auto m = probe(node_type, key, why);
  if (!m) {
    if (why && why->empty()) *why = "no such entry";
    return false;
  }
  try {
    const std::string sum = detail::entry_checksum_fully(entry_dir(node_type, key) / kData, m->checksum, writes());
    if (sum == m->checksum) return true;
    if (why) *why = "checksum mismatch (data " + sum + ", manifest " + m->checksum + ")";
  } catch (const std::exception& e) {
    if (why) *why = std::string("unreadable: ") + e.what();
  }
  return false;
}

void DiskCache::store(EntryManifest manifest, const Outputs& outputs) const {
  fs::path final_dir = entry_dir(manifest.node_type, manifest.key);
  fs::create_directories(final_dir.parent_path());
  reclaim_once(final_dir.parent_path());  // what a killed run left in this type's folder
  fs::path tmp = final_dir.parent_path() / (".tmp-" + manifest.key + "-" + unique_suffix());
  fs::create_directory(tmp);
  try {
    {
      h5::File file = h5::File::create(tmp / kData);
      for (const auto& [port, value] : outputs) {
        h5::Group g = file.create_group(port);
        value->save(g);
        manifest.outputs[port] = value->type_name();
      }
      file.close();
    }
    manifest.format = kCacheFormatVersion;
    manifest.bytes = fs::file_size(tmp / kData);
    // Stamped as it is hashed when that took longer than a clock tick (cache_stamp.cpp): the next run
    // that loads a very big entry does not read it whole again; others are stamped by their first load.
    manifest.checksum = detail::entry_checksum_fully(tmp / kData, "", true);
    manifest.created = now_iso8601();
    {
      std::ofstream out(tmp / kManifest);
      out << detail::dump_json(manifest_to_json(manifest), 2) << "\n";  // paths that are not UTF-8: \xHH
      out.close();
      if (!out) throw std::runtime_error("cannot write manifest in " + tmp.string());
    }
    std::error_code ec;
    fs::rename(tmp, final_dir, ec);
    if (ec) {
      // Someone else published this key first (same key, same content; it appends the line), or
      // an unusable entry sits there.
      if (verified(manifest.node_type, manifest.key)) {
        fs::remove_all(tmp, ec);
        return;
      }
      remove_entry_dir(final_dir);
      fs::rename(tmp, final_dir, ec);
      if (ec) {
        fs::remove_all(tmp, ec);
        if (!verified(manifest.node_type, manifest.key))
          throw std::runtime_error("cannot publish cache entry " + final_dir.string() + ": " + ec.message());
        return;
      }
    }
    // After the publication: a crash in between leaves an entry without a line, which a reader
    // handles (it reads that manifest); a line before it could name a frame nobody stored.
    append_frame_index(manifest.node_type, {{manifest.key, manifest.frame}});
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
}

std::vector<CacheEntryInfo> DiskCache::list() const {
  std::vector<CacheEntryInfo> out;
  std::error_code ec;
  if (!fs::is_directory(dir_, ec)) return out;
  for (const auto& type_dir : fs::directory_iterator(dir_, ec)) {
    if (!type_dir.is_directory()) continue;
    for (const auto& entry : fs::directory_iterator(type_dir.path(), ec)) {
      if (!entry.is_directory() || entry.path().filename().string().starts_with(".")) continue;
      auto m = read_manifest(entry.path(), nullptr);
      if (!m) continue;
      CacheEntryInfo info;
      info.dir = entry.path();
      info.manifest = *m;
      for (const auto& f : fs::directory_iterator(entry.path(), ec))
        if (f.is_regular_file()) info.disk_bytes += f.file_size();
      info.last_used = fs::last_write_time(entry.path() / kManifest, ec);
      out.push_back(std::move(info));
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.last_used != b.last_used ? a.last_used < b.last_used : a.dir < b.dir;
  });
  return out;
}

std::uint64_t DiskCache::gc(std::uint64_t max_bytes) const {
  auto entries = list();
  std::uint64_t total = 0;
  for (const auto& e : entries) total += e.disk_bytes;
  std::uint64_t freed = 0;
  std::vector<const CacheEntryInfo*> kept;
  for (const auto& e : entries) {
    if (total <= max_bytes) {
      kept.push_back(&e);
      continue;
    }
    remove_entry_dir(e.dir);
    total -= e.disk_bytes;
    freed += e.disk_bytes;
  }
  rewrite_frame_indexes(dir_, kept);
  remove_stale_temporaries(std::chrono::hours(1));
  return freed;
}

std::size_t DiskCache::clear() const {
  auto entries = list();
  for (const auto& e : entries) remove_entry_dir(e.dir);
  rewrite_frame_indexes(dir_, {});
  remove_stale_temporaries(std::chrono::seconds(0));
  return entries.size();
}

void DiskCache::remove_stale_temporaries(std::chrono::seconds min_age) const {
  std::error_code ec;
  if (!fs::is_directory(dir_, ec)) return;
  auto now = fs::file_time_type::clock::now();
  for (const auto& type_dir : fs::directory_iterator(dir_, ec)) {
    if (!type_dir.is_directory()) continue;
    for (const auto& entry : fs::directory_iterator(type_dir.path(), ec)) {
      std::string name = entry.path().filename().string();
      if (!name.starts_with(".tmp-") && !name.starts_with(".trash-")) continue;
      auto t = fs::last_write_time(entry.path(), ec);
      if (!ec && now - t >= min_age) fs::remove_all(entry.path(), ec);
    }
  }
}

std::optional<Recorded> MemoryStore::get(const std::string& key) {
  std::lock_guard lock(mutex_);
  auto it = index_.find(key);
  if (it == index_.end()) return std::nullopt;
  lru_.splice(lru_.begin(), lru_, it->second);
  return it->second->recorded;
}

bool MemoryStore::contains(const std::string& key) const {
  std::lock_guard lock(mutex_);
  return index_.count(key) != 0;
}

void MemoryStore::put(const std::string& key, Recorded recorded) {
  std::uint64_t bytes = 0;
  for (const auto& [port, v] : recorded.outputs) bytes += v ? v->bytes() : 0;
  std::lock_guard lock(mutex_);
  if (bytes > budget_) return;
  auto it = index_.find(key);
  if (it != index_.end()) {
    used_ -= it->second->bytes;
    lru_.erase(it->second);
    index_.erase(it);
  }
  lru_.push_front(Item{key, std::move(recorded), bytes});
  index_[key] = lru_.begin();
  used_ += bytes;
  while (used_ > budget_ && !lru_.empty()) {
    used_ -= lru_.back().bytes;
    index_.erase(lru_.back().key);
    lru_.pop_back();
  }
}

std::uint64_t MemoryStore::bytes() const {
  std::lock_guard lock(mutex_);
  return used_;
}

std::optional<std::uint64_t> parse_size(const std::string& text) {
  static const std::regex re(R"(\s*([0-9]+(\.[0-9]+)?)\s*([kKmMgGtT]?)(i?[bB])?\s*)");
  std::smatch m;
  if (!std::regex_match(text, m, re)) return std::nullopt;
  double v = std::stod(m[1]);
  char unit = m[3].length() ? static_cast<char>(std::toupper(m[3].str()[0])) : ' ';
  double mult = unit == 'K' ? 1024.0 : unit == 'M' ? 1024.0 * 1024 : unit == 'G' ? 1024.0 * 1024 * 1024
              : unit == 'T' ? 1024.0 * 1024 * 1024 * 1024 : 1.0;
  return static_cast<std::uint64_t>(v * mult);
}

std::string format_bytes(std::uint64_t bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = static_cast<double>(bytes);
  int u = 0;
  while (v >= 1024 && u < 4) {
    v /= 1024;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", v, units[u]);
  return buf;
}

DiskCache::Claim::~Claim() {
  if (fd_ >= 0) {
    flock(fd_, LOCK_UN);
    close(fd_);
  }
}

DiskCache::Claim DiskCache::claim(const std::string& key) const {
  Claim c;
  std::error_code ec;
  const fs::path dir = dir_ / ".claims";
  fs::create_directories(dir, ec);
  // 4096 buckets by the key's first hex digits: a fixed number of empty files.
  const std::string bucket = key.size() >= 3 ? key.substr(0, 3) : std::string("000");
  const fs::path file = dir / (bucket + ".lock");
  int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return c;
  // The kernel drops the lock of a process that dies (kill -9 included), so no claim outlives
  // its holder and there is nothing stale to take over: the wait lasts while the holder computes.
  // It polls rather than blocks so that Ctrl-C stops it (an empty claim; the caller then stops).
  auto pause = std::chrono::milliseconds(1);
  while (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    if ((errno != EWOULDBLOCK && errno != EINTR) || cancellation::requested()) {
      close(fd);
      return c;
    }
    c.waited_ = true;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::milliseconds(50));
  }
  c.fd_ = fd;
  return c;
}

}  // namespace spillway
