// VTK XML PolyData output (.vtp) for particle frames: what ParaView reads whole. Its PLY reader keeps
// only x y z, normals, texture coordinates and colours, so a particle PLY arrives there as bare points;
// a .vtp carries every attribute as a point array, and the frame's time, so a numbered series plays in
// seconds rather than in file indices.
//
// Layout (VTKFile type="PolyData" version="1.0", byte_order="LittleEndian", header_type="UInt64"):
//   an XML comment   the frame time, the origin, and whether points are Float32 or Float64
//   FieldData        TimeValue   Float64, 1 tuple: the frame's time, s (the name ParaView's XML readers
//                                take a file's time from)
//   Piece            NumberOfPoints = NumberOfVerts = N, one vertex cell per particle
//     PointData      velocity    Float32, 3 components, m/s (the active vectors)
//                    id          UInt64
//                    density     Float32, kg/m^3, when the frame has densities
//                    weight      Float32, when the frame has cross-fade weights
//     Points         absolute positions (origin + float32 offset, summed in double); Float32 unless
//                    some |coordinate| > 1e4 m, then Float64, the sums exactly
//     Verts          connectivity 0..N-1 and offsets 1..N, Int64
//   AppendedData     encoding="raw": "_", then each array in the order above as a UInt64 byte count
//                    followed by its little-endian values; every DataArray's `offset` counts from "_"
#pragma once

#include <filesystem>

#include "spillway/particles.hpp"

namespace spillway::io {

/// Absolute coordinates above this magnitude are written as Float64 (a float32 at 1e5 m resolves ~8 mm).
inline constexpr double kVtpFloatCoordinateLimit = 1e4;

/// Writes `particles` to `file` (created or truncated; not atomic: the Writer writes to a temporary and
/// renames). Throws std::runtime_error on an I/O error.
void write_particles_vtp(const Particles& particles, const std::filesystem::path& file);

}  // namespace spillway::io
