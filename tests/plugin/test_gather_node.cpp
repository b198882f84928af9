// A test node that gathers a per-frame scalar over the run's frame range (FrameMode::Gather), built
// into the test plugin beside test_nodes.cpp.
#include <cstdint>
#include <vector>

#include "spillway/registry.hpp"

namespace {

using namespace spillway;

// Refuses frames out of order or twice, so a run that hands them over wrongly fails.
class Gather final : public Node {
 public:
  explicit Gather(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Gather";
    s.category = "test";
    s.doc = "Once per run: a table (frame, value) of a per-frame scalar over the frame range, in the order "
            "the frames were handed over; fails on a frame out of order or seen twice.";
    s.frames = FrameMode::Gather;
    s.inputs = {{"in", "scalar", "the per-frame value (gathered)"}};
    s.outputs = {{"out", "table", "columns frame, value: one row a frame"}};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    if (ctx.input("in")) throw NodeError("a gathered input must not be given whole");
    std::vector<double> frames, values;
    ctx.for_each_frame([&](std::int64_t frame, const std::map<std::string, ValuePtr>& in) {
      if (!frames.empty() && static_cast<double>(frame) <= frames.back())
        throw NodeError("frame " + std::to_string(frame) + " handed over after frame " +
                        std::to_string(static_cast<std::int64_t>(frames.back())));
      frames.push_back(static_cast<double>(frame));
      values.push_back(std::dynamic_pointer_cast<const Scalar>(in.at("in"))->value);
      ctx.progress(static_cast<double>(frames.size()) / static_cast<double>(ctx.gathered_frames()));
    });
    ctx.metric("gathered_frames", static_cast<double>(ctx.gathered_frames()));
    auto t = std::make_shared<Table>();
    t->add("frame", std::move(frames));
    t->add("value", std::move(values));
    ctx.set_output("out", t);
  }
};
SPILLWAY_REGISTER_NODE(Gather);

// Per frame whatever it is fed, so it can be wired where the loader must refuse a per-frame consumer.
class Tick final : public Node {
 public:
  explicit Tick(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Tick";
    s.category = "test";
    s.doc = "Per frame: the frame number; its input, of any type, is ignored.";
    s.frames = FrameMode::PerFrame;
    s.inputs = {{"in", "any", "ignored", true}};
    s.outputs = {{"out", "scalar", "the frame number"}};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    ctx.set_output("out", std::make_shared<Scalar>(static_cast<double>(*ctx.frame())));
  }
};
SPILLWAY_REGISTER_NODE(Tick);

}  // namespace
