// Boundary particles from a closed triangle mesh (OBJ, PLY or OFF), sampled as a
// shell on the lattice of shapes.hpp. The mesh is loaded and checked with CGAL
// (mesh_boundary.cpp is the only file that includes CGAL headers).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <optional>
#include <string>
#include <vector>

#include "boundary.hpp"  // Aabb
#include "shapes.hpp"    // LatticeSpec

namespace spillway::sph {

/// Which side of the closed mesh is solid.
enum class MeshRole {
  obstacle,   ///< solid inside the closed mesh (a rock, a pier): the band inside the surface
  container,  ///< fluid inside the closed mesh (a tank, a basin): the band outside the surface
};

/// Where the mesh is, how it is placed, and the lattice to sample it on.
struct MeshBoundaryOptions {
  /// The mesh file: .obj, .ply (ASCII or binary) or .off, extension case-insensitive.
  std::string path;
  MeshRole role = MeshRole::obstacle;
  LatticeSpec lattice;
  /// Vertex positions are p * scale + translate (metres); scale > 0 (0.001 for a mesh in millimetres).
  double scale = 1.0;
  std::array<double, 3> translate{0.0, 0.0, 0.0};
  /// The simulation domain. When given, a mesh whose (placed) bounding box does not
  /// overlap it is an error (usually a wrong scale or translate). Samples are not clipped to it.
  std::optional<Aabb> domain;
};

/// What inspect_mesh() found.
struct MeshInfo {
  std::size_t vertices = 0;  ///< distinct vertices after merging duplicates
  std::size_t faces = 0;     ///< polygons as in the file (a quad counts as one face)
  /// Every edge is shared by exactly two faces and the faces form one
  /// consistently orientable 2-manifold surface (per connected part): what
  /// sample_mesh_boundary() requires to tell inside from outside.
  bool closed = false;
  Aabb bounds;  ///< the bounding box of the placed vertices (scale and translate applied), metres
};

/// Loads the mesh of `options.path`, places it (scale, translate) and checks it,
/// without sampling. Returns its vertex and face counts, whether it is closed
/// and manifold (an open or non-manifold mesh is reported, not thrown), and its
/// bounding box. Throws std::invalid_argument, with a message starting
/// "mesh '<path>': ", when the file is missing or unreadable, has an unknown
/// extension, cannot be parsed, has no faces, has a face with fewer than three
/// vertices or an out-of-range vertex index, has a non-finite vertex (after
/// placing), when scale or translate is invalid, or when `domain` is given and
/// the mesh lies entirely outside it.
MeshInfo inspect_mesh(const MeshBoundaryOptions& options);

/// Boundary particles of a closed mesh: every lattice point within the mesh
/// bounding box grown by layers * spacing whose Euclidean distance to the
/// surface is in (0, layers * spacing] and that lies inside the mesh
/// (MeshRole::obstacle) or outside it (MeshRole::container). Faces are
/// triangulated; distances come from a CGAL AABB tree, inside/outside from
/// CGAL::Side_of_triangle_mesh. Classification runs in parallel (oneTBB); the
/// output is N*3 interleaved xyz in lattice raster order (z slowest), the same
/// order as the primitives of shapes.hpp, and deterministic. Throws
/// std::invalid_argument on everything inspect_mesh() throws on, and also when
/// the mesh is not closed or not 2-manifold (the message counts the border or
/// non-manifold edges and names one), on an invalid lattice, or when the
/// sample count exceeds lattice.max_particles (estimated from the surface area
/// before sampling, and checked exactly while sampling).
std::vector<double> sample_mesh_boundary(const MeshBoundaryOptions& options);

/// For each of `points` (N*3 xyz, metres): 1 when it lies in the mesh's solid
/// (inside the closed mesh for MeshRole::obstacle, outside it for
/// MeshRole::container), else 0. Loads and checks the mesh as
/// sample_mesh_boundary() does (the lattice is not used) and throws as it does.
/// The solver uses it to leave out water emitted inside an obstacle.
std::vector<std::uint8_t> mesh_solid_contains(const MeshBoundaryOptions& options, std::span<const double> points);

}  // namespace spillway::sph
