// Similarity methods (see similarity_methods.hpp).
#include "similarity_methods.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "assignment.hpp"

namespace spillway::database {

namespace {

double dist2(const double* a, const double* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return dx * dx + dy * dy + dz * dz;
}

/// k-means++ (deterministic from `seed`) then Lloyd iterations: k centroids of `points`,
/// and each point's cluster.
std::pair<std::vector<double>, std::vector<std::int32_t>> kmeans(const std::vector<double>& points, std::size_t k,
                                                                 std::uint64_t seed, int iterations) {
  const std::size_t n = points.size() / 3;
  std::vector<double> centres;
  centres.reserve(3 * k);
  std::uint64_t state = seed * 0x9E3779B97F4A7C15ull + 1;
  const auto next_unit = [&] {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return static_cast<double>(state >> 11) / 9007199254740992.0;
  };
  std::vector<double> nearest(n, std::numeric_limits<double>::infinity());
  std::size_t first = static_cast<std::size_t>(next_unit() * static_cast<double>(n)) % n;
  centres.insert(centres.end(), &points[3 * first], &points[3 * first] + 3);
  while (centres.size() < 3 * k) {
    const double* c = &centres[centres.size() - 3];
    double total = 0.0;
    for (std::size_t p = 0; p < n; ++p) {
      nearest[p] = std::min(nearest[p], dist2(&points[3 * p], c));
      total += nearest[p];
    }
    std::size_t pick = n - 1;
    if (total > 0.0) {
      double target = next_unit() * total;
      for (std::size_t p = 0; p < n; ++p) {
        target -= nearest[p];
        if (target <= 0.0) {
          pick = p;
          break;
        }
      }
    } else {
      pick = centres.size() / 3 % n;  // all points coincide: any will do
    }
    centres.insert(centres.end(), &points[3 * pick], &points[3 * pick] + 3);
  }
  std::vector<std::int32_t> cluster(n, 0);
  for (int it = 0; it < iterations; ++it) {
    for (std::size_t p = 0; p < n; ++p) {
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t c = 0; c < k; ++c) {
        const double d2 = dist2(&points[3 * p], &centres[3 * c]);
        if (d2 < best) {
          best = d2;
          cluster[p] = static_cast<std::int32_t>(c);
        }
      }
    }
    std::vector<double> sum(3 * k, 0.0);
    std::vector<std::size_t> count(k, 0);
    for (std::size_t p = 0; p < n; ++p) {
      for (int a = 0; a < 3; ++a) sum[3 * cluster[p] + a] += points[3 * p + a];
      ++count[cluster[p]];
    }
    for (std::size_t c = 0; c < k; ++c) {
      if (count[c] == 0) continue;  // an empty cluster keeps its centre
      for (int a = 0; a < 3; ++a) centres[3 * c + a] = sum[3 * c + a] / static_cast<double>(count[c]);
    }
  }
  return {centres, cluster};
}

struct PairResult {
  double d = 0.0;
  std::vector<std::int32_t> partners;  ///< for each particle of the first group
};

PairResult match_pair(const std::vector<double>& pi, const std::vector<double>& pj, bool use_kmeans,
                      std::uint64_t seed) {
  const std::size_t ni = pi.size() / 3, nj = pj.size() / 3;
  const bool i_small = ni <= nj;
  const std::vector<double>& small = i_small ? pi : pj;
  const std::vector<double>& large = i_small ? pj : pi;
  const std::size_t ns = small.size() / 3, nl = large.size() / 3;
  PairResult out;
  out.partners.assign(ni, -1);
  if (!use_kmeans || ns == nl) {
    const Assignment a = solve_assignment(squared_distance_costs(small, large), ns, nl);
    out.d = a.cost;
    for (std::size_t r = 0; r < ns; ++r) {
      if (i_small) {
        out.partners[r] = static_cast<std::int32_t>(a.row_to_col[r]);
      } else {
        out.partners[static_cast<std::size_t>(a.row_to_col[r])] = static_cast<std::int32_t>(r);
      }
    }
    return out;
  }
  // k-means: the larger group as ns centroids, matched one to one with the smaller group.
  const auto [centres, cluster] = kmeans(large, ns, seed, 20);
  const Assignment a = solve_assignment(squared_distance_costs(small, centres), ns, ns);
  out.d = a.cost;
  std::vector<std::int32_t> small_of_cluster(ns, -1);
  for (std::size_t r = 0; r < ns; ++r) small_of_cluster[static_cast<std::size_t>(a.row_to_col[r])] = static_cast<std::int32_t>(r);
  if (i_small) {
    // Each small particle's partner: the large particle of its cluster nearest the centroid.
    std::vector<double> best(ns, std::numeric_limits<double>::infinity());
    std::vector<std::int32_t> nearest(ns, -1);
    for (std::size_t p = 0; p < nl; ++p) {
      const auto c = static_cast<std::size_t>(cluster[p]);
      const double d2 = dist2(&large[3 * p], &centres[3 * c]);
      if (d2 < best[c]) {
        best[c] = d2;
        nearest[c] = static_cast<std::int32_t>(p);
      }
    }
    for (std::size_t r = 0; r < ns; ++r) out.partners[r] = nearest[static_cast<std::size_t>(a.row_to_col[r])];
  } else {
    for (std::size_t p = 0; p < nl; ++p) out.partners[p] = small_of_cluster[static_cast<std::size_t>(cluster[p])];
  }
  return out;
}


/// Fibonacci-sphere directions: deterministic, evenly spread.
std::vector<std::array<double, 3>> directions(int count) {
  std::vector<std::array<double, 3>> out;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int l = 0; l < count; ++l) {
    const double z = 1.0 - 2.0 * (l + 0.5) / count;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    out.push_back({r * std::cos(golden * l), r * std::sin(golden * l), z});
  }
  return out;
}

/// The pairs (i < j) of m groups, in order.
using PairIndex = std::vector<std::pair<std::size_t, std::size_t>>;

/// Calls f(p) for each pair p this process computes (all, or its share), in parallel.
template <class F>
void for_each_pair(std::size_t pairs, const PairShare* share, const F& f) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pairs, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t p = r.begin(); p != r.end(); ++p) {
      if (share && !share->mine(p)) continue;
      f(p);
    }
  });
}

/// Sliced: the sorted projections of every group on every direction, once, then each pair's
/// mean squared difference of its quantiles.
void sliced_distances(const std::vector<std::vector<double>>& points, const SimilarityOptions& options,
                      const PairIndex& index, const PairShare* share, std::vector<double>& pair_d,
                      std::vector<std::vector<std::int32_t>>& pair_match) {
  const std::size_t m = points.size();
  const auto dirs = directions(std::max(1, options.directions));
  std::vector<std::vector<std::vector<double>>> sorted(m);
  tbb::parallel_for(std::size_t{0}, m, [&](std::size_t g) {
    const std::size_t n = points[g].size() / 3;
    sorted[g].resize(dirs.size());
    for (std::size_t l = 0; l < dirs.size(); ++l) {
      auto& s = sorted[g][l];
      s.resize(n);
      for (std::size_t k = 0; k < n; ++k) {
        const double* p = &points[g][3 * k];
        s[k] = p[0] * dirs[l][0] + p[1] * dirs[l][1] + p[2] * dirs[l][2];
      }
      std::sort(s.begin(), s.end());
    }
  });
  for_each_pair(index.size(), share, [&](std::size_t p) {
    const auto [i, j] = index[p];
    const bool i_small = points[i].size() <= points[j].size();
    const std::size_t a = i_small ? i : j, b = i_small ? j : i;
    const std::size_t ns = points[a].size() / 3, nl = points[b].size() / 3;
    double total = 0.0;
    for (std::size_t l = 0; l < dirs.size(); ++l) {
      const auto& sa = sorted[a][l];
      const auto& sb = sorted[b][l];
      for (std::size_t k = 0; k < ns; ++k) {
        const std::size_t q = std::min(nl - 1, static_cast<std::size_t>((static_cast<double>(k) + 0.5) * static_cast<double>(nl) / static_cast<double>(ns)));
        const double diff = sa[k] - sb[q];
        total += diff * diff;
      }
    }
    pair_d[p] = 3.0 * total / static_cast<double>(dirs.size());
    pair_match[p].clear();  // no correspondences: an approximation matches no particles
  });
}

/// Representatives: k-means centroids of every group, once, then each pair's exact matching
/// of the centroids, scaled to the smaller group's size.
void representative_distances(const std::vector<std::vector<double>>& points, const SimilarityOptions& options,
                              const PairIndex& index, const PairShare* share, std::vector<double>& pair_d,
                              std::vector<std::vector<std::int32_t>>& pair_match) {
  const std::size_t m = points.size();
  const std::size_t k = static_cast<std::size_t>(std::max(1, options.representatives));
  std::vector<std::vector<double>> centres(m);
  tbb::parallel_for(std::size_t{0}, m, [&](std::size_t g) {
    const std::size_t n = points[g].size() / 3;
    centres[g] = n <= k ? points[g] : kmeans(points[g], k, options.seed + 7919ull * g, 20).first;
  });
  for_each_pair(index.size(), share, [&](std::size_t p) {
    const auto [i, j] = index[p];
    const bool i_small = centres[i].size() <= centres[j].size();
    const auto& small = i_small ? centres[i] : centres[j];
    const auto& large = i_small ? centres[j] : centres[i];
    const Assignment a = solve_assignment(squared_distance_costs(small, large), small.size() / 3, large.size() / 3);
    const double n_small = static_cast<double>(std::min(points[i].size(), points[j].size()) / 3);
    pair_d[p] = a.cost * n_small / static_cast<double>(small.size() / 3);
    pair_match[p].clear();  // no correspondences: an approximation matches no particles
  });
}

/// Exact: each pair's matching and its correspondences.
void exact_distances(const std::vector<std::vector<double>>& points, const SimilarityOptions& options,
                     const PairIndex& index, const PairShare* share, std::vector<double>& pair_d,
                     std::vector<std::vector<std::int32_t>>& pair_match) {
  const bool use_kmeans = options.equalize == "kmeans";
  for_each_pair(index.size(), share, [&](std::size_t p) {
    const auto [i, j] = index[p];
    PairResult res = match_pair(points[i], points[j], use_kmeans, options.seed + 1000003ull * p);
    pair_d[p] = res.d;
    pair_match[p] = std::move(res.partners);
  });
}

}  // namespace

SimilarityResult compute_similarity(const std::vector<std::vector<double>>& points, const SimilarityOptions& options,
                                    const PairShare* share) {
  const std::size_t m = points.size();
  const std::size_t pairs = m < 2 ? 0 : m * (m - 1) / 2;
  PairIndex index;
  index.reserve(pairs);
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = i + 1; j < m; ++j) index.emplace_back(i, j);
  std::vector<double> pair_d(pairs, 0.0);
  std::vector<std::vector<std::int32_t>> pair_match(pairs);
  if (options.method == "sliced") {
    sliced_distances(points, options, index, share, pair_d, pair_match);
  } else if (options.method == "representatives") {
    representative_distances(points, options, index, share, pair_d, pair_match);
  } else {
    exact_distances(points, options, index, share, pair_d, pair_match);
  }
  if (share && share->size > 1) share->exchange(pair_d, pair_match);
  SimilarityResult out;
  out.d.assign(m * m, 0.0);
  out.offsets.assign(pairs + 1, 0);
  for (std::size_t p = 0; p < pairs; ++p) {
    const auto [i, j] = index[p];
    out.d[i * m + j] = out.d[j * m + i] = pair_d[p];
    out.match.insert(out.match.end(), pair_match[p].begin(), pair_match[p].end());
    out.offsets[p + 1] = static_cast<std::int64_t>(out.match.size());
  }
  return out;
}

}  // namespace spillway::database
