// Content hashing for cache keys and checksums (XXH3, from libxxhash).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>

namespace spillway {

/// Streaming 128-bit XXH3 hasher. Every field is length-prefixed so that
/// ("ab","c") and ("a","bc") hash differently.
class Hasher {
 public:
  Hasher();
  ~Hasher();
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;

  Hasher& bytes(const void* data, std::size_t size);
  Hasher& str(std::string_view s);
  Hasher& u64(std::uint64_t v);
  Hasher& i64(std::int64_t v) { return u64(static_cast<std::uint64_t>(v)); }
  Hasher& f64(double v);  ///< -0.0 is hashed as +0.0; all NaNs alike
  /// Bulk data: the count, then the elements' normalised bits (as f64) in fixed-size chunks.
  Hasher& f64s(std::span<const double> values);
  Hasher& f32s(std::span<const float> values);
  Hasher& u64s(std::span<const std::uint64_t> values);

  /// 32 lowercase hex digits.
  std::string hex() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// 64-bit XXH3 of a buffer, as 16 hex digits (used as a file checksum).
std::string checksum64(std::span<const std::byte> data);
/// 64-bit XXH3 of a whole file's bytes, as 16 hex digits. Throws on I/O error.
std::string file_checksum64(const std::filesystem::path& file);
/// 128-bit XXH3 of a whole file's bytes, as 32 hex digits. Throws on I/O error.
std::string file_hash128(const std::filesystem::path& file);

}  // namespace spillway
