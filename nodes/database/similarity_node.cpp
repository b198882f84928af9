// The Similarity node: D_ij for all pairs of groups (paper Eq. 1), the
// minimum-cost perfect matching of squared distances between the groups'
// capture positions, with an exact assignment solver (assignment.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "spillway/common/param_builders.hpp"
#include "group_db.hpp"
#include "similarity.hpp"
#include "similarity_methods.hpp"
#include "spillway/communicator.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {

using nodes::enum_param;
using nodes::int_param;

/// Capture positions of a group's own water (its core, not the overlap margin), in double, relative to
/// the database origin (the box centre).
std::vector<double> capture_points(const Group& g) {
  std::vector<double> out;
  out.reserve(3 * g.size());
  const std::size_t row = g.capture_row();
  for (std::size_t k = 0; k < g.size(); ++k) {
    if (!g.is_core(k)) continue;
    const float* x = g.position(row, k);
    for (int a = 0; a < 3; ++a) out.push_back(x[a]);
  }
  return out;
}

}  // namespace

class SimilarityNode final : public Node {
 public:
  explicit SimilarityNode(const Params& p) {
    options_.method = p.get_string("method");
    options_.equalize = p.get_string("equalize");
    options_.seed = static_cast<std::uint64_t>(p.get_int("seed"));
    options_.directions = static_cast<int>(p.get_int("directions"));
    options_.representatives = static_cast<int>(p.get_int("representatives"));
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Similarity";
    s.version = "4";  // 2: the approximations store no correspondences; 3: core particles only; 4: square
                      // matchings from 768 rows by candidate lists (an equal-cost optimum may differ)
    s.category = "database";
    s.collective = true;  // under MPI the pairs are split across the ranks
    s.doc =
        "D_ij for every pair of groups (paper Eq. 1): the minimum total squared distance of a perfect matching "
        "between the two groups' capture positions, from an exact shortest-augmenting-path assignment solver, "
        "in double, with coordinates relative to the capture box. Groups of different sizes: `rectangular` "
        "(default) matches the smaller group into the larger; `kmeans` clusters the larger one into as many "
        "k-means++ centroids (seeded from `seed`, deterministic) as the smaller has particles, as the paper does. "
        "The correspondences are kept (Blend needs them). Pairs run in parallel, and under mpirun are split across the ranks (the same result bit for bit). For databases too large for "
        "all-pairs exact matching, `method: sliced` (sliced Wasserstein over `directions` projections) or "
        "`representatives` (exact matching of `representatives` k-means centroids per group) approximate D without "
        "correspondences.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false}};
    s.outputs = {PortSpec{"similarity", Similarity::type(), "D and the correspondences", false}};
    s.params = {enum_param("method", "exact", {"exact", "sliced", "representatives"},
                           "exact matching, or an approximation for large databases (docs/performance.md has their "
                           "error against run time)"),
                enum_param("equalize", "rectangular", {"rectangular", "kmeans"}, "exact: how groups of different sizes are matched"),
                int_param("seed", 1, "k-means++ seed", 0),
                int_param("directions", 16, "sliced: number of projection directions", 1, 10000),
                int_param("representatives", 64, "representatives: centroids per group", 1, 1000000)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const std::size_t m = db->groups().size();
    std::vector<std::vector<double>> points(m);
    for (std::size_t g = 0; g < m; ++g) points[g] = capture_points(db->groups()[g]);
    const auto started = std::chrono::steady_clock::now();
    // In a distributed run the pairs are split across the ranks (the node is collective).
    Communicator* comm = ctx.communicator();
    PairShare share;
    if (comm && comm->size() > 1) {
      share.rank = comm->rank();
      share.size = comm->size();
      share.exchange = [comm, &share](std::vector<double>& d, std::vector<std::vector<std::int32_t>>& match) {
        std::string mine;
        auto put = [&mine](const void* data, std::size_t bytes) { mine.append(static_cast<const char*>(data), bytes); };
        for (std::size_t p = 0; p < d.size(); ++p) {
          if (!share.mine(p)) continue;
          const std::uint64_t count = match[p].size();
          put(&p, sizeof p);
          put(&d[p], sizeof(double));
          put(&count, sizeof count);
          put(match[p].data(), count * sizeof(std::int32_t));
        }
        const auto all = comm->allgather(mine);
        for (int r = 0; r < static_cast<int>(all.size()); ++r) {
          if (r == share.rank) continue;
          const std::string& in = all[static_cast<std::size_t>(r)];
          std::size_t at = 0;
          auto get = [&](void* data, std::size_t bytes) {
            if (at + bytes > in.size()) throw std::runtime_error("a rank sent a truncated similarity block");
            std::memcpy(data, in.data() + at, bytes);
            at += bytes;
          };
          while (at < in.size()) {
            std::size_t p = 0;
            std::uint64_t count = 0;
            get(&p, sizeof p);
            if (p >= d.size()) throw std::runtime_error("a rank sent a similarity pair out of range");
            get(&d[p], sizeof(double));
            get(&count, sizeof count);
            match[p].resize(count);
            get(match[p].data(), count * sizeof(std::int32_t));
          }
        }
      };
    }
    SimilarityResult r = compute_similarity(points, options_, share.size > 1 ? &share : nullptr);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    const std::size_t pairs = m < 2 ? 0 : m * (m - 1) / 2;
    double sum = 0.0;
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = i + 1; j < m; ++j) sum += r.d[i * m + j];
    ctx.metric("pairs", static_cast<double>(pairs));
    ctx.metric("ranks", static_cast<double>(share.size));
    ctx.metric("seconds", seconds);
    ctx.metric("mean_d", pairs ? sum / static_cast<double>(pairs) : 0.0);
    const std::string label = options_.method == "exact" ? options_.equalize : options_.method;
    ctx.set_output("similarity", std::make_shared<Similarity>(m, std::move(r.d), label, std::move(r.offsets), std::move(r.match)));
  }

 private:
  SimilarityOptions options_;
};

SPILLWAY_REGISTER_NODE(SimilarityNode);

}  // namespace spillway::database
