// The Blend node (paper section 3.4): database A's flow switches, at the capture
// box, to database B's, over a window of frames (blend.hpp).
#include <cmath>
#include <stdexcept>

#include "spillway/common/param_builders.hpp"
#include "blend.hpp"
#include "group_db.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::enum_param;
using nodes::int_param;

/// Metrics are finite numbers; a spike over a zero baseline is reported as 1e12.
double finite(double v) { return std::isfinite(v) ? v : 1e12; }
}  // namespace

class BlendNode final : public Node {
 public:
  explicit BlendNode(const Params& p) {
    options_.window = static_cast<int>(p.get_int("window"));
    options_.weight = p.get_string("weight") == "linear" ? BlendWeight::Linear : BlendWeight::Smooth;
    options_.path = p.get_string("path") == "lerp" ? BlendPath::Lerp : BlendPath::Offset;
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Blend";
    s.version = "5";  // 2: path offset; 3: each particle switches where it passes the box; 4: partners chosen by cores;
                      // 5: square matchings from 768 rows by candidate lists (an equal-cost optimum may differ)
    s.category = "database";
    s.doc =
        "Blends two particle databases (paper section 3.4): B is translated so that the capture boxes coincide; "
        "each group of A is switched to the group of B of least matching cost (Eq. 1: the exact matching of the groups' own water, their cores, where "
        "they pass the box; groups of different sizes: the smaller matched into the larger; then every particle, margins included, is matched within the chosen pair). Each matched "
        "particle follows A's trajectory up to the capture, then its position blends from A's into its partner's "
        "in B (time-aligned at B's capture) over `window` frames, and follows B after it. A particles left "
        "unmatched (A's group the larger) keep following A. `path: offset` (the default) "
        "moves a particle along B's path from the switch on, plus its offset from B's at the switch, decaying by "
        "the weight, so blended water goes around B's solids; `path: lerp` blends positions, (1 - w) A + w B, as "
        "the paper does, which follows A's path into the window (through a solid of B's that lies there). `weight: linear` is the paper's blend (the velocity "
        "jumps at the window's ends); `smooth` (smoothstep) keeps it continuous. The output is a database with "
        "A's groups, ids, capture frames, box and frame rate, for Similarity, MarkovSequencer and FrameAssembly. "
        "Different frame rates, capture boxes of different sizes, or an empty database are errors. Metrics: the "
        "acceleration spike ratios: the max over particles of |second difference of position| at the window's "
        "start and end, over the median of that per-frame max elsewhere (1: no spike).";
    s.inputs = {PortSpec{"a", GroupDB::type(), "the database whose flow comes first", false},
                PortSpec{"b", GroupDB::type(), "the database whose flow follows", false}};
    s.outputs = {PortSpec{"db", GroupDB::type(), "the blended database", false}};
    s.params = {int_param("window", 10, "frames over which positions blend from A's to B's", 1, 100000),
                enum_param("weight", "smooth", {"linear", "smooth"},
                           "the blend weight over the window: linear (the paper) or smoothstep"),
                enum_param("path", "offset", {"offset", "lerp"},
                           "offset: B's path plus the offset at the switch, decaying (keeps out of B's solids); "
                           "lerp: the paper's (1 - w) A + w B, which follows A's path through the window")};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto a = ctx.input_as<GroupDB>("a");
    const auto b = ctx.input_as<GroupDB>("b");
    BlendStats stats;
    std::shared_ptr<GroupDB> out;
    try {
      out = blend_databases(*a, *b, options_, &stats);
    } catch (const std::invalid_argument& e) {
      throw NodeError(std::string("cannot blend: ") + e.what(),
                      "blend databases captured at the same frame rate, in boxes of the same size, each with groups");
    }
    double mean_cost = 0.0;
    for (double c : stats.cost) mean_cost += c;
    if (!stats.cost.empty()) mean_cost /= static_cast<double>(stats.cost.size());
    ctx.metric("matched_groups", static_cast<double>(stats.matched_groups));
    ctx.metric("matched_particles", static_cast<double>(stats.matched_particles));
    ctx.metric("unmatched_particles", static_cast<double>(stats.unmatched_particles));
    ctx.metric("mean_cost", mean_cost);
    ctx.metric("seconds", stats.seconds);
    ctx.metric("spike_start", stats.spike.start);
    ctx.metric("spike_end", stats.spike.end);
    ctx.metric("spike_baseline", stats.spike.baseline);
    ctx.metric("spike_ratio_start", finite(stats.spike.start_ratio));
    ctx.metric("spike_ratio_end", finite(stats.spike.end_ratio));
    ctx.set_output("db", std::move(out));
  }

 private:
  BlendOptions options_;
};

SPILLWAY_REGISTER_NODE(BlendNode);

}  // namespace spillway::database
