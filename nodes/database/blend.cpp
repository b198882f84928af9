// Blending two particle databases (see blend.hpp).
#include "blend.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "assignment.hpp"
#include "spillway/hash.hpp"

namespace spillway::database {

namespace {

std::string num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

std::string size_text(const GroupDB& db) {
  std::string out;
  for (int i = 0; i < 3; ++i) {
    if (i) out += " x ";
    out += num(db.box_upper()[i] - db.box_lower()[i]);
  }
  return out + " m";
}

/// The row, relative to the capture row, at which particle k passes the box and switches: its own entry
/// time (a group with overlap margins holds water that passes up to a few frames before or after the group's
/// capture); 0 for a schema-1 group.
std::int64_t switch_offset(const Group& g, std::size_t k) {
  if (!g.has_entry()) return 0;
  const auto t = static_cast<std::int64_t>(std::llround(static_cast<double>(g.entry[k]) - 0.5 * g.duration));
  const auto c = static_cast<std::int64_t>(g.capture_row());
  return std::clamp<std::int64_t>(t, -c, static_cast<std::int64_t>(g.frames()) - 1 - c);
}

/// The mean velocity of a group's core at capture, in m per frame.
std::array<double, 3> mean_step(const Group& g, double fps) {
  std::array<double, 3> v{};
  double n = 0.0;
  for (std::size_t k = 0; k < g.size(); ++k) {
    if (!g.is_core(k)) continue;
    for (int i = 0; i < 3; ++i) v[i] += g.velocity_at_capture[3 * k + i];
    n += 1.0;
  }
  for (double& x : v) x = n > 0.0 ? x / n / fps : 0.0;
  return v;
}

/// The points matched between groups, in double, relative to the A origin (`shift` added): each particle's
/// position where it switches (it passes the box), moved back along the group's mean velocity by its entry
/// time, so that water that passed early or late matches water that passed as early or late.
std::vector<double> capture_points(const Group& g, const std::array<double, 3>& shift, double fps) {
  std::vector<double> out(3 * g.size());
  const auto step = mean_step(g, fps);
  for (std::size_t k = 0; k < g.size(); ++k) {
    const std::int64_t t = switch_offset(g, k);
    const float* x = g.position(static_cast<std::size_t>(static_cast<std::int64_t>(g.capture_row()) + t), k);
    for (int i = 0; i < 3; ++i) out[3 * k + i] = static_cast<double>(x[i]) + shift[i] - step[i] * static_cast<double>(t);
  }
  return out;
}

struct PairMatch {
  double cost = 0.0;
  std::vector<std::int32_t> partner;  ///< per A particle, its B particle (-1: none)
};

/// The points of a group's core (its own water) among `points` (3 per particle).
std::vector<double> core_points(const Group& g, const std::vector<double>& points) {
  std::vector<double> out;
  out.reserve(points.size());
  for (std::size_t k = 0; k < g.size(); ++k)
    if (g.is_core(k)) out.insert(out.end(), points.begin() + static_cast<std::ptrdiff_t>(3 * k),
                                 points.begin() + static_cast<std::ptrdiff_t>(3 * k + 3));
  return out;
}

PairMatch match_pair(const std::vector<double>& pa, const std::vector<double>& pb) {
  const std::size_t na = pa.size() / 3, nb = pb.size() / 3;
  PairMatch m;
  m.partner.assign(na, -1);
  if (na <= nb) {
    const auto c = squared_distance_costs(pa, pb);
    const Assignment as = solve_assignment(c, na, nb);
    for (std::size_t k = 0; k < na; ++k) m.partner[k] = static_cast<std::int32_t>(as.row_to_col[k]);
    m.cost = as.cost;
  } else {
    const auto c = squared_distance_costs(pb, pa);
    const Assignment as = solve_assignment(c, nb, na);
    for (std::size_t j = 0; j < nb; ++j) m.partner[static_cast<std::size_t>(as.row_to_col[j])] = static_cast<std::int32_t>(j);
    m.cost = as.cost;
  }
  return m;
}

Group blend_group(const Group& ga, const Group& gb, const std::vector<std::int32_t>& partner,
                  const std::array<double, 3>& shift, const BlendOptions& o) {
  const std::size_t n = ga.size();
  const std::int64_t ra = static_cast<std::int64_t>(ga.frames()), rb = static_cast<std::int64_t>(gb.frames());
  const std::int64_t ca = static_cast<std::int64_t>(ga.capture_row()), cb = static_cast<std::int64_t>(gb.capture_row());
  const std::int64_t w = o.window;
  std::int64_t rows = ra;
  for (std::size_t k = 0; k < n; ++k) {
    if (partner[k] < 0) continue;
    const auto m = static_cast<std::size_t>(partner[k]);
    rows = std::max(rows, ca + switch_offset(ga, k) + (rb - cb - switch_offset(gb, m)));
  }
  Group out;
  out.capture_frame = ga.capture_frame;
  out.first_frame = ga.first_frame;
  out.ids = ga.ids;
  out.velocity_at_capture = ga.velocity_at_capture;
  out.entry = ga.entry;  // the blended group keeps A's entry times and cross-fade
  out.core = ga.core;
  out.duration = ga.duration;  // velocities: from the blended positions (FrameAssembly's central differences)
  out.trajectory.assign(static_cast<std::size_t>(rows) * n * 3, 0.0f);
  out.alive.assign(static_cast<std::size_t>(rows) * n, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const std::int32_t m = partner[k];
    // The particle switches where it passes the box: row ca + tk of A, row cb + tm of its partner in B.
    const std::int64_t tk = switch_offset(ga, k), tm = m >= 0 ? switch_offset(gb, static_cast<std::size_t>(m)) : 0;
    for (std::int64_t r = 0; r < rows; ++r) {
      const std::size_t at = static_cast<std::size_t>(r) * n + k;
      const std::size_t row_a = static_cast<std::size_t>(std::min(r, ra - 1));
      const float* xa = ga.position(row_a, k);
      const bool alive_a = r < ra && ga.is_alive(static_cast<std::size_t>(r), k);
      const std::int64_t t = r - ca - tk;
      float* x = &out.trajectory[3 * at];
      if (m < 0 || t <= 0) {
        for (int i = 0; i < 3; ++i) x[i] = xa[i];
        out.alive[at] = alive_a ? 1 : 0;
        continue;
      }
      const std::int64_t r_b = cb + tm + t;  // > 0
      const std::size_t row_b = static_cast<std::size_t>(std::min(r_b, rb - 1));
      const float* xb = gb.position(row_b, static_cast<std::size_t>(m));
      const bool alive_b = r_b < rb && gb.is_alive(static_cast<std::size_t>(r_b), static_cast<std::size_t>(m));
      if (t < w) {
        const double s = blend_weight(o.weight, static_cast<double>(t) / static_cast<double>(w));
        // Past A's last recorded row (removed soon after the capture, e.g. at a pipe's end), A's position
        // goes on at its last recorded velocity, so that the blend has no kink where A's record stops.
        std::array<double, 3> pa{xa[0], xa[1], xa[2]};
        const std::int64_t last = ga.dies[k];
        if (r > last && last >= 1 && ga.is_alive(static_cast<std::size_t>(last - 1), k)) {
          const float* x1 = ga.position(static_cast<std::size_t>(last), k);
          const float* x0 = ga.position(static_cast<std::size_t>(last - 1), k);
          for (int i = 0; i < 3; ++i) {
            pa[i] = static_cast<double>(x1[i]) +
                    static_cast<double>(r - last) * (static_cast<double>(x1[i]) - static_cast<double>(x0[i]));
          }
        }
        if (o.path == BlendPath::Offset) {
          const float* a0 = ga.position(static_cast<std::size_t>(ca + tk), k);
          const float* b0 = gb.position(static_cast<std::size_t>(cb + tm), static_cast<std::size_t>(m));
          for (int i = 0; i < 3; ++i) {
            const double offset = static_cast<double>(a0[i]) - (static_cast<double>(b0[i]) + shift[i]);
            x[i] = static_cast<float>(static_cast<double>(xb[i]) + shift[i] + (1.0 - s) * offset);
          }
        } else {
          for (int i = 0; i < 3; ++i) {
            const double b = static_cast<double>(xb[i]) + shift[i];
            x[i] = static_cast<float>((1.0 - s) * pa[i] + s * b);
          }
        }
        out.alive[at] = (alive_a || alive_b) ? 1 : 0;
      } else {
        for (int i = 0; i < 3; ++i) x[i] = static_cast<float>(static_cast<double>(xb[i]) + shift[i]);
        out.alive[at] = alive_b ? 1 : 0;
      }
    }
  }
  return out;
}

double ratio(double spike, double baseline) {
  if (baseline > 0.0) return spike / baseline;
  return spike > 0.0 ? std::numeric_limits<double>::infinity() : 1.0;
}

}  // namespace

double blend_weight(BlendWeight weight, double s) {
  s = std::clamp(s, 0.0, 1.0);
  return weight == BlendWeight::Linear ? s : s * s * (3.0 - 2.0 * s);
}

AccelerationSpike measure_acceleration_spike(const GroupDB& db, int window) {
  AccelerationSpike out;
  std::vector<double> rest;  // per group and row (other than the window's ends), the max over its particles
  for (const Group& g : db.groups()) {
    const std::size_t n = g.size(), rows = g.frames();
    const std::size_t c = g.capture_row(), e = c + static_cast<std::size_t>(std::max(window, 0));
    for (std::size_t r = 1; r + 1 < rows; ++r) {
      double row_max = -1.0;
      for (std::size_t k = 0; k < n; ++k) {
        if (!g.is_alive(r - 1, k) || !g.is_alive(r, k) || !g.is_alive(r + 1, k)) continue;
        const float *x0 = g.position(r - 1, k), *x1 = g.position(r, k), *x2 = g.position(r + 1, k);
        double s = 0.0;
        for (int i = 0; i < 3; ++i) {
          const double d = static_cast<double>(x2[i]) - 2.0 * static_cast<double>(x1[i]) + static_cast<double>(x0[i]);
          s += d * d;
        }
        row_max = std::max(row_max, std::sqrt(s));
      }
      if (row_max < 0.0) continue;  // no particle alive in all three rows
      if (r == c) {
        out.start = std::max(out.start, row_max);
      } else if (r == e) {
        out.end = std::max(out.end, row_max);
      } else {
        rest.push_back(row_max);
      }
    }
  }
  if (!rest.empty()) {
    const auto mid = rest.begin() + static_cast<std::ptrdiff_t>(rest.size() / 2);
    std::nth_element(rest.begin(), mid, rest.end());
    out.baseline = *mid;
  }
  out.start_ratio = ratio(out.start, out.baseline);
  out.end_ratio = ratio(out.end, out.baseline);
  return out;
}

namespace {

void check_blendable(const GroupDB& a, const GroupDB& b, const BlendOptions& options) {
  if (options.window < 1) {
    throw std::invalid_argument("the blend window must be at least 1 frame, not " + std::to_string(options.window));
  }
  if (a.groups().empty()) throw std::invalid_argument("database a is empty (no groups)");
  if (b.groups().empty()) throw std::invalid_argument("database b is empty (no groups)");
  if (a.fps() != b.fps()) {
    throw std::invalid_argument("the databases have different frame rates: a is " + num(a.fps()) + " fps, b is " +
                                num(b.fps()) + " fps");
  }
  for (int i = 0; i < 3; ++i) {
    const double sa = a.box_upper()[i] - a.box_lower()[i], sb = b.box_upper()[i] - b.box_lower()[i];
    if (std::abs(sa - sb) > 1e-6 * std::max(std::abs(sa), std::abs(sb))) {
      throw std::invalid_argument("the capture boxes have different sizes: a's is " + size_text(a) + ", b's is " +
                                  size_text(b));
    }
  }
}

/// B's offsets -> A's: x_A = x_B + origin_B - origin_A + (centre_A - centre_B).
std::array<double, 3> b_to_a_shift(const GroupDB& a, const GroupDB& b) {
  std::array<double, 3> shift{};
  for (int i = 0; i < 3; ++i) {
    const double centre_a = 0.5 * (a.box_lower()[i] + a.box_upper()[i]);
    const double centre_b = 0.5 * (b.box_lower()[i] + b.box_upper()[i]);
    shift[i] = (b.origin()[i] - centre_b) - (a.origin()[i] - centre_a);
  }
  return shift;
}

/// The partner of each group of A: the group of B whose own water (`ca`, `cb`: the groups' cores)
/// matches at least cost, every pair exactly, in parallel; the choice is by index, so deterministic.
/// With `kept`, every pair's matching is kept there (index i * mb + j).
std::vector<std::int64_t> partner_groups(const std::vector<std::vector<double>>& ca,
                                         const std::vector<std::vector<double>>& cb, std::vector<PairMatch>* kept) {
  const std::size_t ma = ca.size(), mb = cb.size();
  std::vector<double> choice(ma * mb);
  if (kept) kept->resize(ma * mb);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, ma * mb, 1), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t p = range.begin(); p != range.end(); ++p) {
      PairMatch m = match_pair(ca[p / mb], cb[p % mb]);
      choice[p] = m.cost;
      if (kept) (*kept)[p] = std::move(m);
    }
  });
  std::vector<std::int64_t> best(ma, 0);
  for (std::size_t i = 0; i < ma; ++i) {
    for (std::size_t j = 1; j < mb; ++j) {
      if (choice[i * mb + j] < choice[i * mb + static_cast<std::size_t>(best[i])]) best[i] = static_cast<std::int64_t>(j);
    }
  }
  return best;
}

void fill_stats(const std::vector<std::int64_t>& best, const std::vector<PairMatch>& chosen, const GroupDB& out,
                int window, std::chrono::steady_clock::time_point started, BlendStats& stats) {
  const std::size_t ma = chosen.size();
  stats.matched_groups = ma;
  stats.partner = best;
  stats.cost.assign(ma, 0.0);
  stats.matched_particles = 0;
  stats.unmatched_particles = 0;
  for (std::size_t i = 0; i < ma; ++i) {
    const PairMatch& pm = chosen[i];
    stats.cost[i] = pm.cost;
    for (auto p : pm.partner) (p >= 0 ? stats.matched_particles : stats.unmatched_particles)++;
  }
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  stats.spike = measure_acceleration_spike(out, window);
}

}  // namespace

std::shared_ptr<GroupDB> blend_databases(const GroupDB& a, const GroupDB& b, const BlendOptions& options,
                                         BlendStats* stats) {
  const auto started = std::chrono::steady_clock::now();
  check_blendable(a, b, options);
  const std::array<double, 3> shift = b_to_a_shift(a, b);
  const std::size_t ma = a.groups().size(), mb = b.groups().size();
  std::vector<std::vector<double>> pa(ma), pb(mb);
  for (std::size_t g = 0; g < ma; ++g) pa[g] = capture_points(a.groups()[g], {0.0, 0.0, 0.0}, a.fps());
  for (std::size_t g = 0; g < mb; ++g) pb[g] = capture_points(b.groups()[g], shift, b.fps());
  // Each group of A is switched to the group of B whose core matches best (with overlap margins
  // the groups hold several times more than their own water); then the matching of every particle,
  // margins included, for the chosen pairs.
  std::vector<std::vector<double>> ca(ma), cb(mb);
  for (std::size_t g = 0; g < ma; ++g) ca[g] = core_points(a.groups()[g], pa[g]);
  for (std::size_t g = 0; g < mb; ++g) cb[g] = core_points(b.groups()[g], pb[g]);
  // Without margins (every particle is core) the choice's matchings are the final ones: kept, not redone.
  bool all_core = true;
  for (const auto* db : {&a, &b})
    for (const Group& g : db->groups()) all_core = all_core && g.core.empty();
  std::vector<PairMatch> kept;
  const std::vector<std::int64_t> best = partner_groups(ca, cb, all_core ? &kept : nullptr);
  std::vector<PairMatch> chosen(ma);
  std::vector<Group> groups(ma);
  tbb::parallel_for(std::size_t{0}, ma, [&](std::size_t i) {
    const std::size_t j = static_cast<std::size_t>(best[i]);
    chosen[i] = all_core ? std::move(kept[i * mb + j]) : match_pair(pa[i], pb[j]);
    groups[i] = blend_group(a.groups()[i], b.groups()[j], chosen[i].partner, shift, options);
  });
  Hasher h;
  h.str("blend").str(a.source()).str(b.source()).i64(options.window).i64(options.weight == BlendWeight::Linear ? 0 : 1);
  h.i64(options.path == BlendPath::Lerp ? 0 : 1);
  OverlapInfo overlap = a.overlap();
  overlap.source_last_frame = -1;  // a blended recording ends in A's or B's simulation: fade both ends
  auto out = std::make_shared<GroupDB>(a.origin(), a.box_lower(), a.box_upper(), a.fps(), h.hex(), std::move(groups),
                                       overlap);
  if (stats) fill_stats(best, chosen, *out, options.window, started, *stats);
  return out;
}

}  // namespace spillway::database
