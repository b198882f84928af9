// Box flow measurements (see capture.hpp).
#include "capture.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace spillway::database {

namespace {

/// The parameter in [0, 1] at which the segment a -> b enters the box (b inside), by the slab method.
double entry_fraction(const std::array<double, 3>& a, const std::array<double, 3>& b, const Box& box) {
  double t_in = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double d = b[k] - a[k];
    if (std::abs(d) < 1e-15) continue;  // parallel to this slab: a is inside it (b is) or never enters
    const double t0 = (box.lower[k] - a[k]) / d, t1 = (box.upper[k] - a[k]) / d;
    t_in = std::max(t_in, std::min(t0, t1));
  }
  return std::clamp(t_in, 0.0, 1.0);
}

/// Whether the segment a -> b, both ends outside the box, passes through it; t_in is where it enters.
bool passes_through(const std::array<double, 3>& a, const std::array<double, 3>& b, const Box& box, double& t_in) {
  double lo = 0.0, hi = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double d = b[k] - a[k];
    if (std::abs(d) < 1e-15) {
      if (a[k] < box.lower[k] || a[k] > box.upper[k]) return false;
      continue;
    }
    const double t0 = (box.lower[k] - a[k]) / d, t1 = (box.upper[k] - a[k]) / d;
    lo = std::max(lo, std::min(t0, t1));
    hi = std::min(hi, std::max(t0, t1));
    if (lo > hi) return false;
  }
  t_in = lo;
  return true;
}

}  // namespace

BoxFlow measure_box_flow(const ParticleFrames& frames, const Box& box) {
  BoxFlow out;
  const std::size_t n_frames = frames.size();
  out.in_flight.assign(n_frames, 0.0);
  out.entries.assign(n_frames, 0.0);
  out.speed.assign(n_frames, 0.0);
  std::unordered_map<std::uint64_t, std::array<double, 3>> previous, current;
  for (std::size_t f = 0; f < n_frames; ++f) {
    const Particles& p = frames.frame(f);
    out.in_flight[f] = static_cast<double>(p.size());
    current.clear();
    current.reserve(p.size());
    double speed_sum = 0.0;
    std::size_t inside = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const auto x = p.absolute_position(i);
      const std::uint64_t id = p.ids()[i];
      current.emplace(id, x);
      if (const auto seen = out.last_seen.find(id); seen != out.last_seen.end()) seen->second = static_cast<std::int64_t>(f);
      if (!box.contains(x)) {
        // Water faster than the box's depth per frame can cross it between two frames: it entered all the
        // same (a box one frame's travel deep missed 6% of the curved pipe's water at water's viscosity).
        const auto before = previous.find(id);
        double t_in = 0.0;
        if (before != previous.end() && !out.entry.count(id) && !box.contains(before->second) &&
            passes_through(before->second, x, box, t_in)) {
          out.entry.emplace(id, static_cast<double>(f) - 1.0 + t_in);
          out.last_seen.emplace(id, static_cast<std::int64_t>(f));
          out.entries[f] += 1.0;
        }
        continue;
      }
      const auto v = p.velocity(i);
      speed_sum += std::sqrt(double(v[0]) * v[0] + double(v[1]) * v[1] + double(v[2]) * v[2]);
      ++inside;
      if (out.entry.count(id)) continue;
      const auto before = previous.find(id);
      double t = static_cast<double>(f);
      if (before != previous.end() && !box.contains(before->second)) {
        t = static_cast<double>(f) - 1.0 + entry_fraction(before->second, x, box);
      }
      out.entry.emplace(id, t);
      out.last_seen.emplace(id, static_cast<std::int64_t>(f));
      out.entries[f] += 1.0;
    }
    out.speed[f] = inside ? speed_sum / static_cast<double>(inside) : 0.0;
    std::swap(previous, current);
  }
  std::vector<double> travel;
  for (const auto& [id, last] : out.last_seen)
    if (last + 1 < static_cast<std::int64_t>(n_frames)) travel.push_back(static_cast<double>(last) - out.entry.at(id));
  if (!travel.empty()) {
    const auto at = travel.begin() + static_cast<std::ptrdiff_t>(0.99 * static_cast<double>(travel.size() - 1));
    std::nth_element(travel.begin(), at, travel.end());
    out.travel_p99 = std::max(0.0, *at);
  }
  return out;
}

double half_change(const std::vector<double>& v, std::size_t begin, std::size_t end) {
  end = std::min(end, v.size());
  if (end <= begin + 1) return 0.0;
  const std::size_t mid = begin + (end - begin) / 2;
  double a = 0.0, b = 0.0;
  for (std::size_t i = begin; i < mid; ++i) a += v[i];
  for (std::size_t i = mid; i < end; ++i) b += v[i];
  a /= static_cast<double>(mid - begin);
  b /= static_cast<double>(end - mid);
  const double mean = 0.5 * (a + b);
  return mean > 0.0 ? std::abs(b - a) / mean : (a == b ? 0.0 : std::numeric_limits<double>::infinity());
}

Steadiness steadiness(const BoxFlow& flow, std::size_t begin, std::size_t end) {
  return {half_change(flow.in_flight, begin, end), half_change(flow.entries, begin, end),
          half_change(flow.speed, begin, end)};
}

std::size_t steady_start(const BoxFlow& flow, std::size_t length, std::size_t tail, double tolerance, bool& found,
                         std::size_t from) {
  const std::size_t n = flow.in_flight.size();
  found = false;
  std::size_t best = 0;
  double best_worst = std::numeric_limits<double>::infinity();
  for (std::size_t s = from; s + length + tail <= n; ++s) {
    if (flow.entries[s] <= 0.0 && flow.speed[s] <= 0.0) continue;  // no water at the box yet
    const double w = steadiness(flow, s, s + length).worst();
    if (w <= tolerance) {
      found = true;
      return s;
    }
    if (w < best_worst) {
      best_worst = w;
      best = s;
    }
  }
  return best;
}

}  // namespace spillway::database
