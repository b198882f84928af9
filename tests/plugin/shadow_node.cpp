// A plugin that registers a node type of a built-in lazy family (MarchingCubes): refused as a duplicate
// whether or not the family was opened (tests/test_library_index.cpp).
#include "spillway/registry.hpp"

SPILLWAY_PLUGIN();

namespace {

using namespace spillway;

class Shadow final : public Node {
 public:
  explicit Shadow(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "MarchingCubes";
    s.doc = "a plugin's node of a built-in name";
    s.outputs = {PortSpec{"out", "scalar", "nothing", false}};
    return s;
  }
  void compute(ComputeContext& ctx) override { ctx.set_output("out", std::make_shared<Scalar>(0.0)); }
};

SPILLWAY_REGISTER_NODE(Shadow);

}  // namespace
