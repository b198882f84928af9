// The node families that bring OpenVDB (surface, preview) are loaded only when a graph needs one of
// their nodes, value types or formats (spillway/lazy_libraries.hpp): a start that needs none of
// them does not load OpenVDB, whose relocations were most of a start's cost. Read from what the
// dynamic loader itself reports (LD_DEBUG=libs), on the real program.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway::testing;

namespace {

/// Runs spillway (no plugin: with one, every family is loaded first) and returns what the loader
/// printed about the libraries it opened, with the run's own exit code and messages.
struct Traced {
  ProcessResult result;
  bool loaded(const std::string& library) const {
    return result.err.find("calling init: ") != std::string::npos &&
           result.err.find(library) != std::string::npos;
  }
};

Traced traced(const std::vector<std::string>& args, const fs::path& dir = ".") {
  setenv("LD_DEBUG", "libs", 1);
  Traced t{run_spillway(args, dir, /*with_plugin=*/false)};
  unsetenv("LD_DEBUG");
  return t;
}

const char* const kParticlesOnly = R"(spillway: 1
nodes:
  water: {type: Emitter, params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}}
  tank: {type: Boundary, params: {shape: box_container, a: [0, 0, 0], b: [0.1, 0.1, 0.2]}}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters, boundaries: tank.boundaries}
    params: {particle_radius: 0.01, duration: 0.1, fps: 10, domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.2, 0.2, 0.3]}
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/f.{frame:04d}.FORMAT"}
outputs: [write]
)";

std::string particles_graph(const std::string& format) {
  std::string text = kParticlesOnly;
  text.replace(text.find("FORMAT"), 6, format);
  return text;
}

}  // namespace

TEST(LazyFamilies, AStartThatNeedsNoSurfaceLoadsNoOpenVdb) {
  const Traced version = traced({"--version"});
  ASSERT_EQ(version.result.exit_code, 0) << version.result.err.substr(0, 2000);
  ASSERT_TRUE(version.loaded("libspillway_core.so")) << "LD_DEBUG printed nothing the test can read";
  EXPECT_FALSE(version.loaded("libopenvdb"));
  EXPECT_FALSE(version.loaded("libspillway_surface.so"));
  EXPECT_FALSE(version.loaded("libspillway_preview.so"));

  TempDir dir;
  write_text(dir.path() / "g.yaml", particles_graph("ply"));
  const Traced validate = traced({"validate", "g.yaml"}, dir.path());
  EXPECT_EQ(validate.result.exit_code, 0) << validate.result.err.substr(0, 2000);
  EXPECT_FALSE(validate.loaded("libopenvdb"));
}

TEST(LazyFamilies, ANodeTypeFormatOrListingOfALazyFamilyLoadsIt) {
  // A node of the surface family: the river.
  const Traced river = traced({"validate", (source_dir() / "graphs" / "river.yaml").string()});
  EXPECT_EQ(river.result.exit_code, 0) << river.result.err.substr(0, 2000);
  EXPECT_TRUE(river.loaded("libspillway_surface.so"));
  EXPECT_TRUE(river.loaded("libspillway_preview.so"));

  // A format of the surface family, found by its extension: a .vdb path is checked against what the
  // format holds (particles are no volume), which needs the format loaded.
  TempDir dir;
  write_text(dir.path() / "g.yaml", particles_graph("vdb"));
  const ProcessResult vdb = run_spillway({"validate", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(vdb.exit_code, 2) << vdb.err;
  EXPECT_NE(vdb.err.find("volume"), std::string::npos) << vdb.err;
  EXPECT_NE(vdb.err.find("g.yaml:"), std::string::npos) << vdb.err;

  // A misspelt type of a lazy family is still suggested.
  write_text(dir.path() / "typo.yaml", R"(spillway: 1
nodes:
  mesh: {type: MarchingCube}
outputs: [mesh]
)");
  const ProcessResult typo = run_spillway({"validate", "typo.yaml"}, dir.path(), false);
  EXPECT_EQ(typo.exit_code, 2);
  EXPECT_NE(typo.err.find("MarchingCubes"), std::string::npos) << typo.err;

  // Listings name every family's nodes and formats.
  const ProcessResult nodes = run_spillway({"nodes"}, ".", false);
  EXPECT_EQ(nodes.exit_code, 0);
  for (const char* type : {"MarchingCubes", "Preview", "Movie", "Writer", "SPHSolver"})
    EXPECT_NE(nodes.out.find(type), std::string::npos) << type;
  const ProcessResult formats = run_spillway({"formats"}, ".", false);
  EXPECT_NE(formats.out.find("vdb"), std::string::npos);
  EXPECT_NE(formats.out.find("png"), std::string::npos);
}
