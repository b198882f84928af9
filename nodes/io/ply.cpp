// Binary little-endian PLY writing (layouts in ply.hpp).
#include "ply.hpp"

#include <algorithm>
#include <array>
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

/// Vertices (or faces) encoded per write call: bounded memory for any size.
constexpr std::size_t kVerticesPerWrite = 65536;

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

std::string shortest(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

/// Whether any of `n` absolute points is beyond the float limit (then x y z are written as double).
template <class PointAt>
bool needs_double(std::size_t n, PointAt point) {
  double largest = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    for (double c : point(i)) largest = std::max(largest, std::fabs(c));
  }
  return largest > kPlyFloatCoordinateLimit;
}

/// The header lines every Spillway PLY shares: magic, format and the `title` comment; then, after the
/// caller's own comments, the origin and precision comments.
std::string header_start(const std::string& title) { return "ply\nformat binary_little_endian 1.0\ncomment " + title + "\n"; }

std::string origin_and_precision(const std::array<double, 3>& origin, bool double_xyz) {
  std::string header = "comment origin " + shortest(origin[0]) + " " + shortest(origin[1]) + " " +
                       shortest(origin[2]) + " (x y z below are absolute: origin already added)\n";
  header += double_xyz ? "comment positions as double: some |coordinate| exceeds 1e4 m\n"
                       : "comment positions as float: every |coordinate| is within 1e4 m\n";
  return header;
}

std::string xyz_properties(bool double_xyz) {
  std::string out;
  const char* coordinate = double_xyz ? "double" : "float";
  for (const char* axis : {"x", "y", "z"}) out += std::string("property ") + coordinate + " " + axis + "\n";
  return out;
}

void put_xyz(std::vector<char>& body, const std::array<double, 3>& p, bool double_xyz) {
  for (double c : p) {
    if (double_xyz) {
      put_le(body, c);
    } else {
      put_le(body, static_cast<float>(c));
    }
  }
}

std::ofstream open(const std::filesystem::path& file, const std::string& header) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot create '" + file.string() + "': " + std::strerror(errno));
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  return out;
}

void finish(std::ofstream& out, const std::filesystem::path& file) {
  out.close();
  if (!out) throw std::runtime_error("cannot write '" + file.string() + "': " + std::strerror(errno));
}

/// Encodes items [0, n) `kVerticesPerWrite` at a time with `encode(body, i)` and writes them.
template <class Encode>
void write_chunked(std::ofstream& out, std::size_t n, std::size_t record, Encode encode) {
  std::vector<char> body;
  body.reserve(record * std::min(n, kVerticesPerWrite));
  for (std::size_t start = 0; start < n && out; start += kVerticesPerWrite) {
    body.clear();
    const std::size_t end = std::min(n, start + kVerticesPerWrite);
    for (std::size_t i = start; i < end; ++i) encode(body, i);
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  }
}

std::string particle_header(const Particles& particles, bool double_xyz, bool wide_ids) {
  std::string header = header_start("Spillway particles, time " + shortest(particles.time()) + " s");
  header += origin_and_precision(particles.origin(), double_xyz);
  header +=
      wide_ids ? "comment ids exceed 32 bits: id = id_hi * 4294967296 + id_lo\n" : "comment ids as uint (32-bit)\n";
  header += "element vertex " + std::to_string(particles.size()) + "\n";
  header += xyz_properties(double_xyz);
  header += "property float vx\nproperty float vy\nproperty float vz\n";
  header += wide_ids ? "property uint id_hi\nproperty uint id_lo\n" : "property uint id\n";
  if (particles.has_density()) header += "property float density\n";
  if (particles.has_weight()) header += "property float weight\n";
  return header + "end_header\n";
}

}  // namespace

void write_particles_ply(const Particles& particles, const std::filesystem::path& file) {
  const std::size_t n = particles.size();
  const std::span<const std::uint64_t> ids = particles.ids();
  // Choices that depend on the data: coordinate precision and id width.
  const bool double_xyz = needs_double(n, [&](std::size_t i) { return particles.absolute_position(i); });
  bool wide_ids = false;
  for (std::uint64_t id : ids) wide_ids = wide_ids || id > std::numeric_limits<std::uint32_t>::max();

  std::ofstream out = open(file, particle_header(particles, double_xyz, wide_ids));
  const std::span<const float> velocities = particles.velocities();
  const std::span<const float> density = particles.density();
  const std::span<const float> weight = particles.weight();
  const std::size_t record =
      (double_xyz ? 24 : 12) + 12 + (wide_ids ? 8 : 4) + (density.empty() ? 0 : 4) + (weight.empty() ? 0 : 4);
  write_chunked(out, n, record, [&](std::vector<char>& body, std::size_t i) {
    put_xyz(body, particles.absolute_position(i), double_xyz);
    for (std::size_t k = 0; k < 3; ++k) put_le(body, velocities[3 * i + k]);
    if (wide_ids) {
      put_le(body, static_cast<std::uint32_t>(ids[i] >> 32));
      put_le(body, static_cast<std::uint32_t>(ids[i] & 0xffffffffu));
    } else {
      put_le(body, static_cast<std::uint32_t>(ids[i]));
    }
    if (!density.empty()) put_le(body, density[i]);
    if (!weight.empty()) put_le(body, weight[i]);
  });
  finish(out, file);
}

void write_mesh_ply(const Mesh& mesh, const std::filesystem::path& file) {
  const std::size_t n = mesh.vertex_count(), m = mesh.triangle_count();
  const bool double_xyz = needs_double(n, [&](std::size_t i) { return mesh.absolute_vertex(i); });
  std::string header = header_start("Spillway mesh") + origin_and_precision(mesh.origin(), double_xyz);
  header += "element vertex " + std::to_string(n) + "\n" + xyz_properties(double_xyz);
  if (mesh.has_normals()) header += "property float nx\nproperty float ny\nproperty float nz\n";
  header += "element face " + std::to_string(m) + "\nproperty list uchar uint vertex_indices\nend_header\n";

  std::ofstream out = open(file, header);
  const auto normals = mesh.normals();
  write_chunked(out, n, double_xyz ? 36 : 24, [&](std::vector<char>& body, std::size_t i) {
    put_xyz(body, mesh.absolute_vertex(i), double_xyz);
    if (mesh.has_normals()) {
      for (int k = 0; k < 3; ++k) put_le(body, normals[3 * i + k]);
    }
  });
  const auto triangles = mesh.triangles();
  write_chunked(out, m, 13, [&](std::vector<char>& body, std::size_t t) {
    put_le(body, std::uint8_t{3});
    for (int k = 0; k < 3; ++k) put_le(body, triangles[3 * t + k]);
  });
  finish(out, file);
}

}  // namespace spillway::io
