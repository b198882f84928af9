// Wavefront OBJ writing (layout in obj.hpp).
#include "obj.hpp"

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>

namespace spillway::io {

namespace {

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

std::string origin_line(const Mesh& mesh) {
  const auto& o = mesh.origin();
  return shortest(o[0]) + " " + shortest(o[1]) + " " + shortest(o[2]);
}

/// Writes `text` out once it holds a megabyte, so memory stays bounded for any mesh.
void flush_large(std::ofstream& out, std::string& text) {
  if (text.size() > (1u << 20)) {
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    text.clear();
  }
}

}  // namespace

void write_mesh_obj(const Mesh& mesh, const std::filesystem::path& file) {
  const std::size_t n = mesh.vertex_count(), m = mesh.triangle_count();
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot create '" + file.string() + "': " + std::strerror(errno));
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
    flush_large(out, text);
  }
  for (std::size_t i = 0; i < n && mesh.has_normals() && out; ++i) {
    text += "vn ";
    for (int k = 0; k < 3; ++k) {
      if (k) text += ' ';
      append_shortest(text, static_cast<double>(normals[3 * i + k]));
    }
    text += '\n';
    flush_large(out, text);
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
    flush_large(out, text);
  }
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) throw std::runtime_error("cannot write '" + file.string() + "': " + std::strerror(errno));
}

}  // namespace spillway::io
