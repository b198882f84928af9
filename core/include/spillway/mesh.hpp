// A triangle mesh: one frame's water surface (MarchingCubes), or any surface a
// node makes. Like particle frames, vertices are float32 offsets from a double
// `origin`, so a mesh at 1e5 m keeps the precision of one at the world origin
// (what limits it is the mesh's extent, not its distance from 0).
//
// HDF5 layout (Mesh::save), in the value's group (docs/formats.md):
//   attribute "type"       "mesh"
//   dataset   "origin"     f64 [3]
//   dataset   "vertices"   f32 [N,3], offsets from origin, metres
//   dataset   "triangles"  i32 [M,3], vertex indices, counter-clockwise seen from
//                          outside (right-handed: the normal points out of the water)
//   dataset   "normals"    f32 [N,3], unit vertex normals (only when present)
// Each dataset also carries "unit", "unitSI" and "description" attributes, and "vertices"
// "offset_from" = "origin", as on particle frames (particles.hpp); loading reads none of them.
// Indices are stored as int32 (the HDF5 layer has no uint32); a mesh is limited
// to 2^31 - 1 vertices, which is about 25 GB of vertices.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway {

class Mesh final : public TypedValue<Mesh> {
 public:
  static constexpr const char* kTypeName = "mesh";
  /// Takes the arrays by move. `vertices` is N*3 offsets from `origin`, `triangles` M*3
  /// indices below N, `normals` empty or N*3. Throws std::invalid_argument naming what is
  /// wrong (a size that is not a multiple of 3, an index out of range, too many vertices).
  Mesh(std::array<double, 3> origin, std::vector<float> vertices, std::vector<std::uint32_t> triangles,
       std::vector<float> normals = {});
  /// An empty mesh (no vertices, no triangles) at `origin`.
  explicit Mesh(std::array<double, 3> origin = {0.0, 0.0, 0.0}) : origin_(origin) {}

  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const std::array<double, 3>& origin() const { return origin_; }
  std::size_t vertex_count() const { return vertices_.size() / 3; }
  std::size_t triangle_count() const { return triangles_.size() / 3; }
  bool empty() const { return triangles_.empty(); }
  bool has_normals() const { return !normals_.empty(); }
  std::span<const float> vertices() const { return vertices_; }
  std::span<const std::uint32_t> triangles() const { return triangles_; }
  std::span<const float> normals() const { return normals_; }
  /// origin + offset of vertex i, in double.
  std::array<double, 3> absolute_vertex(std::size_t i) const {
    return {origin_[0] + static_cast<double>(vertices_[3 * i + 0]),
            origin_[1] + static_cast<double>(vertices_[3 * i + 1]),
            origin_[2] + static_cast<double>(vertices_[3 * i + 2])};
  }
  /// The volume the mesh encloses (divergence theorem, in double, relative to the
  /// origin): positive for a closed mesh oriented outwards.
  double signed_volume() const;
  /// Number of edges used by other than exactly two triangles (0 for a closed 2-manifold).
  std::size_t open_edges() const;

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::array<double, 3> origin_;
  std::vector<float> vertices_;
  std::vector<std::uint32_t> triangles_;
  std::vector<float> normals_;
};

/// Area-weighted unit vertex normals of a triangle soup (N*3 vertices, M*3 indices),
/// accumulated in triangle order (deterministic).
std::vector<float> vertex_normals(std::span<const float> vertices, std::span<const std::uint32_t> triangles);

}  // namespace spillway
