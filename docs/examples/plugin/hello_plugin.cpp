// example.Wave: a sine wave sampled four times per frame, one table per frame.
#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include "spillway/registry.hpp"

SPILLWAY_PLUGIN();  // exports the plugin ABI version that `spillway --plugin` checks

namespace {
using namespace spillway;

class Wave final : public Node {
 public:
  explicit Wave(const Params& p) : frequency_(p.get_float("frequency")), amplitude_(p.get_float("amplitude")) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "example.Wave";
    s.version = "1";  // bump whenever the same inputs and parameters give different outputs
    s.category = "example";
    s.doc = "height = gain * amplitude * sin(2 pi frequency t), sampled four times per frame at 24 frames/s.";
    s.frames = FrameMode::PerFrame;
    s.inputs = {{"gain", "scalar", "multiplies the amplitude; 1 when not connected", true}};
    s.outputs = {{"wave", "table", "columns time (s) and height (m), four rows"}};
    // clang-format off
    s.params = {{.name = "frequency", .type = ParamType::Float, .default_value = 1.0, .min = 0.0, .max = 100.0,
                 .choices = {}, .size = 0, .units = "Hz", .doc = "oscillations per second"},
                {.name = "amplitude", .type = ParamType::Float, .default_value = 0.5, .min = 0.0, .max = 10.0,
                 .choices = {}, .size = 0, .units = "m", .doc = "height of a crest"}};
    // clang-format on
    return s;
  }

  // Called concurrently for different frames on this one instance: it only reads members.
  void compute(ComputeContext& ctx) override {
    const auto gain = ctx.input_as<Scalar>("gain");  // null: the optional input is not connected
    const double a = amplitude_ * (gain ? gain->value : 1.0);
    std::vector<double> time, height;
    double peak = 0;
    for (int i = 0; i < 4; ++i) {
      time.push_back((static_cast<double>(*ctx.frame()) + i / 4.0) / 24.0);
      height.push_back(a * std::sin(2 * std::numbers::pi * frequency_ * time.back()));
      peak = std::max(peak, std::abs(height.back()));
      ctx.progress((i + 1) / 4.0);  // throws Cancelled once the run is interrupted
    }
    ctx.metric("peak", peak);
    auto table = std::make_shared<Table>();
    table->add("time", std::move(time)).add("height", std::move(height));
    ctx.set_output("wave", std::move(table));
  }

 private:
  const double frequency_, amplitude_;
};
SPILLWAY_REGISTER_NODE(Wave);

}  // namespace
