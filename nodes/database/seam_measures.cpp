// Seam measures (see seam_measures.hpp).
#include "seam_measures.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace spillway::database {

namespace {
double dot(const std::array<double, 3>& a, const std::array<double, 3>& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
}  // namespace

std::size_t Slicing::bins() const {
  return hi > lo && width > 0.0 ? static_cast<std::size_t>(std::ceil((hi - lo) / width - 1e-9)) : 0;
}

std::vector<double> slice_counts(const FrameView& f, const Slicing& s, bool weighted) {
  std::vector<double> out(s.bins(), 0.0);
  for (std::size_t i = 0; i < f.ids.size(); ++i) {
    const double u = dot(f.x(i), s.axis);
    if (u < s.lo || u >= s.hi) continue;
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
    const double u = dot(f.x(i), within.axis);
    if (u < within.lo || u >= within.hi) continue;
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
