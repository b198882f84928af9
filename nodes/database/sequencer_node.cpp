// The MarkovSequencer node: transition probabilities over D and the endless
// schedule of group emissions (paper section 3.3; DESIGN.md "Where Spillway
// deliberately differs from the paper").
#include <algorithm>
#include <cmath>
#include <limits>

#include "../common/param_builders.hpp"
#include "group_db.hpp"
#include "sequence.hpp"
#include "similarity.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::enum_param;
using nodes::float_param;
using nodes::int_param;

/// Row i of P from "costs" c_j (lower = more likely) as exp(-(c_j - min c)/sigma),
/// over the allowed j; shifting by the minimum keeps sigma -> 0 finite (the
/// argmin, ties shared) and sigma -> infinity gives the uniform row.
void softmin_row(std::vector<double>& row, const std::vector<double>& cost, const std::vector<bool>& allowed, double sigma) {
  double lowest = std::numeric_limits<double>::infinity();
  for (std::size_t j = 0; j < cost.size(); ++j)
    if (allowed[j]) lowest = std::min(lowest, cost[j]);
  for (std::size_t j = 0; j < cost.size(); ++j) {
    row[j] = allowed[j] ? std::exp(-(cost[j] - lowest) / sigma) : 0.0;
  }
}
}  // namespace

class MarkovSequencer final : public Node {
 public:
  explicit MarkovSequencer(const Params& p)
      : mode_(p.get_string("mode")), sigma_factor_(p.get_float("sigma_factor")),
        forbid_repeats_(p.get_bool("forbid_repeats")), interval_(p.get_float("interval")),
        seed_(static_cast<std::uint64_t>(p.get_int("seed"))), start_group_(p.get_int("start_group")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "MarkovSequencer";
    s.category = "database";
    s.doc =
        "The endless schedule of group emissions: a start group, then each next group drawn from transition "
        "probabilities over D. Modes: `successor` (default; Video Textures, Schoedl et al. 2000: "
        "P_ij ~ exp(-D_{s(i),j} / sigma), s(i) the group that followed i in the simulation), `similar` "
        "(P_ij ~ exp(-D_ij / sigma)) and `paper` (P_ij = D_ij / sum_k D_ik, exactly as the paper prints it, which "
        "favours dissimilar groups). sigma = sigma_factor x the mean non-zero D. `forbid_repeats` forbids "
        "emitting a group right after itself; a row with no allowed or no positive entry falls back to the "
        "uniform choice, so the chain never gets stuck. One emission every `interval` frames (0: the database's "
        "mean capture interval); successive emissions overlap in time. Reproducible from `seed`.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false},
                PortSpec{"similarity", Similarity::type(), "D of the database's groups", false}};
    s.outputs = {PortSpec{"sequence", Sequence::type(), "the emission schedule", false}};
    s.params = {enum_param("mode", "successor", {"successor", "similar", "paper"}, "transition rule"),
                float_param("sigma_factor", 0.1, "", "sigma as a multiple of the mean non-zero D", 1e-12, 1e12),
                nodes::bool_param("forbid_repeats", true, "never emit a group right after itself"),
                float_param("interval", 0.0, "frames", "frames between emissions; 0 = the mean capture interval", 0.0),
                int_param("seed", 1, "seed of the chain", 0),
                int_param("start_group", 0, "the first group emitted", 0)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const auto sim = ctx.input_as<Similarity>("similarity");
    const std::size_t m = sim->groups();
    if (m == 0) throw NodeError("the database has no groups", "build the database with a CaptureBox that forms groups");
    if (m != db->groups().size()) {
      throw NodeError("the similarity holds " + std::to_string(m) + " groups, the database " +
                          std::to_string(db->groups().size()),
                      "connect the Similarity computed from this database");
    }
    if (start_group_ >= static_cast<std::int64_t>(m)) {
      throw NodeError("start_group " + std::to_string(start_group_) + " is not a group of the database (0.." +
                          std::to_string(m - 1) + ")",
                      "set start_group below " + std::to_string(m));
    }
    double interval = interval_;
    if (interval <= 0.0) interval = db->mean_capture_interval();
    if (!(interval > 0.0)) {
      throw NodeError("the database's mean capture interval is 0 (one group, or all captured in one frame)",
                      "set 'interval' (frames between emissions)");
    }
    // sigma from the mean non-zero D.
    double sum = 0.0;
    std::size_t nonzero = 0;
    for (double v : sim->matrix())
      if (v > 0.0) {
        sum += v;
        ++nonzero;
      }
    const double sigma = sigma_factor_ * (nonzero ? sum / static_cast<double>(nonzero) : 1.0);
    std::vector<double> p(m * m, 0.0);
    std::size_t fallbacks = 0;
    for (std::size_t i = 0; i < m; ++i) {
      std::vector<bool> allowed(m, true);
      if (forbid_repeats_ && m > 1) allowed[i] = false;
      std::vector<double> row(m, 0.0), cost(m, 0.0);
      if (mode_ == "paper") {
        for (std::size_t j = 0; j < m; ++j) row[j] = allowed[j] ? sim->d(i, j) : 0.0;
      } else {
        const std::size_t from = (mode_ == "successor" && i + 1 < m) ? i + 1 : i;  // s(i); the last has none
        for (std::size_t j = 0; j < m; ++j) cost[j] = sim->d(from, j);
        softmin_row(row, cost, allowed, sigma);
      }
      double total = 0.0;
      for (double v : row) total += v;
      if (!(total > 0.0) || !std::isfinite(total)) {
        ++fallbacks;
        total = 0.0;
        for (std::size_t j = 0; j < m; ++j) total += (row[j] = allowed[j] ? 1.0 : 0.0);
      }
      for (std::size_t j = 0; j < m; ++j) p[i * m + j] = row[j] / total;
    }
    ctx.metric("sigma", sigma);
    ctx.metric("interval_frames", interval);
    ctx.metric("uniform_fallback_rows", static_cast<double>(fallbacks));
    ctx.set_output("sequence", std::make_shared<Sequence>(m, std::move(p), mode_, interval, seed_, start_group_));
  }

 private:
  std::string mode_;
  double sigma_factor_;
  bool forbid_repeats_;
  double interval_;
  std::uint64_t seed_;
  std::int64_t start_group_;
};

SPILLWAY_REGISTER_NODE(MarkovSequencer);

}  // namespace spillway::database
