// Library indexes (core/src/library_index.hpp): a lazy family opened once leaves an index beside it, and
// later starts check a graph against it without opening the family; the family is opened only when a
// run needs one of its nodes, types or formats. What the dynamic loader opened is read from its own
// report (LD_DEBUG=libs), on the real program: a copy of it with copies of its lazy families, so that the
// tests may touch those libraries and their indexes without disturbing the build's.
#include <gtest/gtest.h>

#include <bit>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "spillway/hash.hpp"
#include "test_graphs.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway::testing;

namespace {

const char* const kLazy[] = {"libspillway_surface.so", "libspillway_preview.so", "libspillway_movie.so"};

/// A settling block replayed frame by frame: its particles written as PLY (the target the tests ask
/// for), and beside them a MarchingCubes surface and a Preview picture that such a run does not need.
std::string graph(const std::string& surface_params = "") {
  return settling_block_graph({.frames = "0:0", .surface_params = surface_params}) + R"(
  particles:
    type: Writer
    inputs: {value: frame.particles}
    params: {path: "out/frame.{frame:04d}.ply"}
  meshes:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/surface.{frame:04d}.ply"}
  look:
    type: Preview
    inputs: {mesh: surface.mesh, particles: frame.particles}
    params: {width: 40, height: 24}
  picture:
    type: Writer
    inputs: {value: look.image}
    params: {path: "out/look.{frame:04d}.png"}
outputs: [particles, meshes, picture]
)";
}

/// "g.yaml:LINE:COL" of the first occurrence of `word` in `text`.
std::string location_of(const std::string& text, const std::string& word) {
  const std::size_t at = text.find(word);
  const std::size_t line_start = text.rfind('\n', at) + 1;
  const auto line = 1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n');
  return "g.yaml:" + std::to_string(line) + ":" + std::to_string(at - line_start + 1);
}

struct Traced {
  ProcessResult result;
  /// Whether the dynamic loader ran the initialisers of a library whose name contains `library`.
  bool loaded(const std::string& library) const {
    std::istringstream lines(result.err);
    for (std::string line; std::getline(lines, line);)
      if (line.find("calling init: ") != std::string::npos && line.find(library) != std::string::npos) return true;
    return false;
  }
};

class LibraryIndex : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path built = fs::path(spillway_bin()).parent_path().parent_path();
    fs::create_directories(prog_ / "bin");
    fs::create_directories(prog_ / "lib");
    fs::copy_file(built / "bin" / "spillway", prog_ / "bin" / "spillway");
    // Every library of the build (the program finds them beside it, $ORIGIN/../lib), not their indexes.
    for (const auto& entry : fs::directory_iterator(built / "lib"))
      if (entry.path().extension() == ".so") fs::copy_file(entry.path(), prog_ / "lib" / entry.path().filename());
    if (const char* bin = std::getenv("SPILLWAY_BIN")) saved_bin_ = bin;
    setenv("SPILLWAY_BIN", (prog_ / "bin" / "spillway").c_str(), 1);
    setenv("XDG_CACHE_HOME", (prog_ / "user-cache").c_str(), 1);  // nothing lands in the real user's cache
  }
  void TearDown() override {
    if (saved_bin_.empty()) unsetenv("SPILLWAY_BIN");
    else setenv("SPILLWAY_BIN", saved_bin_.c_str(), 1);
    unsetenv("XDG_CACHE_HOME");
  }

  Traced traced(const std::vector<std::string>& args) {
    setenv("LD_DEBUG", "libs", 1);
    Traced t{run_spillway(args, dir_.path(), /*with_plugin=*/false)};
    unsetenv("LD_DEBUG");
    return t;
  }
  fs::path lib(const std::string& name) const { return prog_ / "lib" / name; }
  fs::path index_of(const std::string& name) const { return prog_ / "lib" / (name + ".index"); }
  /// `validate` opens every family, which writes the indexes the copy does not have yet.
  void prime() {
    write_text(dir_ / "g.yaml", graph());
    const ProcessResult r = run_spillway({"validate", "g.yaml"}, dir_.path(), false);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    ASSERT_TRUE(fs::exists(index_of("libspillway_surface.so")));
    ASSERT_TRUE(fs::exists(index_of("libspillway_preview.so")));
  }
  /// A run of the particles alone: right (exit 0, the file written), and whether it opened the surface family.
  bool particles_run_opens_surface() {
    fs::remove_all(dir_ / "out");
    const Traced t = traced({"run", "g.yaml", "--target", "particles", "--quiet"});
    EXPECT_EQ(t.result.exit_code, 0) << t.result.err.substr(0, 3000);
    EXPECT_TRUE(fs::exists(dir_ / "out" / "frame.0000.ply"));
    return t.loaded("libspillway_surface.so");
  }

  TempDir prog_;
  TempDir dir_;
  std::string saved_bin_;
};

TEST_F(LibraryIndex, ARunThatNeedsNoSurfaceOpensNeitherLazyFamily) {
  write_text(dir_ / "g.yaml", graph());
  // The first run has no index to go by: checking the graph opens the families, which leaves their indexes.
  EXPECT_TRUE(particles_run_opens_surface());
  EXPECT_TRUE(fs::exists(index_of("libspillway_surface.so")));

  const Traced again = traced({"run", "g.yaml", "--target", "particles", "--quiet"});
  ASSERT_EQ(again.result.exit_code, 0) << again.result.err.substr(0, 3000);
  ASSERT_TRUE(again.loaded("libspillway_core.so")) << "LD_DEBUG printed nothing the test can read";
  EXPECT_FALSE(again.loaded("libspillway_surface.so"));
  EXPECT_FALSE(again.loaded("libspillway_preview.so"));
  EXPECT_FALSE(again.loaded("libopenvdb"));

  const Traced plan = traced({"plan", "g.yaml", "--target", "particles"});
  ASSERT_EQ(plan.result.exit_code, 0) << plan.result.err.substr(0, 3000);
  EXPECT_FALSE(plan.loaded("libspillway_surface.so"));
  EXPECT_NE(plan.result.out.find("MarchingCubes"), std::string::npos) << plan.result.out;

  // A run that needs the surface and the picture opens both, and writes them.
  const Traced all = traced({"run", "g.yaml", "--quiet"});
  ASSERT_EQ(all.result.exit_code, 0) << all.result.err.substr(0, 3000);
  EXPECT_TRUE(all.loaded("libspillway_surface.so"));
  EXPECT_TRUE(all.loaded("libspillway_preview.so"));
  EXPECT_TRUE(fs::exists(dir_ / "out" / "surface.0000.ply"));
  EXPECT_EQ(read_text(dir_ / "out" / "look.0000.png").substr(1, 3), "PNG");
}

TEST_F(LibraryIndex, AStaleOrDamagedIndexIsIgnored) {
  prime();
  EXPECT_FALSE(particles_run_opens_surface());
  const std::string good = read_text(index_of("libspillway_surface.so"));

  // An index that matches its library is what the graph is checked against: one whose voxel_size may be
  // at most 0.001 (checksum and all) refuses the graph's 0.01...
  nlohmann::json doctored = nlohmann::json::parse(good);
  for (auto& node : doctored["contents"]["nodes"])
    for (auto& param : node["params"])
      if (param["name"] == "voxel_size") {
        char bits[17];
        std::snprintf(bits, sizeof bits, "%016llx", static_cast<unsigned long long>(std::bit_cast<std::uint64_t>(0.001)));
        param["max"] = bits;
      }
  const std::string body = doctored["contents"].dump();
  doctored["checksum"] = spillway::checksum64(std::as_bytes(std::span<const char>(body.data(), body.size())));
  write_text(index_of("libspillway_surface.so"), doctored.dump());
  write_text(dir_ / "g.yaml", graph("{voxel_size: 0.01}"));
  const ProcessResult refused = run_spillway({"run", "g.yaml", "--target", "particles"}, dir_.path(), false);
  EXPECT_EQ(refused.exit_code, 2) << refused.err;
  EXPECT_NE(refused.err.find("must be <= 0.001"), std::string::npos) << refused.err;

  // ...until the library changes (rebuilt, touched): the index no longer matches, the library is opened
  // and its own spec accepts the value. The index is written again, so the next run need not open it.
  fs::last_write_time(lib("libspillway_surface.so"), fs::last_write_time(lib("libspillway_surface.so")) + std::chrono::seconds(2));
  EXPECT_TRUE(particles_run_opens_surface());
  EXPECT_FALSE(particles_run_opens_surface());

  // Damaged (edited without its checksum, cut short) or another library's: ignored, the library opened.
  std::string edited = read_text(index_of("libspillway_surface.so"));
  edited.replace(edited.find("\"surface\""), 9, "\"surfacx\"");
  write_text(index_of("libspillway_surface.so"), edited);
  EXPECT_TRUE(particles_run_opens_surface());
  const std::string rewritten = read_text(index_of("libspillway_surface.so"));
  write_text(index_of("libspillway_surface.so"), rewritten.substr(0, rewritten.size() / 2));
  EXPECT_TRUE(particles_run_opens_surface());
  fs::copy_file(index_of("libspillway_preview.so"), index_of("libspillway_surface.so"), fs::copy_options::overwrite_existing);
  EXPECT_TRUE(particles_run_opens_surface());
  EXPECT_FALSE(particles_run_opens_surface());
}

// Where the library's folder cannot be written (an installation), the index lives in the user's cache,
// named after the library and the XXH3-64 of its path (docs/formats.md, "Library indexes").
TEST_F(LibraryIndex, AnIndexInTheUserCacheIsReadToo) {
  prime();
  const std::string where = fs::weakly_canonical(lib("libspillway_surface.so")).string();
  const fs::path cached = prog_ / "user-cache" / "spillway" / "library-index" /
                          ("libspillway_surface.so-" +
                           spillway::checksum64(std::as_bytes(std::span<const char>(where.data(), where.size()))) + ".index");
  fs::create_directories(cached.parent_path());
  fs::rename(index_of("libspillway_surface.so"), cached);
  EXPECT_FALSE(particles_run_opens_surface());
  EXPECT_FALSE(fs::exists(index_of("libspillway_surface.so")));
}

TEST_F(LibraryIndex, AMistakeInAnUnneededNodesParametersStillStopsTheRun) {
  prime();
  // A misspelt parameter: located, with the spelling it meant, and nothing run or written.
  const std::string typo = graph("{kernel_radiu: 0.05}");
  write_text(dir_ / "g.yaml", typo);
  const Traced t = traced({"run", "g.yaml", "--target", "particles"});
  EXPECT_EQ(t.result.exit_code, 2);
  EXPECT_NE(t.result.err.find(location_of(typo, "kernel_radiu") + ": error: unknown parameter 'kernel_radiu'"),
            std::string::npos)
      << t.result.err.substr(0, 3000);
  EXPECT_NE(t.result.err.find("did you mean 'kernel_radius'"), std::string::npos);
  EXPECT_NE(t.result.err.find("nothing was run"), std::string::npos);
  EXPECT_FALSE(t.loaded("libspillway_surface.so"));
  EXPECT_FALSE(fs::exists(dir_ / "out"));

  // A value out of its range, and one of the wrong type.
  const std::string range = graph("{voxel_size: -1, iso: yes}");
  write_text(dir_ / "g.yaml", range);
  const ProcessResult r = run_spillway({"run", "g.yaml", "--target", "particles"}, dir_.path(), false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(location_of(range, "-1") + ": error: parameter 'voxel_size' of node 'surface' (MarchingCubes)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("value must be >= 1e-04, got -1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(location_of(range, "yes") + ": error: parameter 'iso'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

TEST_F(LibraryIndex, ValidateStillChecksAnUnneededNodeAcrossItsParameters) {
  prime();
  const std::string text = graph("{kernel_radius: 0.01, particle_spacing: 0.02}");
  write_text(dir_ / "g.yaml", text);
  const char* const problem = "kernel_radius is not larger than particle_spacing";
  const Traced validate = traced({"validate", "g.yaml"});
  EXPECT_EQ(validate.result.exit_code, 2);
  EXPECT_NE(validate.result.err.find(location_of(text, "kernel_radius") + ": error: "), std::string::npos)
      << validate.result.err.substr(0, 3000);
  EXPECT_NE(validate.result.err.find(problem), std::string::npos);
  EXPECT_TRUE(validate.loaded("libspillway_surface.so"));

  // The trade-off: a run whose targets do not need the surface leaves the node's own check to them.
  EXPECT_FALSE(particles_run_opens_surface());

  // A run that needs it opens the family and stops at the check, before anything runs.
  fs::remove_all(dir_ / "out");
  const ProcessResult all = run_spillway({"run", "g.yaml"}, dir_.path(), false);
  EXPECT_EQ(all.exit_code, 2);
  EXPECT_NE(all.err.find(location_of(text, "kernel_radius") + ": error: "), std::string::npos) << all.err;
  EXPECT_NE(all.err.find(problem), std::string::npos) << all.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  const ProcessResult plan = run_spillway({"plan", "g.yaml", "--target", "meshes"}, dir_.path(), false);
  EXPECT_EQ(plan.exit_code, 2);
  EXPECT_NE(plan.err.find(problem), std::string::npos) << plan.err;
}

TEST_F(LibraryIndex, PluginsDoNotTakeTheNamesOfAnIndexedFamily) {
  prime();
  // With a plugin the indexed families stay closed: their names are reserved by their indexes.
  setenv("LD_DEBUG", "libs", 1);
  const Traced with_plugin{run_spillway({"run", "g.yaml", "--target", "particles", "--quiet"}, dir_.path(), true)};
  unsetenv("LD_DEBUG");
  EXPECT_EQ(with_plugin.result.exit_code, 0) << with_plugin.result.err.substr(0, 3000);
  EXPECT_FALSE(with_plugin.loaded("libspillway_surface.so"));
  EXPECT_TRUE(with_plugin.loaded("libspillway_testnodes.so"));

  // A plugin's format named png, one claiming .vdb, and a value type named volume are refused, with an
  // index and without one: the formats are the built-in ones, and a surface stored in the cache loads
  // back through the built-in volume type (the plugin's loader would return nothing).
  for (const bool indexed : {true, false}) {
    SCOPED_TRACE(indexed ? "indexed" : "no index");
    const auto forget = [&] {
      if (!indexed)
        for (const char* name : kLazy) fs::remove(index_of(name));  // each command writes them again
    };
    forget();
    const ProcessResult formats = run_spillway({"--plugin", SHADOW_FORMATS_PLUGIN, "formats"}, dir_.path(), false);
    EXPECT_EQ(formats.exit_code, 0) << formats.err;
    EXPECT_NE(formats.out.find("png  (.png)  holds image"), std::string::npos) << formats.out;
    EXPECT_NE(formats.out.find("vdb  (.vdb)  holds volume"), std::string::npos) << formats.out;
    EXPECT_EQ(formats.out.find("SHADOW"), std::string::npos) << formats.out;
    for (int run = 0; run < 2; ++run) {
      fs::remove_all(dir_ / "out");
      forget();
      const ProcessResult r = run_spillway({"--plugin", SHADOW_FORMATS_PLUGIN, "run", "g.yaml", "--quiet"}, dir_.path(), false);
      EXPECT_EQ(r.exit_code, 0) << r.err;
      EXPECT_EQ(read_text(dir_ / "out" / "look.0000.png").substr(1, 3), "PNG");
    }
  }

  // A plugin's node of a built-in name is refused as a duplicate, the family opened or not.
  prime();
  const ProcessResult node = run_spillway({"--plugin", SHADOW_NODE_PLUGIN, "validate", "g.yaml"}, dir_.path(), false);
  EXPECT_EQ(node.exit_code, 2);
  EXPECT_NE(node.err.find("node type 'MarchingCubes' is registered twice: by built-in and by plugin"),
            std::string::npos)
      << node.err;
}

}  // namespace
