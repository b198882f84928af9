// Binary little-endian PLY output (Stanford polygon format), read by ParaView,
// Blender, Houdini, MeshLab and CloudCompare: particle frames and meshes, with one
// header and vertex encoding for both. ParaView's PLY reader (5.11) keeps only x y z,
// normals, texture coordinates and colours, and numbers a series' steps 0, 1, 2…: the
// particle attributes below reach it through .vtp (vtp.hpp) instead.
//
// Particle layout: one `vertex` element per particle, with properties in this order
//   x y z        absolute positions (origin + float32 offset, summed in double);
//                `float` unless some |coordinate| > 1e4 m, then `double` (a float32
//                at 1e5 m only resolves ~8 mm). A header comment says which.
//   vx vy vz     float, m/s
//   id           uint (32-bit), when every id < 2^32; PLY has no 64-bit integer type,
//                so otherwise two uint properties id_hi id_lo, id = id_hi * 2^32 + id_lo
//   density      float, kg/m^3, when the frame has densities
//   weight       float, when the frame has cross-fade weights
// Header comments record the frame time and these choices.
//
// Mesh layout:
//   comment lines: "Spillway mesh", the origin, and whether x y z are float or double
//   element vertex N: x y z absolute as for particles; nx ny nz (float) when the mesh has normals
//   element face M:   property list uchar uint vertex_indices (always 3)
//
// The writers do not scan for NaN: the executor checks every node's outputs (Value::find_non_finite)
// where they are made, so what reaches a file is finite.
#pragma once

#include <filesystem>

#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"

namespace spillway::io {

/// Absolute coordinates above this magnitude are written as double.
inline constexpr double kPlyFloatCoordinateLimit = 1e4;

/// Writes `particles` to `file` (created or truncated; not atomic: the Writer writes to a temporary and
/// renames). Throws std::runtime_error on an I/O error.
void write_particles_ply(const Particles& particles, const std::filesystem::path& file);
/// Writes `mesh` to `file`, as write_particles_ply does.
void write_mesh_ply(const Mesh& mesh, const std::filesystem::path& file);

}  // namespace spillway::io
