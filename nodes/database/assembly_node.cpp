// The FrameAssembly node: the particles of one endless frame, assembled from
// the emission schedule and the database, with no simulation. Any frame is
// computed on its own (frame 1,000,000 without the frames before it).
#include <algorithm>
#include <cmath>

#include "../common/param_builders.hpp"
#include "group_db.hpp"
#include "sequence.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::float_param;

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}
}  // namespace

class FrameAssembly final : public Node {
 public:
  explicit FrameAssembly(const Params& p) : fade_(p.get_float("fade_frames")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "FrameAssembly";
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
    const auto& groups = db->groups();
    if (seq->groups() != groups.size()) {
      throw NodeError("the sequence is over " + std::to_string(seq->groups()) + " groups, the database has " +
                          std::to_string(groups.size()),
                      "connect the MarkovSequencer built from this database");
    }
    // Extent of a trajectory around its capture: rows before and after it.
    std::int64_t before = 0, after = 0;
    for (const Group& g : groups) {
      before = std::max<std::int64_t>(before, static_cast<std::int64_t>(g.capture_row()));
      after = std::max<std::int64_t>(after, static_cast<std::int64_t>(g.frames()) - 1 - static_cast<std::int64_t>(g.capture_row()));
    }
    const double interval = seq->interval();
    const std::int64_t f = *ctx.frame() + before + after;  // frame 0 already holds every overlapping emission
    // Emissions whose window [c_k - before, c_k + after] holds f, c_k = round(k * interval).
    const auto k_first = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor((static_cast<double>(f - after)) / interval)) - 1);
    const auto k_last = static_cast<std::int64_t>(std::ceil(static_cast<double>(f + before) / interval)) + 1;
    const std::vector<std::int64_t> chain = seq->groups_until(k_last);
    ParticlesBuilder out;
    out.origin(db->origin()).time(static_cast<double>(*ctx.frame()) / db->fps());
    std::size_t emissions = 0;
    for (std::int64_t k = k_first; k <= k_last; ++k) {
      const Group& g = groups[static_cast<std::size_t>(chain[static_cast<std::size_t>(k)])];
      const auto c = static_cast<std::int64_t>(std::llround(static_cast<double>(k) * interval));
      const std::int64_t row = static_cast<std::int64_t>(g.capture_row()) + (f - c);
      if (row < 0 || row >= static_cast<std::int64_t>(g.frames())) continue;
      ++emissions;
      const auto r = static_cast<std::size_t>(row);
      for (std::size_t i = 0; i < g.size(); ++i) {
        if (!g.is_alive(r, i)) continue;
        // Age within the particle's life in this emission, for the fades.
        std::size_t born = r, dies = r;
        while (born > 0 && g.is_alive(born - 1, i)) --born;
        while (dies + 1 < g.frames() && g.is_alive(dies + 1, i)) ++dies;
        double w = 1.0;
        if (fade_ > 0.0) {
          w = std::min(smoothstep(static_cast<double>(r - born + 1) / fade_), smoothstep(static_cast<double>(dies - r + 1) / fade_));
        }
        const float* x = g.position(r, i);
        const float* xa = g.position(r > born ? r - 1 : r, i);
        const float* xb = g.position(r < dies ? r + 1 : r, i);
        const double span = static_cast<double>((r < dies ? r + 1 : r) - (r > born ? r - 1 : r));
        std::array<double, 3> pos{}, vel{};
        for (int a = 0; a < 3; ++a) {
          pos[a] = db->origin()[a] + static_cast<double>(x[a]);
          vel[a] = span > 0.0 ? (static_cast<double>(xb[a]) - static_cast<double>(xa[a])) * db->fps() / span : 0.0;
        }
        out.add(static_cast<std::uint64_t>(k) * (1ull << 24) + i, pos, vel, std::nullopt, static_cast<float>(w));
      }
    }
    ctx.metric("emissions_active", static_cast<double>(emissions));
    auto particles = std::make_shared<Particles>(std::move(out).build());
    ctx.metric("particles", static_cast<double>(particles->size()));
    ctx.set_output("particles", std::move(particles));
  }

 private:
  double fade_;
};

SPILLWAY_REGISTER_NODE(FrameAssembly);

}  // namespace spillway::database
