// Content hashing for cache keys and checksums.
//
// The byte encoding fed to XXH3 is part of the on-disk cache format: changing
// it silently invalidates every cache entry, so it is spelled out here and kept
// independent of the host's endianness.
//   bytes/str : tag 'b', length as u64 little-endian, the bytes
//   u64/i64   : tag 'u', 8 bytes little-endian
//   f64       : tag 'f', the normalised IEEE-754 bits as 8 bytes little-endian
// The tag keeps a u64 from colliding with an 8-byte string that happens to
// have the same bytes as a length prefix.
#include "spillway/hash.hpp"

#include <xxhash.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <new>
#include <stdexcept>
#include <vector>

namespace spillway {

namespace {

constexpr char kHexDigits[] = "0123456789abcdef";

void append_hex(std::string& out, std::uint64_t v) {
  for (int shift = 60; shift >= 0; shift -= 4) out.push_back(kHexDigits[(v >> shift) & 0xF]);
}

std::string hex64(std::uint64_t v) {
  std::string out;
  out.reserve(16);
  append_hex(out, v);
  return out;
}

std::array<unsigned char, 8> little_endian(std::uint64_t v) {
  std::array<unsigned char, 8> out{};
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = static_cast<unsigned char>(v >> (8 * i));
  return out;
}

/// Closes a POSIX descriptor on every exit path of the file readers.
class FileDescriptor {
 public:
  explicit FileDescriptor(const std::filesystem::path& file) : fd_(::open(file.c_str(), O_RDONLY | O_CLOEXEC)) {}
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

[[noreturn]] void throw_io_error(const char* action, const std::filesystem::path& file, int error) {
  throw std::runtime_error(std::string("cannot ") + action + " '" + file.string() + "': " + std::strerror(error));
}

/// Streams a whole file through `consume(data, size)`. A 4 MiB buffer keeps the
/// syscall count low without holding large files in memory.
template <class Consume>
void stream_file(const std::filesystem::path& file, Consume&& consume) {
  FileDescriptor fd(file);
  if (fd.get() < 0) throw_io_error("open", file, errno);
  // Only a hint to the kernel's read-ahead; failure changes nothing.
  (void)::posix_fadvise(fd.get(), 0, 0, POSIX_FADV_SEQUENTIAL);

  // No bigger than the file (plus one byte to see its end in one read), and not
  // zero-filled: small cache entries are checksummed on every store and load.
  constexpr std::size_t kChunk = std::size_t{4} << 20;
  struct stat st {};
  std::size_t size = kChunk;
  if (::fstat(fd.get(), &st) == 0 && st.st_size >= 0)
    size = std::min(kChunk, static_cast<std::size_t>(st.st_size) + 1);
  std::unique_ptr<unsigned char[]> buffer(new unsigned char[size]);
  for (;;) {
    const ssize_t got = ::read(fd.get(), buffer.get(), size);
    if (got < 0) {
      if (errno == EINTR) continue;
      throw_io_error("read", file, errno);
    }
    if (got == 0) break;
    consume(buffer.get(), static_cast<std::size_t>(got));
  }
}

}  // namespace

struct Hasher::State {
  XXH3_state_t* xxh = nullptr;
  State() : xxh(XXH3_createState()) {
    if (xxh == nullptr || XXH3_128bits_reset(xxh) == XXH_ERROR) {
      XXH3_freeState(xxh);
      throw std::bad_alloc();
    }
  }
  ~State() { XXH3_freeState(xxh); }
  State(const State&) = delete;
  State& operator=(const State&) = delete;

  void update(const void* data, std::size_t size) {
    // XXH3 only fails on a null state, which the constructor rules out.
    (void)XXH3_128bits_update(xxh, data, size);
  }
  void tag(char t) { update(&t, 1); }
  void word(std::uint64_t v) {
    const auto le = little_endian(v);
    update(le.data(), le.size());
  }
};

Hasher::Hasher() : state_(std::make_unique<State>()) {}
Hasher::~Hasher() = default;

Hasher& Hasher::bytes(const void* data, std::size_t size) {
  state_->tag('b');
  state_->word(size);
  if (size != 0) state_->update(data, size);
  return *this;
}

Hasher& Hasher::str(std::string_view s) {
  return bytes(s.data(), s.size());
}

Hasher& Hasher::u64(std::uint64_t v) {
  state_->tag('u');
  state_->word(v);
  return *this;
}

Hasher& Hasher::f64(double v) {
  // Values that compare equal (or are equally "not a number") must give equal
  // keys, otherwise a recomputed -0.0 would miss a cached +0.0.
  if (v == 0.0) v = 0.0;
  if (std::isnan(v)) v = std::numeric_limits<double>::quiet_NaN();
  state_->tag('f');
  state_->word(std::bit_cast<std::uint64_t>(v));
  return *this;
}

namespace {

/// Elements hashed per bytes() call (fixed: the chunking is part of the hashed stream).
constexpr std::size_t kBulkChunk = 8192;

template <class T, class Bits>
void hash_normalised(Hasher& hasher, std::span<const T> values) {
  hasher.u64(values.size());
  std::vector<Bits> chunk;
  chunk.reserve(std::min(values.size(), kBulkChunk));
  for (std::size_t start = 0; start < values.size(); start += kBulkChunk) {
    const std::size_t end = std::min(values.size(), start + kBulkChunk);
    chunk.clear();
    for (std::size_t i = start; i < end; ++i) {
      T v = values[i];
      // -0/+0 and NaN payloads compare alike, so they hash alike.
      if (v == T(0)) v = T(0);
      if (std::isnan(v)) v = std::numeric_limits<T>::quiet_NaN();
      chunk.push_back(std::bit_cast<Bits>(v));
    }
    hasher.bytes(chunk.data(), chunk.size() * sizeof(Bits));
  }
}

}  // namespace

Hasher& Hasher::f64s(std::span<const double> values) {
  hash_normalised<double, std::uint64_t>(*this, values);
  return *this;
}

Hasher& Hasher::f32s(std::span<const float> values) {
  hash_normalised<float, std::uint32_t>(*this, values);
  return *this;
}

Hasher& Hasher::u64s(std::span<const std::uint64_t> values) {
  u64(values.size());
  for (std::size_t start = 0; start < values.size(); start += kBulkChunk) {
    const std::size_t count = std::min(values.size() - start, kBulkChunk);
    if constexpr (std::endian::native == std::endian::little) {
      bytes(values.data() + start, count * sizeof(std::uint64_t));
    } else {
      for (std::size_t i = start; i < start + count; ++i) u64(values[i]);
    }
  }
  return *this;
}

std::string Hasher::hex() const {
  const XXH128_hash_t h = XXH3_128bits_digest(state_->xxh);
  std::string out;
  out.reserve(32);
  append_hex(out, h.high64);
  append_hex(out, h.low64);
  return out;
}

std::string checksum64(std::span<const std::byte> data) {
  return hex64(XXH3_64bits(data.data(), data.size()));
}

std::string file_checksum64(const std::filesystem::path& file) {
  XXH3_state_t* state = XXH3_createState();
  if (state == nullptr) throw std::bad_alloc();
  // A unique_ptr frees the state if reading throws.
  std::unique_ptr<XXH3_state_t, XXH_errorcode (*)(XXH3_state_t*)> guard(state, XXH3_freeState);
  (void)XXH3_64bits_reset(state);
  stream_file(file, [&](const void* data, std::size_t size) { (void)XXH3_64bits_update(state, data, size); });
  return hex64(XXH3_64bits_digest(state));
}

std::string file_hash128(const std::filesystem::path& file) {
  XXH3_state_t* state = XXH3_createState();
  if (state == nullptr) throw std::bad_alloc();
  std::unique_ptr<XXH3_state_t, XXH_errorcode (*)(XXH3_state_t*)> guard(state, XXH3_freeState);
  (void)XXH3_128bits_reset(state);
  stream_file(file, [&](const void* data, std::size_t size) { (void)XXH3_128bits_update(state, data, size); });
  const XXH128_hash_t h = XXH3_128bits_digest(state);
  std::string out;
  out.reserve(32);
  append_hex(out, h.high64);
  append_hex(out, h.low64);
  return out;
}

}  // namespace spillway
