// Binary little-endian PLY writing (layouts in ply.hpp).
#include "ply.hpp"

#include <array>
#include <charconv>
#include <cstdint>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "binary_out.hpp"

namespace spillway::io {

namespace {

std::string shortest(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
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
  const bool double_xyz = any_coordinate_beyond(
      n, [&](std::size_t i) { return particles.absolute_position(i); }, kPlyFloatCoordinateLimit);
  bool wide_ids = false;
  for (std::uint64_t id : ids) wide_ids = wide_ids || id > std::numeric_limits<std::uint32_t>::max();

  std::ofstream out = open_binary(file, particle_header(particles, double_xyz, wide_ids));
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
  finish_binary(out, file);
}

void write_mesh_ply(const Mesh& mesh, const std::filesystem::path& file) {
  const std::size_t n = mesh.vertex_count(), m = mesh.triangle_count();
  const bool double_xyz = any_coordinate_beyond(
      n, [&](std::size_t i) { return mesh.absolute_vertex(i); }, kPlyFloatCoordinateLimit);
  std::string header = header_start("Spillway mesh") + origin_and_precision(mesh.origin(), double_xyz);
  header += "element vertex " + std::to_string(n) + "\n" + xyz_properties(double_xyz);
  if (mesh.has_normals()) header += "property float nx\nproperty float ny\nproperty float nz\n";
  header += "element face " + std::to_string(m) + "\nproperty list uchar uint vertex_indices\nend_header\n";

  std::ofstream out = open_binary(file, header);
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
  finish_binary(out, file);
}

}  // namespace spillway::io
