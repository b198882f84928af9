// The MarkovSequencer node: transition probabilities over D and the endless
// schedule of group emissions (paper section 3.3; DESIGN.md "Where Spillway
// deliberately differs from the paper").
#include <algorithm>
#include <cmath>
#include <limits>

#include "spillway/common/param_builders.hpp"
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

/// The cost of emitting j after i in successor mode (Video Textures: D between what followed i in the
/// simulation and j). The last group has no successor: its cost is D between i and j's predecessor
/// (j follows i well when what preceded j resembles i), so the chain never dead-ends there.
double successor_cost(const Similarity& sim, std::size_t i, std::size_t j, double worst) {
  const std::size_t m = sim.groups();
  if (i + 1 < m) return sim.d(i + 1, j);
  return j >= 1 ? sim.d(i, j - 1) : worst;
}

struct Usage {
  double largest_share = 0.0, entropy = 0.0;  ///< entropy normalized by log M (1 = every group equally often)
  std::size_t unused = 0;
};

Usage usage(const std::vector<std::int64_t>& chain, std::size_t m) {
  std::vector<double> count(m, 0.0);
  for (auto g : chain) count[static_cast<std::size_t>(g)] += 1.0;
  Usage u;
  for (double c : count) {
    const double share = c / static_cast<double>(chain.size());
    u.largest_share = std::max(u.largest_share, share);
    if (c == 0.0) ++u.unused;
    if (share > 0.0) u.entropy -= share * std::log(share);
  }
  if (m > 1) u.entropy /= std::log(static_cast<double>(m));
  return u;
}

/// A closed loop of k emissions: the chain's first k groups, with the last one re-chosen so that the wrap
/// (cycle[k-2] -> it -> cycle[0]) is the likeliest allowed by min_gap read cyclically.
std::vector<std::int64_t> closed_loop(const Sequence& endless, std::size_t k) {
  std::vector<std::int64_t> cycle = endless.groups_until(static_cast<std::int64_t>(k) - 1);
  const std::size_t m = endless.groups();
  if (k < 3) return cycle;
  const auto gap = static_cast<std::size_t>(endless.min_gap());
  std::vector<bool> allowed(m, true);
  for (std::size_t e = 1; e <= gap && e < k; ++e) {
    allowed[static_cast<std::size_t>(cycle[k - 1 - e])] = false;  // before the last
    allowed[static_cast<std::size_t>(cycle[(e - 1) % k])] = false;  // after it, across the wrap
  }
  const auto before = static_cast<std::size_t>(cycle[k - 2]), after = static_cast<std::size_t>(cycle[0]);
  double best = -1.0;
  for (std::size_t j = 0; j < m; ++j) {
    if (!allowed[j]) continue;
    const double score = endless.p(before, j) * endless.p(j, after);
    if (score > best) {
      best = score;
      cycle[k - 1] = static_cast<std::int64_t>(j);
    }
  }
  return cycle;
}
}  // namespace

class MarkovSequencer final : public Node {
 public:
  explicit MarkovSequencer(const Params& p)
      : mode_(p.get_string("mode")), sigma_factor_(p.get_float("sigma_factor")),
        forbid_repeats_(p.get_bool("forbid_repeats")), interval_(p.get_float("interval")),
        seed_(static_cast<std::uint64_t>(p.get_int("seed"))), start_group_(p.get_int("start_group")),
        min_gap_(p.get_int("min_gap")), variety_(p.get_float("variety")), loop_frames_(p.get_int("loop_frames")),
        block_(p.get_int("block")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "MarkovSequencer";
    s.version = "3";  // 2: no dead end at the last group, min_gap, variety, closed loops; 3: drawn in blocks
    s.category = "database";
    s.doc =
        "The endless schedule of group emissions: a start group, then each next group drawn from transition "
        "probabilities over D. Modes: `successor` (default; Video Textures, Schoedl et al. 2000: "
        "P_ij ~ exp(-D_{s(i),j} / sigma), s(i) the group that followed i in the simulation), `similar` "
        "(P_ij ~ exp(-D_ij / sigma)) and `paper` (P_ij = D_ij / sum_k D_ik, exactly as the paper prints it, which "
        "favours dissimilar groups). sigma = sigma_factor x the mean non-zero D. The last group has no successor; "
        "its row uses D between it and j's predecessor, so the chain does not dead-end there. `forbid_repeats` "
        "forbids emitting a group right after itself; `min_gap` forbids emitting a group again within that many "
        "emissions of its last use (default: half the groups, (M - 1) / 2 when drawn in blocks; the draw is renormalized "
        "over the rest), so there "
        "are no short loops; `variety` in [0, 1] mixes each row with the uniform choice. A row with no allowed or "
        "no positive entry falls back to the uniform choice, so the chain never gets stuck. `mode: paper` applies "
        "neither min_gap nor variety, so it stays the paper's chain as printed. One emission every `interval` "
        "frames (0: the database's mean capture interval). `loop_frames: N` makes a closed loop: K = round(N / "
        "interval) emissions, exactly N / K frames apart, that repeat, so frame f + N holds the same particles as "
        "frame f (N must exceed the frames the water spends in the scene). Group usage over 1,000 emissions is "
        "reported (usage_largest_share, usage_entropy). Reproducible from `seed`. Random access: the endless chain is "
        "drawn in blocks of `block` emissions, each from the seed and its number alone, so any frame costs the same "
        "(frame 10^9 as frame 10): a block opens at an anchor group (block 0: start_group; the others drawn from "
        "the chain's stationary distribution) and its last 8 steps are drawn conditioned on reaching the next "
        "block's anchor (a Markov bridge), with min_gap kept across the joins; within a block the draws are the "
        "chain's own. `block: 0` draws one chain from emission 0 (frame f then costs O(f)); `mode: paper` does so by "
        "default, to stay the paper's chain as printed.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false},
                PortSpec{"similarity", Similarity::type(), "D of the database's groups", false}};
    s.outputs = {PortSpec{"sequence", Sequence::type(), "the emission schedule", false}};
    s.params = {enum_param("mode", "successor", {"successor", "similar", "paper"}, "transition rule"),
                float_param("sigma_factor", 0.1, "", "sigma as a multiple of the mean non-zero D", 1e-12, 1e12),
                nodes::bool_param("forbid_repeats", true, "never emit a group right after itself"),
                float_param("interval", 0.0, "frames", "frames between emissions; 0 = the mean capture interval", 0.0),
                int_param("seed", 1, "seed of the chain", 0),
                int_param("start_group", 0, "the first group emitted", 0),
                int_param("min_gap", -1, "emissions before a group may be emitted again; -1: half the groups, under half when drawn in blocks (paper: 0)", -1),
                float_param("variety", 0.0, "1", "weight of the uniform choice mixed into each row", 0.0, 1.0),
                int_param("loop_frames", 0, "a closed loop of this many frames; 0: endless", 0, 100000000),
                int_param("block", -1, "emissions per independently drawn block (random access); 0: one chain from emission 0; -1: max(64, 4 (min_gap + 1)), or 0 in paper mode and with too few groups for a join (min_gap at least half of them)", -1, 1 << 20)};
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
    double worst = 0.0;
    for (double v : sim->matrix()) worst = std::max(worst, v);
    std::vector<double> p(m * m, 0.0);
    std::size_t fallbacks = 0;
    for (std::size_t i = 0; i < m; ++i) {
      std::vector<bool> allowed(m, true);
      if (forbid_repeats_ && m > 1) allowed[i] = false;
      std::vector<double> row(m, 0.0), cost(m, 0.0);
      if (mode_ == "paper") {
        for (std::size_t j = 0; j < m; ++j) row[j] = allowed[j] ? sim->d(i, j) : 0.0;
      } else {
        for (std::size_t j = 0; j < m; ++j) cost[j] = mode_ == "successor" ? successor_cost(*sim, i, j, worst) : sim->d(i, j);
        softmin_row(row, cost, allowed, sigma);
      }
      double total = 0.0;
      for (double v : row) total += v;
      if (!(total > 0.0) || !std::isfinite(total)) {
        ++fallbacks;
        total = 0.0;
        for (std::size_t j = 0; j < m; ++j) total += (row[j] = allowed[j] ? 1.0 : 0.0);
      }
      double allowed_count = 0.0;
      for (std::size_t j = 0; j < m; ++j) allowed_count += allowed[j] ? 1.0 : 0.0;
      const double mix = mode_ == "paper" ? 0.0 : variety_;
      for (std::size_t j = 0; j < m; ++j)
        p[i * m + j] = (1.0 - mix) * row[j] / total + (allowed[j] ? mix / allowed_count : 0.0);
    }
    ctx.metric("sigma", sigma);
    ctx.metric("interval_frames", interval);
    ctx.metric("uniform_fallback_rows", static_cast<double>(fallbacks));
    const std::int64_t gap = effective_gap(m);
    const std::int64_t block = loop_frames_ > 0 ? 0 : effective_block(gap, m);  // a closed loop is its own random access
    auto endless = std::make_shared<Sequence>(m, p, mode_, interval, seed_, start_group_, gap, std::vector<std::int64_t>{}, block);
    std::shared_ptr<Sequence> out = endless;
    if (loop_frames_ > 0) out = make_loop(*db, *endless, interval);
    ctx.metric("min_gap", static_cast<double>(gap));
    ctx.metric("block", static_cast<double>(loop_frames_ > 0 ? 0 : block));
    const Usage u = usage(out->groups_until(999), m);
    ctx.metric("usage_largest_share", u.largest_share);
    ctx.metric("usage_entropy", u.entropy);
    ctx.metric("usage_unused_groups", static_cast<double>(u.unused));
    ctx.set_output("sequence", std::move(out));
  }

 private:
  std::int64_t effective_gap(std::size_t m) const {
    if (mode_ == "paper") return 0;  // the paper's chain as printed (forbid_repeats is in P)
    if (min_gap_ >= static_cast<std::int64_t>(m)) {
      throw NodeError("min_gap " + std::to_string(min_gap_) + " forbids every group (the database has " +
                          std::to_string(m) + ")",
                      "set min_gap below " + std::to_string(m) + ", or -1 for half the groups");
    }
    const bool blocked = block_ != 0 && loop_frames_ == 0;
    if (min_gap_ >= 0) return min_gap_;
    // Half the groups; drawn in blocks, just under half (a join needs a group outside both sides' min_gap).
    const std::int64_t half = blocked ? (static_cast<std::int64_t>(m) - 1) / 2 : static_cast<std::int64_t>(m) / 2;
    return std::min<std::int64_t>(static_cast<std::int64_t>(m) - 1, std::max<std::int64_t>(forbid_repeats_ ? 1 : 0, half));
  }

  std::int64_t effective_block(std::int64_t gap, std::size_t groups) const {
    if (block_ < 0) {
      // Too few groups for a join (2 groups with forbid_repeats: the chain alternates): one chain.
      if (mode_ == "paper" || 2 * gap >= static_cast<std::int64_t>(groups)) return 0;
      return std::max<std::int64_t>(64, 4 * (gap + 1));
    }
    if (block_ > 0 && 2 * gap >= static_cast<std::int64_t>(groups)) {
      throw NodeError("block " + std::to_string(block_) + " with min_gap " + std::to_string(gap) + " of " +
                          std::to_string(groups) + " groups: an emission at a block's join must differ from min_gap "
                          "emissions on either side, and no group is left",
                      "set min_gap to at most " + std::to_string((static_cast<std::int64_t>(groups) - 1) / 2) +
                          ", or block to 0 (one chain from emission 0) or -1");
    }
    if (block_ > 0 && block_ < 4 * (gap + 1)) {
      throw NodeError("block " + std::to_string(block_) + " is too short for min_gap " + std::to_string(gap) +
                          " (a block opens with min_gap emissions and must leave room for the chain's own draws)",
                      "set block to at least " + std::to_string(4 * (gap + 1)) + ", 0 for one chain, or -1");
    }
    return block_;
  }

  std::shared_ptr<Sequence> make_loop(const GroupDB& db, const Sequence& endless, double interval) const {
    std::size_t span = 0;
    for (const Group& g : db.groups()) span = std::max(span, g.frames());
    if (loop_frames_ <= static_cast<std::int64_t>(span)) {
      throw NodeError("loop_frames " + std::to_string(loop_frames_) + " is not longer than the " + std::to_string(span) +
                          " frames a group's water spends in the scene, so one emission would meet itself a loop later",
                      "set loop_frames above " + std::to_string(span));
    }
    const auto k = static_cast<std::size_t>(std::max<double>(1.0, std::round(static_cast<double>(loop_frames_) / interval)));
    return std::make_shared<Sequence>(endless.groups(), copy_p(endless),
                                      mode_, static_cast<double>(loop_frames_) / static_cast<double>(k), seed_,
                                      start_group_, endless.min_gap(), closed_loop(endless, k));
  }

  static std::vector<double> copy_p(const Sequence& s) {
    std::vector<double> p(s.groups() * s.groups());
    for (std::size_t i = 0; i < s.groups(); ++i)
      for (std::size_t j = 0; j < s.groups(); ++j) p[i * s.groups() + j] = s.p(i, j);
    return p;
  }

 public:

 private:
  std::string mode_;
  double sigma_factor_;
  bool forbid_repeats_;
  double interval_;
  std::uint64_t seed_;
  std::int64_t start_group_;
  std::int64_t min_gap_;
  double variety_;
  std::int64_t loop_frames_;
  std::int64_t block_;
};

SPILLWAY_REGISTER_NODE(MarkovSequencer);

}  // namespace spillway::database
