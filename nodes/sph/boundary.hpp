// Boundary geometry sampled as boundary particles (Akinci et al. 2012,
// "Versatile rigid-fluid coupling for incompressible SPH", ACM TOG 31(4)).
//
// A primitive is turned into a cloud of static particle positions by a free
// function; the solver then gives each boundary particle its volume
// psi_b = rho0 / sum_k W_bk (sum over the boundary particles, itself included),
// so the sampling need not be uniform. Other primitives (open channel, ledge,
// cylinder, arc pipe, triangle meshes) are further functions of the same shape.
#pragma once

#include <array>
#include <vector>

namespace spillway::sph {

/// An axis-aligned box [lower, upper] in metres.
struct Aabb {
  std::array<double, 3> lower{0.0, 0.0, 0.0};
  std::array<double, 3> upper{0.0, 0.0, 0.0};
};

/// Boundary particles of a box container with an open top (+z up): a floor
/// below `inner.lower[2]` and four walls outside the inner box, up to
/// `inner.upper[2]`, `layers` particles thick. Particle centres sit half a
/// spacing outside the inner faces, so a fluid lattice filling the inner box
/// from half a spacing inside keeps one spacing from the walls. The spacing on
/// each axis is the inner extent divided by round(extent / spacing), so it is
/// within a factor of the requested one even for extents that are not
/// multiples of it. Returns N*3 interleaved xyz. Throws std::invalid_argument
/// on a non-positive spacing or layers, or an inner box thinner than a spacing.
std::vector<double> sample_box_container(const Aabb& inner, double spacing, int layers = 1);

/// Fluid particles on a cubic lattice filling `box`, centres half a spacing
/// inside its faces (round(extent / spacing) per axis). Returns N*3 xyz.
/// Throws std::invalid_argument on a non-positive spacing or an empty box.
std::vector<double> sample_box_lattice(const Aabb& box, double spacing);

}  // namespace spillway::sph
