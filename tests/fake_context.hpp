// Only what a node sees of the executor: inputs in, outputs and metrics out. For tests that
// call a node's compute() directly (the Writer's formats, MarchingCubes, Preview).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "spillway/node.hpp"
#include "spillway/param.hpp"
#include "spillway/value.hpp"

namespace spillway::testing {

class FakeContext : public ComputeContext {
 public:
  ValuePtr input(const std::string& port) const override {
    const auto it = inputs.find(port);
    return it == inputs.end() ? nullptr : it->second;
  }
  const Params& params() const override { return params_; }
  std::optional<std::int64_t> frame() const override { return frame_number; }
  void set_output(const std::string& port, ValuePtr value) override { outputs[port] = std::move(value); }
  void metric(const std::string& name, double value) override { metrics[name] = value; }
  void warning(const std::string& message) override { warnings.push_back(message); }
  void progress(double) override { check_cancelled(); }
  void check_cancelled() const override {
    if (cancelled) throw Cancelled();
  }
  const std::string& node_name() const override { return name_; }
  std::uint64_t derive_seed(std::uint64_t base) const override { return base; }

  std::map<std::string, ValuePtr> inputs;
  std::map<std::string, ValuePtr> outputs;
  std::map<std::string, double> metrics;
  std::vector<std::string> warnings;
  std::optional<std::int64_t> frame_number;
  bool cancelled = false;
  Params params_;

 private:
  std::string name_ = "node";
};

}  // namespace spillway::testing
