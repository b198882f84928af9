// Which way is up, checked in a real viewer: Blender (Debian's, run headless) imports the Writer's OBJ
// and PLY files with its default axis settings (tools/viewers/blender_axes.py), and the water must
// stand upright, its depth along Blender's Z. Skipped only where Blender is not installed.
#include <gtest/gtest.h>

#include <array>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "test_graphs.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::source_dir;
using spillway::testing::TempDir;
using spillway::testing::write_text;

namespace {

// Frame 0 of a block of water 0.4 m along x, 0.2 m along y and 0.1 m deep, resting on z = 0, as a
// surface (OBJ and PLY, Z-up and Y-up) and as particles (PLY).
const std::string kGraph =
    spillway::testing::settling_block_graph(
        {.frames = "0", .tank = false, .domain_top = "0.3", .duration = "0.05", .surface_params = ""}) + R"(
  obj_y: {type: Writer, inputs: {value: surface.mesh}, params: {path: "out/obj_y.{frame:04d}.obj", up_axis: y}}
  obj_z: {type: Writer, inputs: {value: surface.mesh}, params: {path: "out/obj_z.{frame:04d}.obj"}}
  ply_z: {type: Writer, inputs: {value: surface.mesh}, params: {path: "out/ply_z.{frame:04d}.ply"}}
  ply_y: {type: Writer, inputs: {value: surface.mesh}, params: {path: "out/ply_y.{frame:04d}.ply", up_axis: y}}
  points_z: {type: Writer, inputs: {value: frame.particles}, params: {path: "out/points_z.{frame:04d}.ply"}}
outputs: [obj_y, obj_z, ply_z, ply_y, points_z]
)";

std::string find_on_path(const std::string& program) {
  std::istringstream path(spillway::testing::env_or("PATH"));
  for (std::string dir; std::getline(path, dir, ':');)
    if (fs::exists(fs::path(dir) / program)) return (fs::path(dir) / program).string();
  return {};
}

struct Box {
  std::array<double, 3> min, max;
};

/// The water stands upright in Blender: 0.1 m deep along +Z from the floor at 0, 0.2 m along +Y, 0.4 m
/// along +X (the surface lies within a voxel or two of the block; particles' centres half a spacing in).
void expect_upright(const Box& b, const std::string& what) {
  constexpr double tolerance = 0.025;
  const std::array<double, 3> lower{0, 0, 0}, upper{0.4, 0.2, 0.1};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(b.min[i], lower[i], tolerance) << what << ", axis " << static_cast<char>('X' + i);
    EXPECT_NEAR(b.max[i], upper[i], tolerance) << what << ", axis " << static_cast<char>('X' + i);
  }
}

/// Laid on its side: the block's 0.2-m width along Blender's Z, its depth along Y.
void expect_on_its_side(const Box& b, const std::string& what) {
  EXPECT_NEAR(b.max[2] - b.min[2], 0.2, 0.025) << what;
  EXPECT_NEAR(b.max[1] - b.min[1], 0.1, 0.025) << what;
}

TEST(ViewersAxes, BlenderImportsTheRiverUprightFromPlyAsWrittenAndFromObjWrittenYUp) {
  const std::string blender = find_on_path("blender");
  if (blender.empty()) GTEST_SKIP() << "Blender is not installed (apt-get install --no-install-recommends blender)";
  TempDir dir;
  write_text(dir / "axes.yaml", kGraph);
  const auto r = run_spillway({"run", "axes.yaml", "--quiet"}, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;

  const fs::path script = source_dir() / "tools/viewers/blender_axes.py";
  const fs::path log = dir / "blender.log";
  std::string command = "'" + blender + "' -b --factory-startup --python '" + script.string() + "' --";
  for (const char* name : {"obj_y", "obj_z", "points_z", "ply_z", "ply_y"})
    command += " '" + (dir / "out" / (std::string(name) + ".0000")).string() + (name[0] == 'o' ? ".obj'" : ".ply'");
  ASSERT_EQ(std::system((command + " > '" + log.string() + "' 2>&1").c_str()), 0) << read_text(log);

  std::map<std::string, Box> boxes;  // "obj_y wm.obj_import" -> its box
  std::istringstream lines(read_text(log));
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("BLENDER_AXES ", 0) != 0) continue;
    const auto j = nlohmann::json::parse(line.substr(13));
    const std::string stem = fs::path(j["file"].get<std::string>()).stem().stem().string();
    boxes[stem + " " + j["importer"].get<std::string>()] =
        Box{j["min"].get<std::array<double, 3>>(), j["max"].get<std::array<double, 3>>()};
  }
  ASSERT_EQ(boxes.size(), 7u) << read_text(log);
  // Both OBJ importers (File > Import's, and the legacy add-on) assume Y-up: write OBJ with up_axis: y.
  expect_upright(boxes.at("obj_y wm.obj_import"), "OBJ written Y-up, wm.obj_import");
  expect_upright(boxes.at("obj_y import_scene.obj"), "OBJ written Y-up, import_scene.obj");
  expect_on_its_side(boxes.at("obj_z wm.obj_import"), "OBJ written Z-up, wm.obj_import");
  expect_on_its_side(boxes.at("obj_z import_scene.obj"), "OBJ written Z-up, import_scene.obj");
  // Blender's PLY importer takes the file as it is: leave PLY Z-up (the default) for Blender.
  expect_upright(boxes.at("ply_z import_mesh.ply"), "mesh PLY written Z-up");
  expect_upright(boxes.at("points_z import_mesh.ply"), "particle PLY written Z-up");
  expect_on_its_side(boxes.at("ply_y import_mesh.ply"), "mesh PLY written Y-up");
}

}  // namespace
