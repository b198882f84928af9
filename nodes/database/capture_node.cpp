// The CaptureBox node: which particles form the groups of the database
// (paper section 3.1). At each frame from start_time on, when more than n_min
// particles that belong to no group yet are inside the box, they form a group;
// until `groups` groups have formed.
#include <cmath>
#include <unordered_set>

#include "../common/param_builders.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::float_param;
using nodes::int_param;
using nodes::vec3_param;
using nodes::vec3_value;
}  // namespace

class CaptureBox final : public Node {
 public:
  explicit CaptureBox(const Params& p)
      : lower_(vec3_value(p, "box_lower")), upper_(vec3_value(p, "box_upper")), n_min_(p.get_int("n_min")),
        groups_(p.get_int("groups")), start_time_(p.get_float("start_time")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "CaptureBox";
    s.category = "database";
    s.doc =
        "Forms the groups of a particle database from a simulation's frames (paper section 3.1): at each frame "
        "from `start_time` on (skip the transient before the flow is steady), when more than `n_min` particles "
        "that belong to no group yet are inside the box [box_lower, box_upper], they form a group; repeated until "
        "`groups` groups have formed. Each particle joins at most one group. If the frames run out first, the "
        "error says how many formed and what to change. Output: one row per grouped particle (group, frame, id).";
    s.inputs = {PortSpec{"frames", ParticleFrames::type(), "the simulation (an SPHSolver's frames)", false}};
    s.outputs = {PortSpec{"captures", Table::type(), "group, capture frame and id of every grouped particle", false},
                 PortSpec{"box", Vector::type(), "the capture box: lower x y z, upper x y z", false}};
    s.params = {
        vec3_param("box_lower", std::nullopt, "m", "lower corner of the capture box"),
        vec3_param("box_upper", std::nullopt, "m", "upper corner of the capture box"),
        int_param("n_min", 100, "a group forms when more than this many ungrouped particles are in the box", 0),
        int_param("groups", 20, "M: how many groups to form", 1, 1000000),
        float_param("start_time", 0.0, "s", "frames before this time are skipped", 0.0),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& lo = c.params.get_floats("box_lower");
      const auto& hi = c.params.get_floats("box_upper");
      for (int a = 0; a < 3; ++a) {
        if (!(hi[a] > lo[a])) {
          problems.push_back({"box_upper", "the capture box needs box_upper > box_lower on every axis",
                              "set the box's corners across the flow"});
          break;
        }
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto frames = ctx.input_as<ParticleFrames>("frames");
    std::unordered_set<std::uint64_t> grouped;
    std::vector<double> group_col, frame_col, id_col;
    std::int64_t formed = 0;
    std::size_t most_in_box = 0;
    std::int64_t first_frame = -1;
    for (std::size_t f = 0; f < frames->size() && formed < groups_; ++f) {
      const Particles& p = frames->frame(f);
      if (p.time() + 1e-12 < start_time_) continue;
      if (first_frame < 0) first_frame = static_cast<std::int64_t>(f);
      std::vector<std::uint64_t> inside;
      for (std::size_t i = 0; i < p.size(); ++i) {
        const auto x = p.absolute_position(i);
        bool in = true;
        for (int a = 0; a < 3; ++a) in = in && x[a] >= lower_[a] && x[a] <= upper_[a];
        if (in && !grouped.count(p.ids()[i])) inside.push_back(p.ids()[i]);
      }
      most_in_box = std::max(most_in_box, inside.size());
      if (static_cast<std::int64_t>(inside.size()) <= n_min_) continue;
      for (std::uint64_t id : inside) {
        grouped.insert(id);
        group_col.push_back(static_cast<double>(formed));
        frame_col.push_back(static_cast<double>(f));
        id_col.push_back(static_cast<double>(id));
      }
      ++formed;
      ctx.check_cancelled();
    }
    if (formed < groups_) {
      throw NodeError(
          "only " + std::to_string(formed) + " of " + std::to_string(groups_) + " groups formed in the " +
              std::to_string(frames->size()) + " frames (from start_time " + std::to_string(start_time_) +
              " s); at most " + std::to_string(most_in_box) + " ungrouped particles were in the box at once, n_min is " +
              std::to_string(n_min_),
          "lower n_min, simulate longer (the SPHSolver's duration), make the box bigger, or ask for fewer groups");
    }
    ctx.metric("groups", static_cast<double>(formed));
    ctx.metric("particles_grouped", static_cast<double>(id_col.size()));
    ctx.metric("first_capture_frame", frame_col.empty() ? 0.0 : frame_col.front());
    ctx.metric("last_capture_frame", frame_col.empty() ? 0.0 : frame_col.back());
    auto table = std::make_shared<Table>();
    table->add("group", std::move(group_col));
    table->add("frame", std::move(frame_col));
    table->add("id", std::move(id_col));
    ctx.set_output("captures", std::move(table));
    ctx.set_output("box", std::make_shared<Vector>(std::vector<double>{lower_[0], lower_[1], lower_[2], upper_[0],
                                                                       upper_[1], upper_[2]}));
  }

 private:
  std::array<double, 3> lower_, upper_;
  std::int64_t n_min_, groups_;
  double start_time_;
};

SPILLWAY_REGISTER_NODE(CaptureBox);

}  // namespace spillway::database
