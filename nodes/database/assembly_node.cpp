// The FrameAssembly node: the particles of one endless frame, assembled from
// the emission schedule and the database, with no simulation. Any frame is
// computed on its own (frame 1,000,000 without the frames before it).
#include <algorithm>
#include <cmath>

#include "../common/param_builders.hpp"
#include "assembly.hpp"
#include "group_db.hpp"
#include "sequence.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::float_param;
}  // namespace

class FrameAssembly final : public Node {
 public:
  explicit FrameAssembly(const Params& p) : fade_(p.get_float("fade_frames")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "FrameAssembly";
    s.version = "2";  // 2: float arithmetic for velocities and weights
    s.category = "database";
    s.frames = FrameMode::PerFrame;
    s.doc =
        "The particles of endless frame f: every emission of the schedule active at f, each of its particles at "
        "its recorded position for the emission's local time (emission k replays its group's trajectories with "
        "the capture instant at frame k x interval, offset so that frame 0 is already in the steady state), and a "
        "weight in [0, 1] that fades an emission's particles in over their first `fade_frames` frames and out "
        "over their last, so overlapping groups cross-fade. Velocities are central differences of the recorded "
        "positions. Ids: emission k's particle i is k x 2^24 + i. Any frame is computed on its own.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false},
                PortSpec{"sequence", Sequence::type(), "the emission schedule (MarkovSequencer)", false}};
    s.outputs = {PortSpec{"particles", Particles::type(), "the particles of this frame, with weights", false}};
    s.params = {float_param("fade_frames", 3.0, "frames", "length of the fade in and out of an emission's particles", 0.0)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const auto seq = ctx.input_as<Sequence>("sequence");
    if (seq->groups() != db->groups().size()) {
      throw NodeError("the sequence is over " + std::to_string(seq->groups()) + " groups, the database has " +
                          std::to_string(db->groups().size()),
                      "connect the MarkovSequencer built from this database");
    }
    std::vector<std::int64_t> chain;
    AssemblyStats stats;
    auto particles = std::make_shared<Particles>(assemble_frame(*db, *seq, *ctx.frame(), fade_, chain, &stats));
    ctx.metric("emissions_active", static_cast<double>(stats.emissions_active));
    ctx.metric("particles", static_cast<double>(particles->size()));
    ctx.set_output("particles", std::move(particles));
  }

 private:
  double fade_;
};

SPILLWAY_REGISTER_NODE(FrameAssembly);

}  // namespace spillway::database
