// The Similarity node: D_ij for all pairs of groups (paper Eq. 1), the
// minimum-cost perfect matching of squared distances between the groups'
// capture positions, with an exact assignment solver (assignment.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "../common/param_builders.hpp"
#include "assignment.hpp"
#include "group_db.hpp"
#include "similarity.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {

using nodes::enum_param;
using nodes::int_param;

/// Capture positions of a group, in double, relative to the database origin (the box centre).
std::vector<double> capture_points(const Group& g) {
  std::vector<double> out(3 * g.size());
  const std::size_t row = g.capture_row();
  for (std::size_t k = 0; k < g.size(); ++k) {
    const float* x = g.position(row, k);
    for (int a = 0; a < 3; ++a) out[3 * k + a] = x[a];
  }
  return out;
}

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

}  // namespace

class SimilarityNode final : public Node {
 public:
  explicit SimilarityNode(const Params& p)
      : equalize_(p.get_string("equalize")), seed_(static_cast<std::uint64_t>(p.get_int("seed"))) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Similarity";
    s.category = "database";
    s.doc =
        "D_ij for every pair of groups (paper Eq. 1): the minimum total squared distance of a perfect matching "
        "between the two groups' capture positions, from an exact shortest-augmenting-path assignment solver, "
        "in double, with coordinates relative to the capture box. Groups of different sizes: `rectangular` "
        "(default) matches the smaller group into the larger; `kmeans` clusters the larger one into as many "
        "k-means++ centroids (seeded from `seed`, deterministic) as the smaller has particles, as the paper does. "
        "The correspondences are kept (Blend needs them). Pairs run in parallel.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false}};
    s.outputs = {PortSpec{"similarity", Similarity::type(), "D and the correspondences", false}};
    s.params = {enum_param("equalize", "rectangular", {"rectangular", "kmeans"}, "how groups of different sizes are matched"),
                int_param("seed", 1, "k-means++ seed", 0)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const std::size_t m = db->groups().size();
    std::vector<std::vector<double>> points(m);
    for (std::size_t g = 0; g < m; ++g) points[g] = capture_points(db->groups()[g]);
    const std::size_t pairs = m < 2 ? 0 : m * (m - 1) / 2;
    std::vector<std::pair<std::size_t, std::size_t>> index;
    index.reserve(pairs);
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = i + 1; j < m; ++j) index.emplace_back(i, j);
    std::vector<PairResult> results(pairs);
    const auto started = std::chrono::steady_clock::now();
    const bool use_kmeans = equalize_ == "kmeans";
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pairs, 1), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t p = r.begin(); p != r.end(); ++p) {
        const auto [i, j] = index[p];
        results[p] = match_pair(points[i], points[j], use_kmeans, seed_ + 1000003ull * p);
      }
    });
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    std::vector<double> d(m * m, 0.0);
    std::vector<std::int64_t> offsets(pairs + 1, 0);
    std::vector<std::int32_t> match;
    double sum = 0.0;
    for (std::size_t p = 0; p < pairs; ++p) {
      const auto [i, j] = index[p];
      d[i * m + j] = d[j * m + i] = results[p].d;
      sum += results[p].d;
      match.insert(match.end(), results[p].partners.begin(), results[p].partners.end());
      offsets[p + 1] = static_cast<std::int64_t>(match.size());
    }
    ctx.metric("pairs", static_cast<double>(pairs));
    ctx.metric("seconds", seconds);
    ctx.metric("mean_d", pairs ? sum / static_cast<double>(pairs) : 0.0);
    ctx.set_output("similarity", std::make_shared<Similarity>(m, std::move(d), equalize_, std::move(offsets), std::move(match)));
  }

 private:
  std::string equalize_;
  std::uint64_t seed_;
};

SPILLWAY_REGISTER_NODE(SimilarityNode);

}  // namespace spillway::database
