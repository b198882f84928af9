// Seam measures (see seam_measures.hpp).
#include "seam_measures.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace spillway::database {

namespace {
double dot(const std::array<double, 3>& a, const std::array<double, 3>& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
}  // namespace

PathCoordinate::PathCoordinate(std::vector<std::array<double, 3>> points, double reach)
    : points_(std::move(points)), reach_(reach) {
  arc_.assign(points_.size(), 0.0);
  for (std::size_t k = 1; k < points_.size(); ++k) {
    double d = 0.0;
    for (int a = 0; a < 3; ++a) d += (points_[k][a] - points_[k - 1][a]) * (points_[k][a] - points_[k - 1][a]);
    arc_[k] = arc_[k - 1] + std::sqrt(d);
  }
  if (points_.size() < 2) return;
  // A voxel table of the nearest segment, so a lookup is O(1) plus a local refinement.
  std::array<double, 3> upper{};
  for (int a = 0; a < 3; ++a) {
    lower_[a] = upper[a] = points_[0][a];
    for (const auto& p : points_) {
      lower_[a] = std::min(lower_[a], p[a]);
      upper[a] = std::max(upper[a], p[a]);
    }
    lower_[a] -= reach_;
    upper[a] += reach_;
  }
  voxel_ = std::max(0.01, std::max({upper[0] - lower_[0], upper[1] - lower_[1], upper[2] - lower_[2]}) / 200.0);
  for (int a = 0; a < 3; ++a) dims_[a] = static_cast<std::size_t>(std::ceil((upper[a] - lower_[a]) / voxel_)) + 1;
  nearest_.assign(dims_[0] * dims_[1] * dims_[2], -1);
  for (std::size_t i = 0; i < dims_[0]; ++i)
    for (std::size_t j = 0; j < dims_[1]; ++j)
      for (std::size_t k = 0; k < dims_[2]; ++k) {
        const std::array<double, 3> c{lower_[0] + (static_cast<double>(i) + 0.5) * voxel_,
                                      lower_[1] + (static_cast<double>(j) + 0.5) * voxel_,
                                      lower_[2] + (static_cast<double>(k) + 0.5) * voxel_};
        double best = 1e300;
        for (std::size_t seg = 0; seg + 1 < points_.size(); ++seg) {
          double d2 = 0.0;
          along_segment(seg, c, d2);
          if (d2 < best) {
            best = d2;
            nearest_[(i * dims_[1] + j) * dims_[2] + k] = static_cast<std::int32_t>(seg);
          }
        }
      }
}

double PathCoordinate::along_segment(std::size_t k, const std::array<double, 3>& x, double& distance2) const {
  const auto& a = points_[k];
  const auto& b = points_[k + 1];
  std::array<double, 3> ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ax{x[0] - a[0], x[1] - a[1], x[2] - a[2]};
  const double len2 = dot(ab, ab);
  const double t = len2 > 0.0 ? std::clamp(dot(ax, ab) / len2, 0.0, 1.0) : 0.0;
  distance2 = 0.0;
  for (int i = 0; i < 3; ++i) distance2 += (ax[i] - t * ab[i]) * (ax[i] - t * ab[i]);
  return arc_[k] + t * (arc_[k + 1] - arc_[k]);
}

double PathCoordinate::operator()(const std::array<double, 3>& x) const {
  if (points_.size() < 2) return std::nan("");
  std::array<std::size_t, 3> v{};
  for (int a = 0; a < 3; ++a) {
    const double c = (x[a] - lower_[a]) / voxel_;
    if (c < 0.0 || c >= static_cast<double>(dims_[a])) return std::nan("");
    v[a] = static_cast<std::size_t>(c);
  }
  const std::int32_t guess = nearest_[(v[0] * dims_[1] + v[1]) * dims_[2] + v[2]];
  if (guess < 0) return std::nan("");
  double best = 1e300, s = 0.0;
  const std::size_t from = static_cast<std::size_t>(std::max(0, guess - 3));
  const std::size_t to = std::min(points_.size() - 1, static_cast<std::size_t>(guess) + 4);
  for (std::size_t seg = from; seg < to; ++seg) {
    double d2 = 0.0;
    const double at = along_segment(seg, x, d2);
    if (d2 < best) {
      best = d2;
      s = at;
    }
  }
  return best <= reach_ * reach_ ? s : std::nan("");
}

double Slicing::coordinate(const std::array<double, 3>& x) const { return path ? (*path)(x) : dot(x, axis); }

std::size_t Slicing::bins() const {
  return hi > lo && width > 0.0 ? static_cast<std::size_t>(std::ceil((hi - lo) / width - 1e-9)) : 0;
}

std::vector<double> slice_counts(const FrameView& f, const Slicing& s, bool weighted) {
  std::vector<double> out(s.bins(), 0.0);
  for (std::size_t i = 0; i < f.ids.size(); ++i) {
    const double u = s.coordinate(f.x(i));
    if (!(u >= s.lo && u < s.hi)) continue;
    const auto b = static_cast<std::size_t>((u - s.lo) / s.width);
    if (b < out.size()) out[b] += weighted ? f.w(i) : 1.0;
  }
  return out;
}

double signed_flux(const FrameView& a, const FrameView& b, const std::array<double, 3>& point,
                   const std::array<double, 3>& normal) {
  std::unordered_map<std::uint64_t, double> side;
  side.reserve(a.ids.size());
  for (std::size_t i = 0; i < a.ids.size(); ++i) {
    const auto x = a.x(i);
    side[a.ids[i]] = dot({x[0] - point[0], x[1] - point[1], x[2] - point[2]}, normal);
  }
  double flux = 0.0;
  for (std::size_t i = 0; i < b.ids.size(); ++i) {
    const auto it = side.find(b.ids[i]);
    if (it == side.end()) continue;
    const auto x = b.x(i);
    const double now = dot({x[0] - point[0], x[1] - point[1], x[2] - point[2]}, normal);
    if (it->second < 0.0 && now >= 0.0) flux += b.w(i);
    else if (it->second >= 0.0 && now < 0.0) flux -= b.w(i);
  }
  return flux;
}

std::vector<double> histogram(const FrameView& f, const Slicing& within, double lo, double hi, std::size_t n, bool vertical) {
  std::vector<double> h(n, 0.0);
  double total = 0.0;
  for (std::size_t i = 0; i < f.ids.size(); ++i) {
    const double u = within.coordinate(f.x(i));
    if (!(u >= within.lo && u < within.hi)) continue;
    const float* v = &f.velocities[3 * i];
    const double q = vertical ? v[2] : std::sqrt(double(v[0]) * v[0] + double(v[1]) * v[1] + double(v[2]) * v[2]);
    const double w = f.w(i);
    total += w;
    const double t = (q - lo) / (hi - lo) * static_cast<double>(n);
    const auto b = static_cast<std::int64_t>(std::floor(t));
    h[static_cast<std::size_t>(std::clamp<std::int64_t>(b, 0, static_cast<std::int64_t>(n) - 1))] += w;
  }
  if (total > 0.0)
    for (double& x : h) x /= total;
  return h;
}

double quantile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto at = v.begin() + static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), at, v.end());
  return *at;
}

SolidDepth solid_depth(const FrameView& f, std::span<const double> spheres, double depth) {
  SolidDepth out;
  for (std::size_t i = 0; i < f.ids.size(); ++i) {
    if (f.w(i) <= 0.0) continue;
    const auto x = f.x(i);
    for (std::size_t s = 0; s + 3 < spheres.size(); s += 4) {
      const double d = std::sqrt((x[0] - spheres[s]) * (x[0] - spheres[s]) + (x[1] - spheres[s + 1]) * (x[1] - spheres[s + 1]) +
                                 (x[2] - spheres[s + 2]) * (x[2] - spheres[s + 2]));
      const double inside = spheres[s + 3] - d;
      out.max_depth = std::max(out.max_depth, inside);
      if (inside > depth) {
        ++out.deeper;
        break;
      }
    }
  }
  return out;
}

RatioStats ratio_stats(const std::vector<std::vector<double>>& counts, const std::vector<double>& reference,
                       double min, double thin) {
  RatioStats out;
  std::vector<double> ratios;
  std::size_t thin_frames = 0;
  for (const auto& frame : counts) {
    bool is_thin = false;
    for (std::size_t b = 0; b < frame.size() && b < reference.size(); ++b) {
      if (reference[b] < min) continue;
      const double r = frame[b] / reference[b];
      ratios.push_back(r);
      is_thin = is_thin || r < thin;
    }
    thin_frames += is_thin ? 1 : 0;
  }
  if (ratios.empty()) return out;
  out.max = *std::max_element(ratios.begin(), ratios.end());
  out.p01 = quantile(ratios, 0.01);
  out.p99 = quantile(ratios, 0.99);
  out.thin_share = counts.empty() ? 0.0 : static_cast<double>(thin_frames) / static_cast<double>(counts.size());
  return out;
}

}  // namespace spillway::database
