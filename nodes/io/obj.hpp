// Wavefront OBJ mesh files (text), for Blender, Houdini and MeshLab: a comment header,
// `v x y z` lines with absolute coordinates printed with the shortest digits that read
// back to the same double (so 1e5 m keeps its micrometres), `vn` lines when the mesh has
// normals, then `f a b c` (1-based, or `f a//a b//b c//c` with normals).
#pragma once

#include <filesystem>

#include "spillway/mesh.hpp"

namespace spillway::io {

/// Writes `mesh` to `file` (created or truncated; not atomic: the Writer writes a temporary and
/// renames). Throws std::runtime_error on an I/O error.
void write_mesh_obj(const Mesh& mesh, const std::filesystem::path& file);

}  // namespace spillway::io
