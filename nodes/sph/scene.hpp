// The scene description that flows from Emitter and Boundary nodes into the
// SPHSolver: one table row per emitter or boundary, so that several chain
// (each node appends its row to the table on its optional `append` input).
//
// Rows are plain numbers and names (no NaN: unused fields are 0), so the scene
// is cached, hashed and printed like any table. Geometry is sampled only by the
// solver, which knows the particle spacing.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::sph {

using Vec3 = std::array<double, 3>;

/// One water source.
struct EmitterSpec {
  std::string kind;      ///< "block" (initial water at rest) or "inflow"
  std::string shape;     ///< inflow: "box" or "disk"; block: "box"
  Vec3 lower{}, upper{}; ///< block: the box filled with water
  Vec3 center{};         ///< inflow: centre of the inlet
  Vec3 direction{};      ///< inflow: unit flow direction (normal of the inlet)
  double width = 0.0, height = 0.0;  ///< box inlet: extent across the flow (width horizontal, height the other way)
  double radius = 0.0;   ///< disk inlet
  double speed = 0.0;    ///< inflow speed, m/s
  double start = 0.0, stop = 0.0;    ///< inflow emits for start <= t < stop
  double jitter = 0.0;   ///< random offset of each particle, a fraction of the spacing
  std::uint64_t seed = 0;
};

/// One boundary: a primitive or a triangle mesh.
struct BoundarySpec {
  std::string shape;     ///< box_container, open_channel, ledge, pipe, curved_pipe, box, sphere, cylinder, mesh
  std::string role;      ///< "container" or "obstacle" (meshes; primitives imply theirs)
  Vec3 a{}, b{};         ///< lower/upper corner, or pipe/cylinder end points, or sphere/arc centre (a)
  Vec3 axis{}, start_direction{};  ///< curved pipe
  double radius = 0.0, bend_radius = 0.0, angle = 0.0;
  double ledge_x = 0.0, drop = 0.0;
  std::string path;      ///< mesh file (absolute)
  double scale = 1.0;
  Vec3 translate{};
};

std::shared_ptr<Table> emitters_to_table(const std::vector<EmitterSpec>& rows);
std::vector<EmitterSpec> emitters_from_table(const Table& table);
std::shared_ptr<Table> boundaries_to_table(const std::vector<BoundarySpec>& rows);
std::vector<BoundarySpec> boundaries_from_table(const Table& table);

}  // namespace spillway::sph
