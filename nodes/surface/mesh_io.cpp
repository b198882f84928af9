// PLY and OBJ mesh writing (layouts in mesh_io.hpp).
#include "mesh_io.hpp"

#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "../io/ply.hpp"

namespace spillway::surface {

namespace {

constexpr std::size_t kChunk = 65536;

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

void append_shortest(std::string& out, double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  out.append(buffer, result.ptr);
}

std::string shortest(double v) {
  std::string s;
  append_shortest(s, v);
  return s;
}

std::ofstream open(const std::filesystem::path& file) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot create '" + file.string() + "': " + std::strerror(errno));
  return out;
}

void finish(std::ofstream& out, const std::filesystem::path& file) {
  out.close();
  if (!out) throw std::runtime_error("cannot write '" + file.string() + "': " + std::strerror(errno));
}

std::string origin_line(const Mesh& mesh) {
  const auto& o = mesh.origin();
  return shortest(o[0]) + " " + shortest(o[1]) + " " + shortest(o[2]);
}

}  // namespace

void write_mesh_ply(const Mesh& mesh, const std::filesystem::path& file) {
  const std::size_t n = mesh.vertex_count(), m = mesh.triangle_count();
  double largest = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    for (double c : mesh.absolute_vertex(i)) largest = std::max(largest, std::fabs(c));
  }
  const bool double_xyz = largest > io::kPlyFloatCoordinateLimit;
  std::string header = "ply\nformat binary_little_endian 1.0\ncomment Spillway mesh\n";
  header += "comment origin " + origin_line(mesh) + " (x y z below are absolute: origin already added)\n";
  header += double_xyz ? "comment positions as double: some |coordinate| exceeds 1e4 m\n"
                       : "comment positions as float: every |coordinate| is within 1e4 m\n";
  header += "element vertex " + std::to_string(n) + "\n";
  const char* coordinate = double_xyz ? "double" : "float";
  for (const char* axis : {"x", "y", "z"}) header += std::string("property ") + coordinate + " " + axis + "\n";
  if (mesh.has_normals()) header += "property float nx\nproperty float ny\nproperty float nz\n";
  header += "element face " + std::to_string(m) + "\nproperty list uchar uint vertex_indices\nend_header\n";

  std::ofstream out = open(file);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  const auto normals = mesh.normals();
  std::vector<char> body;
  for (std::size_t start = 0; start < n && out; start += kChunk) {
    body.clear();
    for (std::size_t i = start; i < std::min(n, start + kChunk); ++i) {
      for (double c : mesh.absolute_vertex(i)) {
        if (double_xyz) {
          put_le(body, c);
        } else {
          put_le(body, static_cast<float>(c));
        }
      }
      if (mesh.has_normals()) {
        for (int k = 0; k < 3; ++k) put_le(body, normals[3 * i + k]);
      }
    }
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  }
  const auto triangles = mesh.triangles();
  for (std::size_t start = 0; start < m && out; start += kChunk) {
    body.clear();
    for (std::size_t t = start; t < std::min(m, start + kChunk); ++t) {
      put_le(body, std::uint8_t{3});
      for (int k = 0; k < 3; ++k) put_le(body, triangles[3 * t + k]);
    }
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  }
  finish(out, file);
}

void write_mesh_obj(const Mesh& mesh, const std::filesystem::path& file) {
  const std::size_t n = mesh.vertex_count(), m = mesh.triangle_count();
  std::ofstream out = open(file);
  std::string text = "# Spillway mesh: " + std::to_string(n) + " vertices, " + std::to_string(m) +
                     " triangles\n# origin " + origin_line(mesh) + " (v lines are absolute: origin already added)\n";
  const auto normals = mesh.normals();
  for (std::size_t i = 0; i < n && out; ++i) {
    text += "v ";
    const auto p = mesh.absolute_vertex(i);
    append_shortest(text, p[0]);
    text += ' ';
    append_shortest(text, p[1]);
    text += ' ';
    append_shortest(text, p[2]);
    text += '\n';
    if (text.size() > (1u << 20)) {
      out.write(text.data(), static_cast<std::streamsize>(text.size()));
      text.clear();
    }
  }
  for (std::size_t i = 0; i < n && mesh.has_normals() && out; ++i) {
    text += "vn ";
    for (int k = 0; k < 3; ++k) {
      if (k) text += ' ';
      append_shortest(text, static_cast<double>(normals[3 * i + k]));
    }
    text += '\n';
    if (text.size() > (1u << 20)) {
      out.write(text.data(), static_cast<std::streamsize>(text.size()));
      text.clear();
    }
  }
  const auto triangles = mesh.triangles();
  for (std::size_t t = 0; t < m && out; ++t) {
    text += 'f';
    for (int k = 0; k < 3; ++k) {
      const std::string index = std::to_string(triangles[3 * t + k] + 1ull);
      text += ' ';
      text += index;
      if (mesh.has_normals()) text += "//" + index;
    }
    text += '\n';
    if (text.size() > (1u << 20)) {
      out.write(text.data(), static_cast<std::streamsize>(text.size()));
      text.clear();
    }
  }
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  finish(out, file);
}

}  // namespace spillway::surface
