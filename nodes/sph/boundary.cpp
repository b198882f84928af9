// Boundary sampling (see boundary.hpp).
#include "boundary.hpp"

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace spillway::sph {

namespace {

struct AxisLattice {
  std::int64_t cells = 0;
  double step = 0.0;
};

AxisLattice axis_lattice(double lower, double upper, double spacing, const char* what) {
  if (!std::isfinite(lower) || !std::isfinite(upper) || !(upper > lower)) {
    throw std::invalid_argument(std::string(what) + ": box bounds must be finite with upper > lower on every axis");
  }
  const double cells = std::round((upper - lower) / spacing);
  if (cells < 1.0) {
    throw std::invalid_argument(std::string(what) + ": box extent " + std::to_string(upper - lower) +
                                " m is thinner than one particle spacing (" + std::to_string(spacing) + " m)");
  }
  if (cells > 1e7) throw std::invalid_argument(std::string(what) + ": more than 1e7 particles along one axis");
  return {static_cast<std::int64_t>(cells), (upper - lower) / cells};
}

void check_spacing(double spacing, const char* what) {
  if (!(spacing > 0.0) || !std::isfinite(spacing)) {
    throw std::invalid_argument(std::string(what) + ": particle spacing must be positive and finite");
  }
}

}  // namespace

std::vector<double> sample_box_container(const Aabb& inner, double spacing, int layers) {
  constexpr const char* what = "box container";
  check_spacing(spacing, what);
  if (layers < 1 || layers > 8) throw std::invalid_argument("box container: layers must be in [1, 8]");
  std::array<AxisLattice, 3> ax;
  for (int a = 0; a < 3; ++a) ax[a] = axis_lattice(inner.lower[a], inner.upper[a], spacing, what);
  std::vector<double> out;
  const std::int64_t l = layers;
  for (std::int64_t k = -l; k < ax[2].cells; ++k) {  // open top: nothing at k >= cells
    for (std::int64_t j = -l; j < ax[1].cells + l; ++j) {
      for (std::int64_t i = -l; i < ax[0].cells + l; ++i) {
        const bool inside = i >= 0 && i < ax[0].cells && j >= 0 && j < ax[1].cells && k >= 0;
        if (inside) continue;
        out.push_back(inner.lower[0] + (static_cast<double>(i) + 0.5) * ax[0].step);
        out.push_back(inner.lower[1] + (static_cast<double>(j) + 0.5) * ax[1].step);
        out.push_back(inner.lower[2] + (static_cast<double>(k) + 0.5) * ax[2].step);
      }
    }
  }
  return out;
}

std::vector<double> sample_box_lattice(const Aabb& box, double spacing) {
  constexpr const char* what = "fluid block";
  check_spacing(spacing, what);
  std::array<AxisLattice, 3> ax;
  for (int a = 0; a < 3; ++a) ax[a] = axis_lattice(box.lower[a], box.upper[a], spacing, what);
  std::vector<double> out;
  out.reserve(static_cast<std::size_t>(3 * ax[0].cells * ax[1].cells * ax[2].cells));
  for (std::int64_t k = 0; k < ax[2].cells; ++k) {
    for (std::int64_t j = 0; j < ax[1].cells; ++j) {
      for (std::int64_t i = 0; i < ax[0].cells; ++i) {
        out.push_back(box.lower[0] + (static_cast<double>(i) + 0.5) * ax[0].step);
        out.push_back(box.lower[1] + (static_cast<double>(j) + 0.5) * ax[1].step);
        out.push_back(box.lower[2] + (static_cast<double>(k) + 0.5) * ax[2].step);
      }
    }
  }
  return out;
}

}  // namespace spillway::sph
