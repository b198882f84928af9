// Little-endian binary output shared by the io family's binary writers (PLY, VTK XML PolyData): numbers
// encoded byte by byte (the files read the same on any host), bodies written a bounded chunk at a time.
#pragma once

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace spillway::io {

/// Items (vertices, faces, array tuples) encoded per write call: bounded memory for any size.
inline constexpr std::size_t kItemsPerWrite = 65536;

template <class T>
void put_le(std::vector<char>& out, T value) {
  static_assert(std::is_trivially_copyable_v<T> && (sizeof(T) == 1 || sizeof(T) == 4 || sizeof(T) == 8));
  if constexpr (sizeof(T) == 1) {
    out.push_back(static_cast<char>(value));
  } else {
    using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
    Bits bits = std::bit_cast<Bits>(value);
    for (std::size_t b = 0; b < sizeof(T); ++b) {
      out.push_back(static_cast<char>(bits & 0xffu));
      bits >>= 8;
    }
  }
}

/// Whether some coordinate of the `n` points `point(i)` (absolute, double) exceeds `limit` in magnitude: where
/// a writer stores coordinates as double rather than float.
template <class PointAt>
bool any_coordinate_beyond(std::size_t n, PointAt point, double limit) {
  double largest = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    for (double c : point(i)) largest = std::max(largest, std::fabs(c));
  }
  return largest > limit;
}

/// Creates (or truncates) `file` and writes `header` to it. Throws std::runtime_error.
inline std::ofstream open_binary(const std::filesystem::path& file, const std::string& header) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot create '" + file.string() + "': " + std::strerror(errno));
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  return out;
}

/// Closes `out`; an error on any earlier write shows here. Throws std::runtime_error.
inline void finish_binary(std::ofstream& out, const std::filesystem::path& file) {
  out.close();
  if (!out) throw std::runtime_error("cannot write '" + file.string() + "': " + std::strerror(errno));
}

/// Encodes items [0, n) `kItemsPerWrite` at a time with `encode(body, i)` (`record` bytes each) and writes them.
template <class Encode>
void write_chunked(std::ofstream& out, std::size_t n, std::size_t record, Encode encode) {
  std::vector<char> body;
  body.reserve(record * std::min(n, kItemsPerWrite));
  for (std::size_t start = 0; start < n && out; start += kItemsPerWrite) {
    body.clear();
    const std::size_t end = std::min(n, start + kItemsPerWrite);
    for (std::size_t i = start; i < end; ++i) encode(body, i);
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  }
}

}  // namespace spillway::io
