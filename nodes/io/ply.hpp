// Binary little-endian PLY output (Stanford polygon format), read by ParaView,
// Blender, Houdini, MeshLab and CloudCompare. Particles now; meshes later reuse
// the same header and body helpers.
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
#pragma once

#include <filesystem>

#include "spillway/particles.hpp"

namespace spillway::io {

/// Absolute coordinates above this magnitude are written as double.
inline constexpr double kPlyFloatCoordinateLimit = 1e4;

/// Writes `particles` to `file` (created or truncated; not atomic: the Writer
/// writes to a temporary and renames). Throws std::invalid_argument on a
/// non-finite number, std::runtime_error on an I/O error.
void write_particles_ply(const Particles& particles, const std::filesystem::path& file);

}  // namespace spillway::io
