// Mesh files for Blender, Houdini, ParaView and MeshLab.
//
// PLY (binary little-endian):
//   comment lines: "Spillway mesh", the origin, and whether x y z are float or double
//   element vertex N: x y z absolute (origin + float32 offset, summed in double), `float`
//                     unless some |coordinate| > 1e4 m, then `double` (as for particles);
//                     nx ny nz (float) when the mesh has normals
//   element face M:   property list uchar uint vertex_indices (always 3)
// OBJ (text): a comment header, `v x y z` lines with absolute coordinates printed with
// the shortest digits that read back to the same double (so 1e5 m keeps its
// micrometres), `vn` lines when the mesh has normals, then `f a b c` (1-based, or
// `f a//a b//b c//c` with normals).
#pragma once

#include <filesystem>

#include "mesh.hpp"

namespace spillway::surface {

/// Writes `mesh` to `file` (created or truncated; not atomic: the Writer writes a
/// temporary and renames). Throws std::runtime_error on an I/O error.
void write_mesh_ply(const Mesh& mesh, const std::filesystem::path& file);
void write_mesh_obj(const Mesh& mesh, const std::filesystem::path& file);

}  // namespace spillway::surface
