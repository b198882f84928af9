// CaptureBox and GroupDB as a user runs them (real YAML, real program, real
// HDF5 files), and the group_db value type's schema checks.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "../nodes/database/group_db.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::database::GroupDB;
using spillway::testing::ProcessResult;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

/// A small channel fed by an inflow, a capture box across it, the database written to out/db.h5.
std::string pipeline(const std::string& capture_params) {
  return "spillway: 1\nnodes:\n"
         "  inflow:\n    type: Emitter\n    params: {kind: inflow, center: [0.04, 0.1, 0.06], width: 0.2, height: 0.1, "
         "speed: 1.0}\n"
         "  channel:\n    type: Boundary\n    params: {shape: open_channel, a: [0, 0, 0], b: [1.0, 0.2, 0.3]}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: inflow.emitters, boundaries: channel.boundaries}\n"
         "    params: {domain_lower: [-0.2, -0.1, -0.1], domain_upper: [1.2, 0.3, 0.6], terminal: halfspace, "
         "terminal_point: [0.9, 0, 0], terminal_normal: [1, 0, 0], duration: 1.2, fps: 30}\n"
         "  capture:\n    type: CaptureBox\n    inputs: {frames: sim.frames}\n    params: {" + capture_params + "}\n"
         "  db:\n    type: GroupDB\n    inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}\n"
         "  write:\n    type: Writer\n    inputs: {value: db.db}\n    params: {path: out/db.h5}\n"
         "outputs: [write]\n";
}
const char* kCapture = "box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], n_min: 30, groups: 5, start_time: 0.4";

std::shared_ptr<const GroupDB> load_db(const fs::path& file) {
  const auto f = spillway::h5::File::open(file);
  return std::dynamic_pointer_cast<const GroupDB>(spillway::load_value("group_db", f));
}

TEST(Database, CaptureBoxFormsGroupsAndGroupDbRecordsTrajectories) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", pipeline(kCapture));
  const ProcessResult r = run_spillway({"run", "g.yaml", "--report", "report.json"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto db = load_db(dir.path() / "out/db.h5");
  ASSERT_TRUE(db);
  ASSERT_EQ(db->groups().size(), 5u);
  EXPECT_EQ(db->fps(), 30.0);
  EXPECT_EQ(db->source().size(), 32u);  // the 128-bit content hash of the frames
  std::set<std::uint64_t> seen;
  std::int64_t previous_capture = -1;
  for (const auto& g : db->groups()) {
    EXPECT_GT(g.size(), 30u);  // more than n_min
    EXPECT_GT(g.capture_frame, previous_capture);  // one group per frame at most, in order
    previous_capture = g.capture_frame;
    EXPECT_GE(g.capture_frame, 12);  // start_time 0.4 s at 30 fps
    const std::size_t row = g.capture_row();
    for (std::size_t k = 0; k < g.size(); ++k) {
      EXPECT_TRUE(seen.insert(g.ids[k]).second) << "particle " << g.ids[k] << " is in two groups";
      ASSERT_TRUE(g.is_alive(row, k));
      // At capture, inside the box (positions are offsets from the database origin).
      const float* x = g.position(row, k);
      for (int a = 0; a < 3; ++a) {
        const double absolute = db->origin()[a] + x[a];
        EXPECT_GE(absolute, db->box_lower()[a] - 1e-5);
        EXPECT_LE(absolute, db->box_upper()[a] + 1e-5);
      }
      // The trajectory starts at emission, before the capture (the inlet is upstream of the box).
      EXPECT_LT(db->origin()[0] + g.position(0, k)[0], db->box_lower()[0]);
    }
  }
}

TEST(Database, ADatabaseWrittenOnceIsLoadedByAnotherGraph) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", pipeline(kCapture));
  ASSERT_EQ(run_spillway({"run", "g.yaml"}, dir.path(), false).exit_code, 0);
  write_text(dir.path() / "load.yaml",
             "spillway: 1\nnodes:\n  db:\n    type: GroupDB\n    params: {file: out/db.h5}\n"
             "  write:\n    type: Writer\n    inputs: {value: db.db}\n    params: {path: out/again.h5}\noutputs: [write]\n");
  const ProcessResult r = run_spillway({"run", "load.yaml"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  spillway::Hasher a, b;
  load_db(dir.path() / "out/db.h5")->hash(a);
  load_db(dir.path() / "out/again.h5")->hash(b);
  EXPECT_EQ(a.hex(), b.hex());
}

TEST(Database, TooFewGroupsIsAClearError) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", pipeline("box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], n_min: 30, "
                                             "groups: 500, start_time: 0.4"));
  const ProcessResult r = run_spillway({"run", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("of 500 groups formed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("lower n_min, simulate longer"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "out/db.h5"));
}

TEST(Database, NMinLargerThanTheBoxCanHoldIsAClearError) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", pipeline("box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], n_min: 100000, "
                                             "groups: 2"));
  const ProcessResult r = run_spillway({"run", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("only 0 of 2 groups formed"), std::string::npos) << r.err;
}

TEST(Database, FilesThatAreNotDatabasesAreClearErrors) {
  TempDir dir;
  const auto load_graph = [&](const std::string& file) {
    write_text(dir.path() / "load.yaml", "spillway: 1\nnodes:\n  db:\n    type: GroupDB\n    params: {file: " + file +
                                             "}\noutputs: [db]\n");
    return run_spillway({"run", "load.yaml", "--cache", "off"}, dir.path(), false);
  };
  // Another value type.
  {
    auto f = spillway::h5::File::create(dir.path() / "table.h5");
    f.set_attr("type", std::string("table"));
    f.close();
  }
  ProcessResult r = load_graph("table.h5");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is not a group database"), std::string::npos) << r.err;
  // Another schema version.
  {
    auto f = spillway::h5::File::create(dir.path() / "v99.h5");
    f.set_attr("type", std::string("group_db"));
    f.set_attr("schema_version", std::int64_t{99});
    f.close();
  }
  r = load_graph("v99.h5");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("has schema version 99, this build reads version 1"), std::string::npos) << r.err;
  // Truncated: a real database cut in half.
  write_text(dir.path() / "g.yaml", pipeline(kCapture));
  ASSERT_EQ(run_spillway({"run", "g.yaml"}, dir.path(), false).exit_code, 0);
  const std::string whole = spillway::testing::read_text(dir.path() / "out/db.h5");
  write_text(dir.path() / "half.h5", whole.substr(0, whole.size() / 2));
  r = load_graph("half.h5");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot load the group database"), std::string::npos) << r.err;
}

TEST(Database, FileAndInputsTogetherFailAtLoadTime) {
  TempDir dir;
  std::string graph = pipeline(kCapture);
  graph.replace(graph.find("    inputs: {frames: sim.frames, captures"), 0, "    params: {file: g.yaml}\n");
  write_text(dir.path() / "g.yaml", graph);
  const ProcessResult r = run_spillway({"validate", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give either 'file' or the inputs frames, captures and box, not both"), std::string::npos) << r.err;
}

TEST(Database, OnlyASurfaceParameterChangedRecomputesOnlyTheSurfaces) {
  // The whole chain of the example graphs, small: simulation -> capture -> database ->
  // similarity -> sequence -> endless frames -> surfaces. A rerun with one MarchingCubes
  // parameter changed recomputes the surfaces and their Writer, nothing else.
  TempDir dir;
  std::string graph = pipeline(kCapture);
  graph.replace(graph.find("nodes:\n"), 0, "frames: 0:2\n");
  graph.replace(graph.find("outputs:"), std::string::npos,
                "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
                "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
                "  endless:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
                "  write_endless:\n    type: Writer\n    inputs: {value: endless.particles}\n"
                "    params: {path: \"out/endless.{frame:04d}.ply\"}\n"
                "  surface:\n    type: MarchingCubes\n    inputs: {particles: endless.particles}\n"
                "  write_surface:\n    type: Writer\n    inputs: {value: surface.mesh}\n"
                "    params: {path: \"out/surface.{frame:04d}.ply\"}\n"
                "outputs: [write, write_endless, write_surface]\n");
  write_text(dir.path() / "g.yaml", graph);
  auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {"run", "g.yaml", "--quiet", "--report", "r.json"};
    args.insert(args.end(), extra.begin(), extra.end());
    const ProcessResult r = run_spillway(args, dir.path(), false);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(spillway::testing::read_text(dir.path() / "r.json"));
  };
  const auto first = run({});
  const std::string endless_before = spillway::testing::read_text(dir.path() / "out/endless.0001.ply");
  const std::string surface_before = spillway::testing::read_text(dir.path() / "out/surface.0001.ply");
  const auto second = run({"--set", "surface.voxel_size=0.015"});
  std::set<std::string> ran;
  for (const auto& n : second.at("nodes"))
    if (n.at("ran").get<int>() > 0) ran.insert(n.at("name").get<std::string>());
  EXPECT_EQ(ran, (std::set<std::string>{"surface", "write_surface"}));
  for (const auto& n : second.at("nodes")) {
    if (n.at("name") == "surface" || n.at("name") == "write_surface") {
      EXPECT_EQ(n.at("ran").get<int>(), 3);
    }
  }
  for (const auto& n : first.at("nodes")) EXPECT_GT(n.at("ran").get<int>(), 0) << n.at("name");
  EXPECT_EQ(spillway::testing::read_text(dir.path() / "out/endless.0001.ply"), endless_before);
  EXPECT_NE(spillway::testing::read_text(dir.path() / "out/surface.0001.ply"), surface_before);
}

}  // namespace
