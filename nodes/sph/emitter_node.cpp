// The Emitter node: where and how water enters the simulation.
#include <cmath>

#include "spillway/common/param_builders.hpp"
#include "scene.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace spillway::sph {

namespace {

using nodes::enum_param;
using nodes::float_param;
using nodes::int_param;
using nodes::vec3_param;

Vec3 vec3(const Params& p, const std::string& name) { return nodes::vec3_value(p, name); }

}  // namespace

/// An inflow (box or disk inlet) or a block of water at rest. Rows chain via `append`.
class Emitter final : public Node {
 public:
  explicit Emitter(const Params& p) {
    spec_.kind = p.get_string("kind");
    spec_.shape = p.get_string("shape");
    spec_.lower = vec3(p, "lower");
    spec_.upper = vec3(p, "upper");
    spec_.center = vec3(p, "center");
    spec_.direction = vec3(p, "direction");
    spec_.width = p.get_float("width");
    spec_.height = p.get_float("height");
    spec_.radius = p.get_float("radius");
    spec_.speed = p.get_float("speed");
    spec_.start = p.get_float("start");
    spec_.stop = p.get_float("stop");
    spec_.jitter = p.get_float("jitter");
    spec_.seed = static_cast<std::uint64_t>(p.get_int("seed"));
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Emitter";
    s.category = "sph";
    s.doc =
        "Where water enters an SPHSolver. `kind: block` fills the box [lower, upper] with particles at rest on a "
        "cubic lattice of the solver's spacing (2 x particle_radius). `kind: inflow` emits through an inlet "
        "centred at `center` facing `direction` (a `box` inlet width x height, or a `disk` of `radius`): a new "
        "layer of particles at `speed` whenever the last one has advanced one spacing, for start <= t < stop. "
        "`jitter` moves each particle by up to that fraction of the spacing, drawn from `seed` (deterministic); "
        "the SPHSolver relaxes jittered blocks to the rest density before t = 0 (without it, jitter 0.3 starts "
        "particles 0.4 spacings apart and the first pressure solve throws them apart at up to 5 m/s). "
        "Blocks that overlap fill their union once (the later block leaves out the shared lattice points, with "
        "a warning), so an L-shaped fill can be two blocks. A block or inlet that is partly inside a container "
        "keeps only its samples inside it (the SPHSolver warns with the count). "
        "Several emitters chain: connect one's `emitters` output to the next one's `append` input.";
    s.inputs = {PortSpec{"append", Table::type(), "emitters to add this one to (another Emitter's output)", true}};
    s.outputs = {PortSpec{"emitters", Table::type(), "the emitters, one row each (append's rows first)", false}};
    s.params = {
        enum_param("kind", "block", {"block", "inflow"}, "an initial block of water at rest, or a continuous inflow"),
        enum_param("shape", "box", {"box", "disk"}, "inflow inlet shape (a block is always a box)"),
        vec3_param("lower", std::vector<double>{0, 0, 0}, "m", "block: lower corner"),
        vec3_param("upper", std::vector<double>{0, 0, 0}, "m", "block: upper corner"),
        vec3_param("center", std::vector<double>{0, 0, 0}, "m", "inflow: centre of the inlet"),
        vec3_param("direction", std::vector<double>{1, 0, 0}, "", "inflow: flow direction (normalised)"),
        float_param("width", 0.0, "m", "box inlet: extent across the flow, horizontal", 0.0),
        float_param("height", 0.0, "m", "box inlet: extent across the flow, the other direction", 0.0),
        float_param("radius", 0.0, "m", "disk inlet radius", 0.0),
        float_param("speed", 1.0, "m/s", "inflow speed", 0.0, 1000.0),
        float_param("start", 0.0, "s", "inflow: first emission time", 0.0),
        float_param("stop", 1e30, "s", "inflow: no emission from this time on", 0.0),
        float_param("jitter", 0.0, "",
                    "random offset of each particle per axis, a fraction of the spacing (blocks are relaxed to the "
                    "rest density before t = 0)",
                    0.0, 0.3),
        int_param("seed", 1, "seed of the jitter", 0),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& p = c.params;
      if (p.get_string("kind") == "block") {
        const auto& lo = p.get_floats("lower");
        const auto& hi = p.get_floats("upper");
        for (int a = 0; a < 3; ++a) {
          if (!(hi[a] > lo[a])) {
            problems.push_back({"upper", "a block needs upper > lower on every axis (axis " + std::string(1, "xyz"[a]) +
                                             ": lower " + format_param(ParamValue(lo[a])) + ", upper " + format_param(ParamValue(hi[a])) + ")",
                                "set 'lower' and 'upper' to the corners of the water block"});
            break;
          }
        }
      } else {
        const auto& d = p.get_floats("direction");
        if (std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) < 1e-9) {
          problems.push_back({"direction", "the inflow direction is zero", "set 'direction' to the flow direction, e.g. [1, 0, 0]"});
        }
        if (p.get_string("shape") == "box" && (p.get_float("width") <= 0.0 || p.get_float("height") <= 0.0)) {
          problems.push_back({"width", "a box inlet needs width > 0 and height > 0", "set 'width' and 'height' of the inlet"});
        }
        if (p.get_string("shape") == "disk" && p.get_float("radius") <= 0.0) {
          problems.push_back({"radius", "a disk inlet needs radius > 0", "set 'radius' of the inlet"});
        }
        if (p.get_float("speed") <= 0.0) {
          problems.push_back({"speed", "an inflow needs speed > 0", "set 'speed' in m/s"});
        }
        if (!(p.get_float("stop") > p.get_float("start"))) {
          problems.push_back({"stop", "stop must be after start", "set 'stop' > 'start', or leave 'stop' out"});
        }
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    std::vector<EmitterSpec> rows;
    if (auto previous = ctx.input_as<Table>("append")) rows = emitters_from_table(*previous);
    EmitterSpec e = spec_;
    if (e.kind == "inflow") {
      const double n = std::sqrt(e.direction[0] * e.direction[0] + e.direction[1] * e.direction[1] +
                                 e.direction[2] * e.direction[2]);
      for (double& c : e.direction) c /= n;
    } else {
      e.shape = "box";
    }
    rows.push_back(e);
    ctx.set_output("emitters", emitters_to_table(rows));
  }

 private:
  EmitterSpec spec_;
};

SPILLWAY_REGISTER_NODE(Emitter);

}  // namespace spillway::sph
