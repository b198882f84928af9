#include "cache_stamp.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <charconv>
#include <cstdint>
#include <ctime>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "spillway/hash.hpp"

namespace fs = std::filesystem;

namespace spillway::detail {

namespace {

constexpr std::string_view kMagic = "spillway-stamp 1";
constexpr std::size_t kMaxStamp = 512;  // a stamp is some 150 bytes: anything longer is not one

/// What identifies a file's content without reading it (git's index and make use the same).
struct Identity {
  std::uint64_t dev = 0, ino = 0, size = 0;
  std::int64_t mtime_ns = 0, ctime_ns = 0;
  bool operator==(const Identity&) const = default;
};

std::int64_t ns_of(const struct timespec& t) { return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec; }

std::optional<Identity> identity_of(const fs::path& file) {
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  return Identity{static_cast<std::uint64_t>(st.st_dev), static_cast<std::uint64_t>(st.st_ino),
                  static_cast<std::uint64_t>(st.st_size), ns_of(st.st_mtim), ns_of(st.st_ctim)};
}

// A change to the file within one tick of the file system's clock after it was last changed can
// leave its change time as it was ("racy git"): a stamp vouches for a file only when it was taken
// clearly after the file's last change. A change time with no nanoseconds is taken for a file
// system that keeps whole seconds (or two, FAT's).
bool taken_clearly_after(const Identity& id, std::int64_t checked_ns) {
  const std::int64_t tick = id.ctime_ns % 1'000'000'000 == 0 ? 2'000'000'000 : 50'000'000;
  return checked_ns - id.ctime_ns > tick;
}

std::string check_of(std::string_view body) {
  return checksum64(std::as_bytes(std::span<const char>(body.data(), body.size())));
}

std::string stamp_text(const Identity& id, std::int64_t checked_ns, const std::string& checksum) {
  std::string body = std::string(kMagic);
  for (std::uint64_t v : {id.dev, id.ino, id.size}) body += " " + std::to_string(v);
  for (std::int64_t v : {id.mtime_ns, id.ctime_ns, checked_ns}) body += " " + std::to_string(v);
  body += " " + checksum;
  return body + " " + check_of(body) + "\n";
}

template <class T>
bool parse_number(std::string_view text, T& out) {
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  return ec == std::errc() && end == text.data() + text.size();
}

struct Stamp {
  Identity id;
  std::int64_t checked_ns = 0;
  std::string checksum;
};

// The stamp as written by stamp_text, or nullopt for anything else (torn, edited, garbage).
std::optional<Stamp> parse_stamp(std::string_view text) {
  if (text.empty() || text.back() != '\n') return std::nullopt;
  text.remove_suffix(1);
  const std::size_t last = text.rfind(' ');
  if (last == std::string_view::npos || text.substr(last + 1) != check_of(text.substr(0, last))) return std::nullopt;
  std::string_view body = text.substr(0, last);
  if (!body.starts_with(kMagic) || body.size() == kMagic.size() || body[kMagic.size()] != ' ') return std::nullopt;
  body.remove_prefix(kMagic.size() + 1);
  std::vector<std::string_view> f;
  for (std::size_t start = 0;;) {
    const std::size_t space = body.find(' ', start);
    f.push_back(body.substr(start, space - start));
    if (space == std::string_view::npos) break;
    start = space + 1;
  }
  Stamp s;
  if (f.size() != 7 || !parse_number(f[0], s.id.dev) || !parse_number(f[1], s.id.ino) ||
      !parse_number(f[2], s.id.size) || !parse_number(f[3], s.id.mtime_ns) || !parse_number(f[4], s.id.ctime_ns) ||
      !parse_number(f[5], s.checked_ns))
    return std::nullopt;
  s.checksum = std::string(f[6]);
  return s;
}

std::optional<Stamp> read_stamp(const fs::path& file) {
  // Not blocking on a FIFO, not following a link put in its place.
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOFOLLOW);
  if (fd < 0) return std::nullopt;
  struct stat st {};
  char buf[kMaxStamp + 1];
  ssize_t n = -1;
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) n = ::read(fd, buf, sizeof buf);
  ::close(fd);
  if (n <= 0 || static_cast<std::size_t>(n) > kMaxStamp) return std::nullopt;
  return parse_stamp(std::string_view(buf, static_cast<std::size_t>(n)));
}

// Written beside the stamp and renamed over it, so that a reader sees a whole stamp or the old one.
void write_stamp(const fs::path& file, const std::string& text) {
  static std::atomic<std::uint64_t> counter{0};
  const fs::path tmp = file.parent_path() / (".verified-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return;
  const bool written = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  if (::close(fd) != 0 || !written || ::rename(tmp.c_str(), file.c_str()) != 0) ::unlink(tmp.c_str());
}

std::int64_t now_ns() {
  struct timespec t {};
  ::clock_gettime(CLOCK_REALTIME, &t);
  return ns_of(t);
}

// Reads the whole file; stamps it when it matched `expected` (any, if empty) and did not change while
// being read.
std::string read_and_stamp(const fs::path& data, const std::string& expected, bool write) {
  const std::optional<Identity> before = identity_of(data);
  std::string sum = file_checksum64(data);
  if (!write || (!expected.empty() && sum != expected) || !before) return sum;
  const std::optional<Identity> after = identity_of(data);
  const std::int64_t checked = now_ns();
  if (after == before && taken_clearly_after(*after, checked))
    write_stamp(stamp_path(data), stamp_text(*after, checked, sum));
  return sum;
}

}  // namespace

fs::path stamp_path(const fs::path& data) { return data.parent_path() / (data.filename().string() + ".verified"); }

std::string entry_checksum(const fs::path& data, const std::string& expected, bool write_stamp) {
  if (const std::optional<Stamp> stamp = read_stamp(stamp_path(data)))
    if (stamp->checksum == expected && taken_clearly_after(stamp->id, stamp->checked_ns))
      if (const std::optional<Identity> now = identity_of(data); now && *now == stamp->id) return expected;
  return read_and_stamp(data, expected, write_stamp);
}

std::string entry_checksum_fully(const fs::path& data, const std::string& expected, bool write_stamp) {
  return read_and_stamp(data, expected, write_stamp);
}

}  // namespace spillway::detail
