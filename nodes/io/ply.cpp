// Binary little-endian PLY writing (layout in ply.hpp).
#include "ply.hpp"

#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace spillway::io {

namespace {

/// Vertices encoded per write call: bounded memory for any frame size.
constexpr std::size_t kVerticesPerWrite = 65536;

template <class T>
void put_le(std::vector<char>& out, T value) {
  static_assert(std::is_trivially_copyable_v<T> && (sizeof(T) == 4 || sizeof(T) == 8));
  using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
  Bits bits = std::bit_cast<Bits>(value);
  for (std::size_t b = 0; b < sizeof(T); ++b) {
    out.push_back(static_cast<char>(bits & 0xffu));
    bits >>= 8;
  }
}

std::string shortest(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

}  // namespace

void write_particles_ply(const Particles& particles, const std::filesystem::path& file) {
  if (const auto bad = particles.find_non_finite()) {
    throw std::invalid_argument("cannot write non-finite particles to PLY: " + *bad);
  }
  const std::size_t n = particles.size();
  const std::span<const std::uint64_t> ids = particles.ids();

  // Choices that depend on the data: coordinate precision and id width.
  double largest = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    for (double c : particles.absolute_position(i)) largest = std::max(largest, std::fabs(c));
  }
  const bool double_xyz = largest > kPlyFloatCoordinateLimit;
  bool wide_ids = false;
  for (std::uint64_t id : ids) wide_ids = wide_ids || id > std::numeric_limits<std::uint32_t>::max();

  const auto& origin = particles.origin();
  std::string header = "ply\nformat binary_little_endian 1.0\n";
  header += "comment Spillway particles, time " + shortest(particles.time()) + " s\n";
  header += "comment origin " + shortest(origin[0]) + " " + shortest(origin[1]) + " " + shortest(origin[2]) +
            " (x y z below are absolute: origin already added)\n";
  header += double_xyz ? "comment positions as double: some |coordinate| exceeds 1e4 m\n"
                       : "comment positions as float: every |coordinate| is within 1e4 m\n";
  header +=
      wide_ids ? "comment ids exceed 32 bits: id = id_hi * 4294967296 + id_lo\n" : "comment ids as uint (32-bit)\n";
  header += "element vertex " + std::to_string(n) + "\n";
  const char* coordinate = double_xyz ? "double" : "float";
  for (const char* axis : {"x", "y", "z"}) header += std::string("property ") + coordinate + " " + axis + "\n";
  header += "property float vx\nproperty float vy\nproperty float vz\n";
  header += wide_ids ? "property uint id_hi\nproperty uint id_lo\n" : "property uint id\n";
  if (particles.has_density()) header += "property float density\n";
  if (particles.has_weight()) header += "property float weight\n";
  header += "end_header\n";

  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot create '" + file.string() + "': " + std::strerror(errno));
  out.write(header.data(), static_cast<std::streamsize>(header.size()));

  const std::span<const float> velocities = particles.velocities();
  const std::span<const float> density = particles.density();
  const std::span<const float> weight = particles.weight();
  std::vector<char> body;
  const std::size_t record =
      (double_xyz ? 24 : 12) + 12 + (wide_ids ? 8 : 4) + (density.empty() ? 0 : 4) + (weight.empty() ? 0 : 4);
  body.reserve(record * std::min(n, kVerticesPerWrite));
  for (std::size_t start = 0; start < n; start += kVerticesPerWrite) {
    body.clear();
    const std::size_t end = std::min(n, start + kVerticesPerWrite);
    for (std::size_t i = start; i < end; ++i) {
      const std::array<double, 3> p = particles.absolute_position(i);
      for (double c : p) {
        if (double_xyz) {
          put_le(body, c);
        } else {
          put_le(body, static_cast<float>(c));
        }
      }
      for (std::size_t k = 0; k < 3; ++k) put_le(body, velocities[3 * i + k]);
      if (wide_ids) {
        put_le(body, static_cast<std::uint32_t>(ids[i] >> 32));
        put_le(body, static_cast<std::uint32_t>(ids[i] & 0xffffffffu));
      } else {
        put_le(body, static_cast<std::uint32_t>(ids[i]));
      }
      if (!density.empty()) put_le(body, density[i]);
      if (!weight.empty()) put_le(body, weight[i]);
    }
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
    if (!out) break;
  }
  out.close();
  if (!out) throw std::runtime_error("cannot write '" + file.string() + "': " + std::strerror(errno));
}

}  // namespace spillway::io
