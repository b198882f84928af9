// The up axis of written files. Spillway's world is Z-up (gravity along -z, metres); Houdini,
// Maya and Wavefront OBJ importers (Blender's included, by default) take Y up. The Writer turns
// Z-up values to Y-up before any format sees them, so every format agrees.
#pragma once

#include <string>

#include "spillway/value.hpp"

namespace spillway::io {

/// Whether `type_name` is a value to_y_up can turn (particles, particle frames, meshes).
bool has_axes(const std::string& type_name);

/// The value turned from Z-up to Y-up, a rotation of -90 degrees about x: (x, y, z) -> (x, z, -y),
/// applied to origins, positions and velocities (particles) and to vertices and normals (meshes).
/// A rotation, not a mirror, so triangles keep their outward winding; the numbers are only swapped
/// and negated, so nothing is rounded. Throws std::invalid_argument for a value without axes.
ValuePtr to_y_up(const ValuePtr& value);

}  // namespace spillway::io
