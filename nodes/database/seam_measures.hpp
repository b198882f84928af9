// Seam measures in space (SequenceQuality's work, as free functions for the node and tests): the
// endless frames' weighted particle counts in slices along the flow, against the source's steady frames.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace spillway::database {

/// One frame as the measures read it: absolute positions are origin + positions.
struct FrameView {
  std::array<double, 3> origin{};
  std::span<const std::uint64_t> ids;
  std::span<const float> positions, velocities;
  std::span<const float> weight;  ///< empty: every particle weighs 1
  double w(std::size_t i) const { return weight.empty() ? 1.0 : static_cast<double>(weight[i]); }
  std::array<double, 3> x(std::size_t i) const {
    return {origin[0] + positions[3 * i], origin[1] + positions[3 * i + 1], origin[2] + positions[3 * i + 2]};
  }
};

/// Arc length along a polyline (a flow's mean path), for flows that turn: a point's coordinate is the arc
/// length of its nearest point on the path; points farther than `reach` from it have none (NaN).
class PathCoordinate {
 public:
  PathCoordinate(std::vector<std::array<double, 3>> points, double reach);
  double operator()(const std::array<double, 3>& x) const;
  double length() const { return arc_.empty() ? 0.0 : arc_.back(); }
  std::size_t points() const { return points_.size(); }

 private:
  double along_segment(std::size_t k, const std::array<double, 3>& x, double& distance2) const;
  std::vector<std::array<double, 3>> points_;
  std::vector<double> arc_;
  double reach_, voxel_;
  std::array<double, 3> lower_{};
  std::array<std::size_t, 3> dims_{};
  std::vector<std::int32_t> nearest_;  ///< per voxel, the segment nearest its centre
};

/// Bins of `width` metres along the unit `axis` (or, when `path` is set, along its arc length) over [lo, hi).
struct Slicing {
  std::array<double, 3> axis{1.0, 0.0, 0.0};
  double lo = 0.0, hi = 1.0, width = 0.05;
  const PathCoordinate* path = nullptr;
  std::size_t bins() const;
  double coordinate(const std::array<double, 3>& x) const;
};

/// Weighted (or unweighted) particle counts per bin.
std::vector<double> slice_counts(const FrameView& f, const Slicing& s, bool weighted = true);

/// Signed flux through the plane (point, unit normal) between two frames: the weight (at b) of every
/// particle, matched by id, that crossed it along the normal, minus those that crossed against it.
double signed_flux(const FrameView& a, const FrameView& b, const std::array<double, 3>& point,
                   const std::array<double, 3>& normal);

/// Histogram of `n` bins over [lo, hi) of the speed (or the vertical velocity) of the particles within the
/// slicing's range along its axis, weighted, normalized to sum 1 (values outside [lo, hi) in the end bins).
std::vector<double> histogram(const FrameView& f, const Slicing& within, double lo, double hi, std::size_t n, bool vertical);

/// The q-quantile (0..1) of v (v is reordered).
double quantile(std::vector<double>& v, double q);

/// Solid spheres (centre, radius): how many particles lie deeper than `depth` inside any, and the deepest.
struct SolidDepth {
  std::size_t deeper = 0;
  double max_depth = 0.0;
};
SolidDepth solid_depth(const FrameView& f, std::span<const double> spheres, double depth);

/// Per-bin statistics over frames of ratio counts / reference (bins with reference >= min only).
struct RatioStats {
  double p01 = 0.0, p99 = 0.0, max = 0.0;
  double thin_share = 0.0;  ///< share of frames with a bin under `thin` of the reference
};
RatioStats ratio_stats(const std::vector<std::vector<double>>& counts, const std::vector<double>& reference,
                       double min, double thin);

}  // namespace spillway::database
