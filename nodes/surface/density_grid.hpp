// The surface of a particle frame: the splatted density field (a sparse OpenVDB
// grid, held by the `volume` value type) and its isosurface (a Mesh).
//
// OpenVDB stays inside density_grid.cpp: this header only forward-declares the
// grid, so the node, the Writer and the tests compile without its headers.
//
// The field. Each particle j adds its isotropic poly6 kernel (Müller et al. 2003),
// normalised so that it integrates to 1,
//     W(r, h) = 315 / (64 pi h^9) (h^2 - r^2)^3   for r < h, else 0,
// times its cross-fade weight w_j (1 when the frame has no weights) and the rest
// volume of one particle V = spacing^3:
//     phi(x) = sum_j w_j V W(|x - x_j|, h).
// phi is thus a fluid fraction: about 1 inside water at rest (the kernel sum
// approximates 1/V there), 0 far outside, and, for a flat surface, 0.5 exactly
// where the continuum water ends (half the kernel's support lies in the water).
// Hence the default iso level 0.5: half the rest value of the normalised kernel
// sum. Two groups overlapping with weights w and 1 - w sum to the same field as
// one group, so a cross-fade has no seam.
//
// Precision. The grid's transform is local to the frame's origin: voxel (i,j,k)
// is centred at origin + (i,j,k) * voxel_size, and vertices come out as float
// offsets from that origin (the Mesh's origin), so a frame at 1e5 m meshes as
// precisely as one at 0.
//
// The level set. With keep_level_set, MarchingCubes also returns a narrow-band signed
// distance field of the surface: negative inside the water, |value| the distance to the
// mesh in metres on the voxels within level_set_half_width voxels of it, +/- the
// background (half width x voxel size) beyond, OpenVDB class GRID_LEVEL_SET. It is built
// from the mesh (openvdb::tools::meshToLevelSet on volumeToMesh's own points, triangles
// and quads), not from the fluid fraction: phi - iso is not a distance (its slope at the
// surface depends on the kernel radius and on the local particle density), so making a
// level set of it would need a reinitialisation (a PDE solve) that only approximates the
// zero crossing; the distance to the mesh is exact, its zero crossing is the very surface
// written to .ply/.obj, and the mesh is closed (which meshToLevelSet's sign needs). The
// grid shares the density's index space: voxel (i,j,k) at origin + (i,j,k) * voxel_size.
//
// HDF5 layout of a `volume` (Volume::save), in the value's group:
//   attribute "type"        "volume"
//   attribute "kind"        "density" (the field above), "level_set" (the signed distance)
//                           or "empty" (no grid was kept)
//   attribute "voxel_size"  f64, metres
//   dataset   "origin"      f64 [3]: voxel (0,0,0) is centred here
//   dataset   "vdb"         u8 [bytes]: an OpenVDB stream (openvdb::io::Stream) holding the one
//                           grid, "density" (fog volume) or "surface" (level set), its transform
//                           local to the origin (not for "empty")
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"

namespace spillway::surface {

struct VolumeGrid;  // an openvdb::FloatGrid::Ptr, defined in density_grid.cpp

/// What a Volume's grid holds.
enum class VolumeKind {
  Density,   ///< the fluid fraction phi (fog volume, background 0)
  LevelSet,  ///< the narrow-band signed distance to the surface, negative inside (level set)
};

/// A scalar field on a sparse grid (an OpenVDB FloatGrid), placed at a double origin.
class Volume final : public TypedValue<Volume> {
 public:
  static constexpr const char* kTypeName = "volume";
  /// An empty volume (no grid), e.g. when MarchingCubes was not asked to keep its field.
  Volume(std::array<double, 3> origin, double voxel_size);
  Volume(std::array<double, 3> origin, double voxel_size, std::shared_ptr<const VolumeGrid> grid,
         VolumeKind kind = VolumeKind::Density);

  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  bool empty() const { return grid_ == nullptr; }
  VolumeKind kind() const { return kind_; }
  /// The HDF5 "kind" attribute: "density", "level_set", or "empty" when there is no grid.
  std::string kind_name() const;
  const std::array<double, 3>& origin() const { return origin_; }
  double voxel_size() const { return voxel_size_; }
  std::size_t active_voxels() const;
  /// The field at a point given as an offset from origin() (trilinear). Inactive voxels
  /// hold the background: 0 for a density, -/+ half width x voxel size inside/outside the
  /// band for a level set; 0 for an empty volume.
  double sample(const std::array<double, 3>& offset) const;
  const std::shared_ptr<const VolumeGrid>& grid() const { return grid_; }

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::array<double, 3> origin_;
  double voxel_size_;
  std::shared_ptr<const VolumeGrid> grid_;
  VolumeKind kind_ = VolumeKind::Density;
};

/// Writes `volume` to an OpenVDB file: one FloatGrid, named "density" (class fog volume)
/// for a density or "surface" (class level set) for a level set, its transform placing
/// voxels at their absolute positions (the origin added in double), with metadata
/// "spillway_origin". An empty volume writes a file with an empty "density" grid.
/// Not atomic (the Writer writes a temporary and renames). Throws std::runtime_error.
void write_volume_vdb(const Volume& volume, const std::filesystem::path& file);

struct SurfaceSettings {
  double kernel_radius = 0.04;        ///< h, metres
  double voxel_size = 0.01;           ///< metres
  double iso = 0.5;                   ///< level of the fluid fraction phi
  double particle_spacing = 0.02;     ///< rest spacing: V = spacing^3
  int smoothing = 0;                  ///< Gaussian filter passes over the field before meshing
  double memory_limit_mb = 4096;      ///< refuse a frame whose grid would need more
  bool normals = false;               ///< compute per-vertex normals
  bool keep_density = false;          ///< return the field as a Volume
  bool keep_level_set = false;        ///< return the surface's signed distance as a Volume
  double level_set_half_width = 3.0;  ///< narrow band half width, voxels (OpenVDB's default)
  /// The straightforward path: each leaf gathered on its own, volumeToMesh over the whole
  /// grid, its output copied. The same mesh and field as the default, only slower: what the
  /// tests check the default (dense blocks of leaves, the mesher on a narrow band) against.
  bool simple = false;
};

struct SurfaceResult {
  std::shared_ptr<const Mesh> mesh;
  std::shared_ptr<const Volume> density;    ///< empty Volume unless keep_density
  std::shared_ptr<const Volume> level_set;  ///< empty Volume unless keep_level_set
  std::size_t active_voxels = 0;
  std::size_t leaves = 0;
  std::size_t band_leaves = 0;       ///< the leaves the mesher visited (all of them on the simple path)
  std::size_t level_set_voxels = 0;  ///< active voxels of the level set's band (0 unless kept)
  double estimated_bytes = 0.0;      ///< the memory guard's estimate (the band's included when kept)
  double splat_seconds = 0.0, mesh_seconds = 0.0, level_set_seconds = 0.0;
  double mesher_seconds = 0.0;  ///< volumeToMesh alone (part of mesh_seconds): it takes no interrupter
};

/// A frame whose grid would exceed SurfaceSettings::memory_limit_mb, refused before
/// the grid is allocated. what() gives the estimate, `hint` what to change.
class SurfaceTooLarge : public std::runtime_error {
 public:
  SurfaceTooLarge(const std::string& message, std::string what_to_change, double bytes)
      : std::runtime_error(message), hint(std::move(what_to_change)), estimated_bytes(bytes) {}
  std::string hint;
  double estimated_bytes;
};

/// Bytes per active voxel the memory guard counts: the float value, the voxel's share of
/// its leaf's masks, and the mesher's per-voxel sign flags and point indices.
inline constexpr double kSurfaceBytesPerVoxel = 12.0;
/// Bytes per voxel of a level set's band: the float distance, meshToLevelSet's int32
/// closest-primitive index and its leaf masks. The band is estimated, after meshing, as
/// the mesh area / voxel^2 x (2 x half width + 1) voxels (exact for a flat sheet).
inline constexpr double kLevelSetBytesPerVoxel = 16.0;

/// Splats `particles` into the field and meshes its `iso` surface (parallel with oneTBB;
/// the result does not depend on the number of threads). With keep_level_set, also the
/// signed distance to the mesh (see the top of this file). Throws SurfaceTooLarge (see
/// above; for the level set's band, checked after meshing), std::invalid_argument on bad
/// settings. An empty frame gives an empty mesh (and, kept, an empty level set: all outside).
SurfaceResult mesh_particles(const Particles& particles, const SurfaceSettings& settings);

}  // namespace spillway::surface
