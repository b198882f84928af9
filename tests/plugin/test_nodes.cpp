// The engine's own test nodes, built as a real plugin (libspillway_testnodes.so)
// so that plugin loading is exercised by every end-to-end test.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <stdexcept>
#include <thread>

#include "spillway/registry.hpp"

SPILLWAY_PLUGIN();

namespace {

using namespace spillway;

ParamSpec float_param(std::string name, double def, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Float;
  p.default_value = def;
  p.doc = std::move(doc);
  return p;
}

ParamSpec int_param(std::string name, std::int64_t def, std::string doc, double min = 0) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Int;
  p.default_value = def;
  p.min = min;
  p.doc = std::move(doc);
  return p;
}

class Constant final : public Node {
 public:
  explicit Constant(const Params& p) : value_(p.get_float("value")), nan_(p.get_bool("nan")) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Constant";
    s.category = "test";
    s.doc = "Outputs a constant scalar.";
    s.outputs = {{"out", "scalar", "the value"}};
    ParamSpec v = float_param("value", 1.0, "the value");
    v.min = -1e6;
    v.max = 1e6;
    ParamSpec nan;
    nan.name = "nan";
    nan.type = ParamType::Bool;
    nan.default_value = false;
    nan.doc = "output NaN instead (to test non-finite rejection)";
    s.params = {v, nan};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    ctx.set_output("out", std::make_shared<Scalar>(nan_ ? std::nan("") : value_));
  }

 private:
  double value_;
  bool nan_;
};
SPILLWAY_REGISTER_NODE(Constant);

class Add final : public Node {
 public:
  explicit Add(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Add";
    s.category = "test";
    s.doc = "Adds two scalars; per frame when an input is.";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"a", "scalar", "first term"}, {"b", "scalar", "second term", true}};
    s.outputs = {{"out", "scalar", "a + b"}};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    double b = ctx.input("b") ? ctx.input_as<Scalar>("b")->value : 0.0;
    ctx.set_output("out", std::make_shared<Scalar>(ctx.input_as<Scalar>("a")->value + b));
  }
};
SPILLWAY_REGISTER_NODE(Add);

class Scale final : public Node {
 public:
  explicit Scale(const Params& p) : factor_(p.get_float("factor")) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Scale";
    s.category = "test";
    s.doc = "Multiplies a scalar by a factor; per frame when its input is.";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"in", "scalar", "the value"}};
    s.outputs = {{"out", "scalar", "in * factor"}};
    ParamSpec f = float_param("factor", 2.0, "multiplier");
    f.min = -1000;
    f.max = 1000;
    ParamSpec label;
    label.name = "label";
    label.type = ParamType::String;
    label.default_value = std::string("");
    label.doc = "free text that does not enter the cache key";
    label.invalidates = false;
    s.params = {f, label};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    ctx.metric("factor", factor_);
    ctx.set_output("out", std::make_shared<Scalar>(ctx.input_as<Scalar>("in")->value * factor_));
  }

 private:
  double factor_;
};
SPILLWAY_REGISTER_NODE(Scale);

class Ramp final : public Node {
 public:
  explicit Ramp(const Params& p) : base_(p.get_float("base")), step_(p.get_float("step")) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Ramp";
    s.category = "test";
    s.doc = "Per frame: base + step * frame.";
    s.frames = FrameMode::PerFrame;
    s.outputs = {{"out", "scalar", "the value at this frame"}};
    s.params = {float_param("base", 0.0, "value at frame 0"), float_param("step", 1.0, "increase per frame")};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    ctx.set_output("out", std::make_shared<Scalar>(base_ + step_ * static_cast<double>(*ctx.frame())));
  }

 private:
  double base_, step_;
};
SPILLWAY_REGISTER_NODE(Ramp);

// Deterministic pseudo-random floats from a seed; static, or per frame with a seed per frame.
class Noise final : public Node {
 public:
  explicit Noise(const Params& p) : count_(p.get_int("count")), seed_(static_cast<std::uint64_t>(p.get_int("seed"))) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Noise";
    s.category = "test";
    s.doc = "An array of `count` pseudo-random floats in [0,1), from `seed` mixed with the node type and the frame.";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"clock", "scalar", "connect a per-frame value to make this per frame", true}};
    s.outputs = {{"out", "array", "count x 1 floats"}};
    s.params = {int_param("count", 1000, "number of floats"), int_param("seed", 1, "base seed")};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    std::mt19937_64 rng(ctx.derive_seed(seed_));
    std::uniform_real_distribution<float> u(0.f, 1.f);
    std::vector<float> data(static_cast<std::size_t>(count_));
    for (std::size_t i = 0; i < data.size(); ++i) {
      data[i] = u(rng);
      if (i % 65536 == 0) ctx.progress(static_cast<double>(i) / static_cast<double>(data.size()));
    }
    ctx.set_output("out", std::make_shared<Array>(std::vector<std::size_t>{data.size(), 1}, std::move(data)));
  }

 private:
  std::int64_t count_;
  std::uint64_t seed_;
};
SPILLWAY_REGISTER_NODE(Noise);

class Sum final : public Node {
 public:
  explicit Sum(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Sum";
    s.category = "test";
    s.doc = "Sum of an array's elements (in double).";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"in", "array", "the array"}};
    s.outputs = {{"out", "scalar", "the sum"}};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    double sum = 0;
    for (float f : ctx.input_as<Array>("in")->data()) sum += f;
    ctx.metric("sum", sum);
    ctx.set_output("out", std::make_shared<Scalar>(sum));
  }
};
SPILLWAY_REGISTER_NODE(Sum);

class ToTable final : public Node {
 public:
  explicit ToTable(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.ToTable";
    s.category = "test";
    s.doc = "A one-row table (frame, value) from a scalar.";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"in", "scalar", "the value"}};
    s.outputs = {{"out", "table", "columns frame, value"}};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    auto t = std::make_shared<Table>();
    t->add("frame", std::vector<double>{static_cast<double>(ctx.frame().value_or(-1))});
    t->add("value", std::vector<double>{ctx.input_as<Scalar>("in")->value});
    ctx.set_output("out", t);
  }
};
SPILLWAY_REGISTER_NODE(ToTable);

// Sleeps in small steps (polling cancellation), after writing a marker file so a test knows it started.
class Sleep final : public Node {
 public:
  explicit Sleep(const Params& p) : seconds_(p.get_float("seconds")), marker_(p.get_string("marker")) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Sleep";
    s.category = "test";
    s.doc = "Passes a scalar through after sleeping; writes `marker` when it starts.";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"in", "scalar", "the value"}};
    s.outputs = {{"out", "scalar", "the same value"}};
    ParamSpec sec = float_param("seconds", 1.0, "how long to sleep");
    sec.min = 0;
    sec.units = "s";
    ParamSpec marker;
    marker.name = "marker";
    marker.type = ParamType::OutputPath;
    marker.default_value = std::string("sleep.started");
    marker.invalidates = false;
    marker.doc = "file written when the sleep starts";
    s.params = {sec, marker};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    { std::ofstream(marker_) << "started\n"; }
    auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      double done = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (done >= seconds_) break;
      ctx.progress(seconds_ > 0 ? done / seconds_ : 1.0);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ctx.set_output("out", ctx.input("in"));
  }

 private:
  double seconds_;
  std::string marker_;
};
SPILLWAY_REGISTER_NODE(Sleep);

// Fails on purpose: when constructed (proves a node was not built) or when computing.
class Explode final : public Node {
 public:
  explicit Explode(const Params& p) : when_(p.get_string("when")) {
    if (when_ == "construct") throw std::runtime_error("test.Explode was constructed");
  }
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Explode";
    s.category = "test";
    s.doc = "Fails on purpose, when constructed or when computed.";
    s.frames = FrameMode::Inherit;
    s.inputs = {{"in", "scalar", "anything", true}};
    s.outputs = {{"out", "scalar", "never produced"}};
    ParamSpec when;
    when.name = "when";
    when.type = ParamType::Enum;
    when.choices = {"construct", "compute"};
    when.default_value = std::string("construct");
    when.doc = "when to fail";
    ParamSpec at = int_param("at_frame", -1, "compute: fail only at this frame (-1: always); other frames pass `in` on", -1);
    s.params = {when, at};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    const auto at = ctx.params().get_int("at_frame");
    if (at >= 0 && ctx.frame() && *ctx.frame() != at) {
      ValuePtr in = ctx.input("in");
      ctx.set_output("out", in ? in : std::make_shared<Scalar>(0.0));
      return;
    }
    throw NodeError("test.Explode computed", "do not connect test.Explode to anything you need");
  }

 private:
  std::string when_;
};
SPILLWAY_REGISTER_NODE(Explode);

// Reads a file: its content hash is part of the cache key, so editing the file reruns this.
class FileSize final : public Node {
 public:
  explicit FileSize(const Params& p) : file_(p.get_string("file")) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.FileSize";
    s.category = "test";
    s.doc = "Outputs the size in bytes of an input file.";
    s.outputs = {{"out", "scalar", "bytes"}};
    ParamSpec f;
    f.name = "file";
    f.type = ParamType::InputFile;
    f.doc = "the file to measure";
    s.params = {f};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    std::ifstream in(file_, std::ios::binary | std::ios::ate);
    if (!in) throw NodeError("cannot read '" + file_ + "'");
    ctx.set_output("out", std::make_shared<Scalar>(static_cast<double>(in.tellg())));
  }

 private:
  std::string file_;
};
SPILLWAY_REGISTER_NODE(FileSize);

// Static on purpose: computed once, so it cannot take a per-frame input.
class Hold final : public Node {
 public:
  explicit Hold(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "test.Hold";
    s.category = "test";
    s.doc = "Passes a scalar through; always static (computed once per run).";
    s.frames = FrameMode::Static;
    s.inputs = {{"in", "scalar", "the value"}};
    s.outputs = {{"out", "scalar", "the same value"}};
    return s;
  }
  void compute(ComputeContext& ctx) override { ctx.set_output("out", ctx.input("in")); }
};
SPILLWAY_REGISTER_NODE(Hold);

}  // namespace
