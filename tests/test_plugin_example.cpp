// The worked example of docs/writing-plugins.md, tested for real: the example
// plugin (docs/examples/plugin/hello_plugin.cpp, built by in_tree.cmake) is
// loaded by the real spillway program, which runs a small graph in a temp dir.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "fake_context.hpp"
#include "spillway/h5.hpp"
#include "spillway/mesh.hpp"
#include "spillway/registry.hpp"
#include "test_util.hpp"

using namespace spillway::testing;

namespace {

/// The built example plugin: $SPILLWAY_EXAMPLE_PLUGIN, else the path in_tree.cmake compiled in.
std::string example_plugin() {
  std::string path = env_or("SPILLWAY_EXAMPLE_PLUGIN");
#ifdef SPILLWAY_EXAMPLE_PLUGIN
  if (path.empty()) path = SPILLWAY_EXAMPLE_PLUGIN;
#endif
  return path;
}

/// Runs spillway with the example plugin only (not the test plugin).
ProcessResult run_with_example(std::vector<std::string> args, const std::filesystem::path& workdir) {
  args.insert(args.begin(), {"--plugin", example_plugin()});
  return run_spillway(args, workdir, /*with_plugin=*/false);
}

const char* kGraph = R"(spillway: 1
frames: 5:6
nodes:
  wave:
    type: example.Wave
    params: {frequency: 1, amplitude: 0.5}
  write:
    type: Writer
    inputs: {value: wave.wave}
    params: {path: "out/wave.{frame:04d}.csv"}
outputs: [write]
)";

std::vector<std::vector<double>> parse_csv(const std::string& text, std::string* header) {
  std::istringstream in(text);
  std::getline(in, *header);
  std::vector<std::vector<double>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<double> row;
    std::istringstream fields(line);
    for (std::string field; std::getline(fields, field, ',');) row.push_back(std::stod(field));
    rows.push_back(row);
  }
  return rows;
}

class PluginExample : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(example_plugin().empty())
        << "the example plugin is not built: include docs/examples/plugin/in_tree.cmake from "
           "tests/CMakeLists.txt, or set SPILLWAY_EXAMPLE_PLUGIN";
    ASSERT_TRUE(std::filesystem::exists(example_plugin())) << example_plugin();
  }
  TempDir dir;
};

TEST_F(PluginExample, NodesListsTheExampleType) {
  ProcessResult r = run_with_example({"nodes"}, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("example.Wave  (v1, per frame, plugin "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("in   gain: scalar (optional)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("param frequency: float = 1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" Hz "), std::string::npos) << r.out;
  // Only the example plugin was loaded: the test nodes are absent.
  EXPECT_EQ(r.out.find("test.Constant"), std::string::npos) << r.out;
}

TEST_F(PluginExample, RunWritesTheSampledWavePerFrame) {
  write_text(dir / "wave.yaml", kGraph);
  ProcessResult r = run_with_example({"run", "wave.yaml", "--report", "report.json", "--quiet"}, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;

  for (int frame : {5, 6}) {
    char name[64];
    std::snprintf(name, sizeof name, "out/wave.%04d.csv", frame);
    ASSERT_TRUE(std::filesystem::exists(dir / name)) << name;
    std::string header;
    auto rows = parse_csv(read_text(dir / name), &header);
    EXPECT_EQ(header, "time,height");
    ASSERT_EQ(rows.size(), 4u);
    for (int i = 0; i < 4; ++i) {
      ASSERT_EQ(rows[i].size(), 2u);
      const double t = (frame + i / 4.0) / 24.0;
      EXPECT_DOUBLE_EQ(rows[i][0], t);
      EXPECT_NEAR(rows[i][1], 0.5 * std::sin(2 * std::numbers::pi * t), 1e-12);
    }
  }
  // Frame 6 starts at t = 0.25 s, a crest: the CSV holds exactly the amplitude.
  const std::string frame6 = read_text(dir / "out/wave.0006.csv");
  EXPECT_TRUE(frame6.starts_with("time,height\n0.25,0.5\n")) << frame6;
  EXPECT_FALSE(std::filesystem::exists(dir / "out/wave.0004.csv"));

  // The metric lands in the report, once per frame.
  auto report = nlohmann::json::parse(read_text(dir / "report.json"));
  const nlohmann::json* wave = nullptr;
  for (const auto& n : report["nodes"])
    if (n["name"] == "wave") wave = &n;
  ASSERT_NE(wave, nullptr);
  EXPECT_EQ((*wave)["status"], "run");
  EXPECT_EQ((*wave)["ran"], 2);
  EXPECT_EQ((*wave)["metrics"]["peak"]["count"], 2);
  EXPECT_DOUBLE_EQ((*wave)["metrics"]["peak"]["max"].get<double>(), 0.5);

  // A second run finds everything in the cache.
  r = run_with_example({"plan", "wave.yaml"}, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("2 cache hit"), std::string::npos) << r.out;
}

TEST_F(PluginExample, ParameterRangesAreCheckedAtLoad) {
  write_text(dir / "wave.yaml", kGraph);
  ProcessResult r = run_with_example({"validate", "wave.yaml", "--set", "wave.amplitude=20"}, dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("parameter 'amplitude' of node 'wave' (example.Wave): value must be <= 10, got 20"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

// The plugin's second file (docs/examples/plugin/mesh_summary.cpp), loaded into this process: its node
// consumes a core Mesh, its value type goes through the type registry, and the built-in Writer writes it
// in the plugin's own format, found by the extension.
TEST_F(PluginExample, ConsumesAMeshAndWritesItsOwnTypeInItsOwnFormat) {
  using namespace spillway;
  Registry::instance().load_plugin(example_plugin());
  const RegisteredNode* node = Registry::instance().find("example.MeshSummary");
  ASSERT_NE(node, nullptr);
  // A tetrahedron with outward faces, far from the origin: volume 1/6 m^3, closed.
  auto mesh = std::make_shared<Mesh>(std::array<double, 3>{10, 20, 30},
                                     std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1},
                                     std::vector<std::uint32_t>{0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3});
  FakeContext ctx;
  ctx.inputs["mesh"] = mesh;
  ctx.frame_number = 3;
  node->factory(ctx.params_)->compute(ctx);
  const ValuePtr summary = ctx.outputs.at("summary");
  EXPECT_EQ(summary->type_name(), "mesh_summary");
  EXPECT_NEAR(ctx.metrics.at("volume_m3"), 1.0 / 6.0, 1e-12);

  FakeContext write;
  write.params_.set("path", (dir.path() / "tet.{frame:04d}.meshinfo").string());
  write.params_.set("format", std::string("auto"));
  write.inputs["value"] = summary;
  write.frame_number = 3;
  Registry::instance().find("Writer")->factory(write.params_)->compute(write);
  EXPECT_EQ(read_text(dir / "tet.0003.meshinfo"), "vertices 4\ntriangles 4\nvolume_m3 0.166667\nopen_edges 0\n");

  // As any value, to HDF5 and back through the type registry.
  write.params_.set("path", (dir.path() / "tet.{frame:04d}.h5").string());
  Registry::instance().find("Writer")->factory(write.params_)->compute(write);
  const h5::File file = h5::File::open(dir / "tet.0003.h5");
  const ValuePtr back = load_value("mesh_summary", file);
  EXPECT_EQ(back->summary(), summary->summary());
}

TEST_F(PluginExample, WithoutThePluginTheTypeIsUnknown) {
  write_text(dir / "wave.yaml", kGraph);
  ProcessResult r = run_spillway({"validate", "wave.yaml"}, dir.path(), /*with_plugin=*/false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown node type 'example.Wave'"), std::string::npos) << r.err;
}

}  // namespace
