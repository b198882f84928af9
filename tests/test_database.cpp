// CaptureBox and GroupDB as a user runs them (real YAML, real program, real
// HDF5 files), and the group_db value type's schema checks.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "spillway/database/group_db.hpp"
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
  std::set<std::uint64_t> seen_core;
  std::int64_t previous_capture = -1;
  const double margin = db->overlap().margin_frames;
  EXPECT_GT(margin, 0.0);
  for (const auto& g : db->groups()) {
    ASSERT_TRUE(g.has_entry());
    ASSERT_TRUE(g.has_velocity());
    EXPECT_GT(g.capture_frame, previous_capture);  // one group per frame at most, in order
    // Groups tile the entry times: each one's interval starts where the previous one's ended.
    if (previous_capture >= 0) {
      EXPECT_DOUBLE_EQ(g.duration, static_cast<double>(g.capture_frame - previous_capture));
    }
    previous_capture = g.capture_frame;
    EXPECT_GE(g.capture_frame, 12);  // start_time 0.4 s at 30 fps
    std::size_t core = 0;
    const std::size_t row = g.capture_row();
    for (std::size_t k = 0; k < g.size(); ++k) {
      EXPECT_LE(std::abs(g.entry[k]), margin + 1e-6);
      // The trajectory starts at emission, before the capture (the inlet is upstream of the box).
      EXPECT_LT(db->origin()[0] + g.position(0, k)[0], db->box_lower()[0]);
      if (!g.is_core(k)) continue;
      ++core;
      // The group's own water entered the box within its interval, and only one group holds it as its own.
      EXPECT_GT(g.entry[k], -0.5 * g.duration - 1e-6);
      EXPECT_LE(g.entry[k], 0.5 * g.duration + 1e-6);
      EXPECT_TRUE(seen_core.insert(g.ids[k]).second) << "particle " << g.ids[k] << " is the core of two groups";
      // At capture it has entered the box (the flow runs along +x): it is past the box's upstream face.
      ASSERT_TRUE(g.is_alive(row, k));
      EXPECT_GE(db->origin()[0] + g.position(row, k)[0], db->box_lower()[0] - 1e-5);
    }
    EXPECT_GT(core, 30u);  // more than n_min entered in the interval
    EXPECT_GT(g.size(), core);  // and the overlap margin holds the neighbouring water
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

// The database file describes itself as the particle files do: every dataset's unit and unitSI, and
// that the trajectories are offsets from `origin` (issue 14), read back through HDF5's own attributes.
TEST(Database, TheDatabaseFileCarriesItsUnits) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", pipeline(kCapture));
  ASSERT_EQ(run_spillway({"run", "g.yaml"}, dir.path(), false).exit_code, 0);
  const auto file = spillway::h5::File::open(dir.path() / "out/db.h5");
  EXPECT_EQ(file.dataset_attr_string("origin", "unit"), "m");
  EXPECT_EQ(file.dataset_attr_string("box_lower", "unit"), "m");
  const auto group = file.open_group("group_000000");
  EXPECT_EQ(group.dataset_attr_string("trajectory", "unit"), "m");
  EXPECT_EQ(group.dataset_attr_string("trajectory", "offset_from"), "origin");
  EXPECT_EQ(group.dataset_attr_string("velocity", "unit"), "m/s");
  EXPECT_EQ(group.dataset_attr_string("velocity_at_capture", "unit"), "m/s");
  EXPECT_EQ(group.dataset_attr_string("entry", "unit"), "frames");
  EXPECT_FALSE(group.has_dataset_attr("entry", "unitSI"));
  EXPECT_TRUE(group.has_dataset_attr("trajectory", "unitSI"));
  for (const char* d : {"ids", "alive", "core"}) EXPECT_EQ(group.dataset_attr_string(d, "unit"), "1") << d;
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
  EXPECT_NE(r.err.find("has schema version 99, this build reads versions 1 to 3"), std::string::npos) << r.err;
  // Truncated: a real database cut in half.
  write_text(dir.path() / "g.yaml", pipeline(kCapture));
  ASSERT_EQ(run_spillway({"run", "g.yaml"}, dir.path(), false).exit_code, 0);
  const std::string whole = spillway::testing::read_text(dir.path() / "out/db.h5");
  write_text(dir.path() / "half.h5", whole.substr(0, whole.size() / 2));
  r = load_graph("half.h5");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot load the group database"), std::string::npos) << r.err;
  // A count of groups the file does not hold is refused before anything is allocated for them.
  {
    auto f = spillway::h5::File::create(dir.path() / "huge.h5");
    f.set_attr("type", std::string("group_db"));
    f.set_attr("schema_version", std::int64_t{2});
    f.set_attr("groups", std::int64_t{10000000});
    f.close();
  }
  r = load_graph("huge.h5");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("says it holds 10000000 groups"), std::string::npos) << r.err;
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

/// The small channel, simulated long enough to be steady, through to SequenceQuality (out/quality.csv).
std::string seam_pipeline(const std::string& capture_params, const std::string& quality_params = "range: [0.1, 0.85]") {
  std::string g = pipeline(capture_params + ", n_min: 100, groups: 12");
  g.replace(g.find("duration: 1.2"), 13, "duration: 3.5");
  g.replace(g.find("  write:\n"), std::string::npos,
            "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
            "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n    params: {seed: 3}\n"
            "  quality:\n    type: SequenceQuality\n    inputs: {db: db.db, sequence: sequence.sequence, frames: sim.frames}\n"
            "    params: {frames: 300, " + quality_params + ", flux_point: [0.7, 0.1, 0.05]}\n"
            "  write:\n    type: Writer\n    inputs: {value: quality.quality}\n    params: {path: out/quality.csv}\n"
            "outputs: [write]\n");
  return g;
}

std::map<std::string, std::pair<double, double>> read_quality(const fs::path& file) {
  std::map<std::string, std::pair<double, double>> out;
  std::istringstream in(spillway::testing::read_text(file));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    const auto a = line.find(','), b = line.find(',', a + 1);
    out[line.substr(0, a)] = {std::stod(line.substr(a + 1, b - a - 1)), std::stod(line.substr(b + 1))};
  }
  return out;
}

// Seams measured where they live, in space along the flow, against the source's own spread: the aims of
// docs/validation.md on a small channel captured from steady flow (start_time auto).
TEST(Database, EndlessFramesMatchTheSourceInSpace) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", seam_pipeline("box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3]"));
  const ProcessResult r = run_spillway({"run", "g.yaml"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto q = read_quality(dir.path() / "out/quality.csv");
  ASSERT_EQ(q.count("cell_ratio_p99"), 1u);
  EXPECT_LE(q.at("cell_ratio_p99").first, std::max(1.3, q.at("cell_ratio_p99").second + 0.1));
  EXPECT_GE(q.at("cell_ratio_p01").first, std::min(0.7, q.at("cell_ratio_p01").second - 0.1));
  EXPECT_EQ(q.at("thin_frames").first, 0.0);
  EXPECT_GE(q.at("count_ratio").first, 0.97);
  EXPECT_LE(q.at("count_ratio").first, 1.03);
  EXPECT_LE(q.at("flux_std_ratio").first, 1.5);
  EXPECT_LE(q.at("usage_largest_share").first, 3.0 / 12.0);
  EXPECT_GT(q.at("unweighted_ratio").first, 1.5);  // the overlaps hold more particles, at partial weights
}

// The inflow runs at 1 m/s, 3.3 cm per frame at 30 fps: a box 1 cm deep along the flow holds most of the water
// that passes it in no frame. It enters all the same (its path between two frames crosses the box), so the
// thin box's groups hold as much water per frame of their intervals as a 10-cm box's (without: about a third).
TEST(Database, WaterThatCrossesTheBoxBetweenTwoFramesEntersIt) {
  TempDir dir;
  const auto core_per_frame = [&](const std::string& capture) {
    write_text(dir.path() / "g.yaml", pipeline(capture));
    const ProcessResult r = run_spillway({"run", "g.yaml"}, dir.path(), false);  // the one simulation, then cached
    EXPECT_EQ(r.exit_code, 0) << r.err;
    const auto db = load_db(dir.path() / "out/db.h5");
    double core = 0.0, frames = 0.0;
    for (const auto& g : db->groups()) {
      for (std::size_t k = 0; k < g.size(); ++k) core += g.is_core(k) ? 1.0 : 0.0;
      frames += g.duration;
    }
    return core / frames;
  };
  const double thick = core_per_frame(kCapture);
  const double thin = core_per_frame("box_lower: [0.4, 0.0, 0.0], box_upper: [0.41, 0.2, 0.3], n_min: 30, groups: 5, "
                                     "start_time: 0.4");
  std::printf("[thin box] core particles per frame: 10-cm box %.1f, 1-cm box %.1f\n", thick, thin);
  EXPECT_GT(thick, 30.0);
  EXPECT_NEAR(thin / thick, 1.0, 0.05);
}

// A capture that starts while the channel is still filling is called out with the figures and the advice.
TEST(Database, AnUnsteadyCaptureIsWarnedWithTheFigures) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", seam_pipeline("box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], start_time: 0.5"));
  const ProcessResult r = run_spillway({"run", "g.yaml"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the flow through the capture box is not steady over the capture"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the particles in flight change by"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("Use start_time: auto"), std::string::npos) << r.err;
  // A rerun that needs the capture takes it from the cache, and says so again.
  const ProcessResult again = run_spillway({"run", "g.yaml", "--target", "capture"}, dir.path(), false);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("not steady over the capture"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("(recorded when it was computed)"), std::string::npos) << again.err;
}

TEST(Database, AStartTimeThatIsNeitherAutoNorATimeIsAnError) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", pipeline("box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], start_time: soon"));
  const ProcessResult r = run_spillway({"validate", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("must be auto or a time in seconds"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("g.yaml:"), std::string::npos) << r.err;
}

// Sizes a user can set that would make the database or the measures unbounded are refused, saying what to change.
TEST(Database, OverlapsAndBinsThatWouldNotFitAreClearErrors) {
  TempDir dir;
  write_text(dir.path() / "g.yaml", seam_pipeline("box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], overlap_frames: 500"));
  ProcessResult r = run_spillway({"run", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("overlap_frames 500.0 is more than 10 capture intervals"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("use an overlap_frames of at most"), std::string::npos) << r.err;
  const std::string box = "box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3]";
  write_text(dir.path() / "bins.yaml", seam_pipeline(box, "range: [0.1, 0.85], cell: 0.00001"));
  r = run_spillway({"run", "bins.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bins (at most 10000)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("raise 'cell' or narrow 'range'"), std::string::npos) << r.err;
  write_text(dir.path() / "range.yaml", seam_pipeline(box, "range: [0.85, 0.1]"));
  r = run_spillway({"validate", "range.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("range.yaml:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("needs hi > lo"), std::string::npos) << r.err;
}

}  // namespace
