// The mesh value type (layout in mesh.hpp).
#include "spillway/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway {

Mesh::Mesh(std::array<double, 3> origin, std::vector<float> vertices, std::vector<std::uint32_t> triangles,
           std::vector<float> normals)
    : origin_(origin), vertices_(std::move(vertices)), triangles_(std::move(triangles)), normals_(std::move(normals)) {
  if (vertices_.size() % 3 != 0) throw std::invalid_argument("mesh: vertices is not N x 3");
  if (triangles_.size() % 3 != 0) throw std::invalid_argument("mesh: triangles is not M x 3");
  if (!normals_.empty() && normals_.size() != vertices_.size())
    throw std::invalid_argument("mesh: normals is not N x 3 (one per vertex)");
  const std::size_t n = vertex_count();
  if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("mesh: more than 2^31 - 1 vertices");
  for (std::size_t t = 0; t < triangles_.size(); ++t) {
    if (triangles_[t] >= n) {
      throw std::invalid_argument("mesh: triangle " + std::to_string(t / 3) + " uses vertex " +
                                  std::to_string(triangles_[t]) + " of " + std::to_string(n));
    }
  }
}

std::size_t Mesh::bytes() const {
  return sizeof(*this) + 4 * (vertices_.size() + triangles_.size() + normals_.size());
}

namespace {

/// A dataset's unit, openPMD-style, as on particle frames (particles.cpp; docs/formats.md).
void describe(h5::Group& group, const std::string& dataset, const char* unit, const char* description) {
  group.set_dataset_attr(dataset, "unit", unit);
  group.set_dataset_attr(dataset, "unitSI", 1.0);
  group.set_dataset_attr(dataset, "description", description);
}

}  // namespace

void Mesh::save_fields(h5::Group& group) const {
  group.write("origin", std::span<const double>(origin_));
  describe(group, "origin", "m", "the point the vertices are offsets from, in double precision");
  group.write("vertices", std::span<const float>(vertices_), {vertex_count(), 3});
  describe(group, "vertices", "m",
           "offsets from origin: a vertex is origin + vertices[i] (add them in double precision)");
  group.set_dataset_attr("vertices", "offset_from", "origin");
  std::vector<std::int32_t> indices(triangles_.begin(), triangles_.end());
  group.write("triangles", std::span<const std::int32_t>(indices), {triangle_count(), 3});
  describe(group, "triangles", "1", "vertex indices from 0, counter-clockwise seen from outside the water");
  if (has_normals()) {
    group.write("normals", std::span<const float>(normals_), {vertex_count(), 3});
    describe(group, "normals", "1", "unit vertex normals, pointing out of the water");
  }
}

void Mesh::hash_fields(Hasher& hasher) const {
  for (double v : origin_) hasher.f64(v);
  hasher.u64(vertices_.size()).f32s(vertices_);
  hasher.u64(triangles_.size()).bytes(triangles_.data(), triangles_.size() * sizeof(std::uint32_t));
  hasher.u64(normals_.size()).f32s(normals_);
}

std::optional<std::string> Mesh::find_non_finite() const {
  for (double v : origin_) {
    if (!std::isfinite(v)) return std::string("the mesh origin is not finite");
  }
  for (std::size_t i = 0; i < vertices_.size(); ++i) {
    if (!std::isfinite(vertices_[i])) return "vertex " + std::to_string(i / 3) + " is not finite";
  }
  for (std::size_t i = 0; i < normals_.size(); ++i) {
    if (!std::isfinite(normals_[i])) return "the normal of vertex " + std::to_string(i / 3) + " is not finite";
  }
  return std::nullopt;
}

std::string Mesh::summary() const {
  return "mesh " + std::to_string(vertex_count()) + " vertices, " + std::to_string(triangle_count()) + " triangles";
}

ValuePtr Mesh::load(const h5::Group& group) {
  if (!group.has_attr("type") || group.attr_string("type") != type())
    throw_load_error("mesh", group.where(), "is not a mesh (attribute 'type' is not 'mesh')");
  const auto origin = group.read<double>("origin");
  if (origin.size() != 3) throw_load_error("mesh", group.where(), "'origin' does not hold 3 numbers");
  auto vertices = group.read<float>("vertices");
  const auto indices = group.read<std::int32_t>("triangles");
  std::vector<std::uint32_t> triangles(indices.size());
  for (std::size_t i = 0; i < indices.size(); ++i) {
    if (indices[i] < 0) throw_load_error("mesh", group.where(), "a triangle has a negative vertex index");
    triangles[i] = static_cast<std::uint32_t>(indices[i]);
  }
  std::vector<float> normals;
  if (group.has("normals")) normals = group.read<float>("normals");
  try {
    return std::make_shared<Mesh>(std::array<double, 3>{origin[0], origin[1], origin[2]}, std::move(vertices),
                                  std::move(triangles), std::move(normals));
  } catch (const std::invalid_argument& e) {
    throw_load_error("mesh", group.where(), e.what());
  }
}

double Mesh::signed_volume() const {
  double volume = 0.0;
  for (std::size_t t = 0; t < triangles_.size(); t += 3) {
    const float* a = &vertices_[3 * triangles_[t]];
    const float* b = &vertices_[3 * triangles_[t + 1]];
    const float* c = &vertices_[3 * triangles_[t + 2]];
    // a . (b x c) / 6
    const double bx = b[0], by = b[1], bz = b[2], cx = c[0], cy = c[1], cz = c[2];
    volume += (a[0] * (by * cz - bz * cy) + a[1] * (bz * cx - bx * cz) + a[2] * (bx * cy - by * cx)) / 6.0;
  }
  return volume;
}

std::size_t Mesh::open_edges() const {
  std::vector<std::uint64_t> edges;
  edges.reserve(triangles_.size());
  for (std::size_t t = 0; t < triangles_.size(); t += 3) {
    for (int k = 0; k < 3; ++k) {
      std::uint64_t a = triangles_[t + k], b = triangles_[t + (k + 1) % 3];
      if (a > b) std::swap(a, b);
      edges.push_back(a << 32 | b);
    }
  }
  std::sort(edges.begin(), edges.end());
  std::size_t open = 0;
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i != 2) ++open;
    i = j;
  }
  return open;
}

std::vector<float> vertex_normals(std::span<const float> vertices, std::span<const std::uint32_t> triangles) {
  std::vector<double> sum(vertices.size(), 0.0);
  for (std::size_t t = 0; t < triangles.size(); t += 3) {
    const std::uint32_t i[3] = {triangles[t], triangles[t + 1], triangles[t + 2]};
    double e1[3], e2[3];
    for (int k = 0; k < 3; ++k) {
      e1[k] = static_cast<double>(vertices[3 * i[1] + k]) - vertices[3 * i[0] + k];
      e2[k] = static_cast<double>(vertices[3 * i[2] + k]) - vertices[3 * i[0] + k];
    }
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (std::uint32_t v : i) {
      for (int k = 0; k < 3; ++k) sum[3 * v + k] += n[k];  // |n| = twice the area: area-weighted
    }
  }
  std::vector<float> out(vertices.size(), 0.0f);
  for (std::size_t v = 0; v < vertices.size(); v += 3) {
    const double length = std::sqrt(sum[v] * sum[v] + sum[v + 1] * sum[v + 1] + sum[v + 2] * sum[v + 2]);
    if (length > 0.0) {
      for (int k = 0; k < 3; ++k) out[v + k] = static_cast<float>(sum[v + k] / length);
    } else {
      out[v + 2] = 1.0f;  // an isolated vertex: any unit vector
    }
  }
  return out;
}


}  // namespace spillway
