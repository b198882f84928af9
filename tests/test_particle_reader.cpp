// The ParticleReader node, end to end: frames written by another program (tests/write_foreign_frames.py,
// Debian's python3 with numpy, writing SPlisHSPlasH-, Houdini- and big-endian-style PLY) are read by the
// real program from a YAML graph on disk, written to HDF5 by a Writer and checked particle by particle
// against the analytic flow the script wrote; then outside frames -> CaptureBox -> GroupDB, the cache
// key following the files' content, HDF5 frames read back, and every kind of bad input.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "spillway/database/group_db.hpp"
#include "spillway/h5.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace spillway;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

namespace {

// The flow of tests/write_foreign_frames.py (its docstring says what they mean; change both together).
constexpr double kH = 0.02, kFps = 25.0, kZ0 = 0.2;
constexpr std::int64_t kAges = 50, kRow0 = 1000;
constexpr std::array<double, 3> kVel{0.5, -0.05, 0.1};
constexpr std::size_t kPerFrame = (kAges + 1) * 16;

/// Where the stream's particle `id` is at flow frame f.
std::array<double, 3> stream_position(std::uint64_t id, std::int64_t f) {
  const std::int64_t r = static_cast<std::int64_t>(id / 16) - kRow0;
  const double j = static_cast<double>((id % 16) / 4), k = static_cast<double>(id % 4);
  const double age = static_cast<double>(f - r) / kFps;
  return {age * kVel[0], j * kH + age * kVel[1], kZ0 + k * kH + age * kVel[2]};
}

std::set<std::uint64_t> stream_ids(std::int64_t f) {
  std::set<std::uint64_t> ids;
  for (std::int64_t r = f - kAges; r <= f; ++r)
    for (std::uint64_t q = 0; q < 16; ++q) ids.insert(static_cast<std::uint64_t>((r + kRow0) * 16) + q);
  return ids;
}

constexpr const char* kPython = "/usr/bin/python3";

class ParticleReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kPython)) << kPython << " is missing: run tools/setup.sh (it installs python3-numpy)";
  }

  /// Runs tests/write_foreign_frames.py: files FIRST..LAST of STYLE into dir/in.
  void write_frames(const std::string& style, int first, int last) {
    const auto script = spillway::testing::source_dir() / "tests" / "write_foreign_frames.py";
    const std::string cmd = std::string(kPython) + " '" + script.string() + "' '" + (dir_ / "in").string() + "' " +
                            style + " " + std::to_string(first) + " " + std::to_string(last);
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }

  /// A graph reading with `params` (a YAML flow mapping's inside) and writing the frames to out/frames.h5.
  void write_graph(const std::string& params, const std::string& extra_nodes = "",
                   const std::string& outputs = "[write]") {
    write_text(dir_ / "graph.yaml", "spillway: 1\nnodes:\n  reader:\n    type: ParticleReader\n    params: {" + params +
                                        "}\n  write:\n    type: Writer\n    inputs: {value: reader.frames}\n"
                                        "    params: {path: out/frames.h5}\n" +
                                        extra_nodes + "outputs: " + outputs + "\n");
  }

  spillway::testing::ProcessResult run(const std::string& command = "run") {
    std::vector<std::string> args{command, "graph.yaml"};
    if (command == "run") args.insert(args.end(), {"--quiet", "--report", "report.json"});
    return run_spillway(args, dir_.path());
  }

  std::shared_ptr<const ParticleFrames> output(const std::string& file = "out/frames.h5") const {
    const auto in = h5::File::open(dir_ / file);
    return std::dynamic_pointer_cast<const ParticleFrames>(load_value("particle_frames", in));
  }

  /// Every particle of every frame where the stream puts it, with the stream's velocity.
  static void expect_stream(const ParticleFrames& frames, std::size_t count, double tolerance) {
    ASSERT_EQ(frames.size(), count);
    EXPECT_DOUBLE_EQ(frames.fps(), kFps);
    for (std::size_t f = 0; f < frames.size(); ++f) {
      const Particles& p = frames.frame(f);
      SCOPED_TRACE("frame " + std::to_string(f));
      ASSERT_EQ(p.size(), kPerFrame);
      EXPECT_NEAR(p.time(), static_cast<double>(f) / kFps, 1e-12);
      const std::set<std::uint64_t> ids(p.ids().begin(), p.ids().end());
      EXPECT_EQ(ids, stream_ids(static_cast<std::int64_t>(f)));
      double worst = 0.0, worst_v = 0.0;
      for (std::size_t i = 0; i < p.size(); ++i) {
        const auto want = stream_position(p.ids()[i], static_cast<std::int64_t>(f));
        const auto got = p.absolute_position(i);
        const auto v = p.velocity(i);
        for (int a = 0; a < 3; ++a) {
          worst = std::max(worst, std::abs(got[a] - want[a]));
          worst_v = std::max(worst_v, std::abs(static_cast<double>(v[a]) - kVel[a]));
        }
      }
      EXPECT_LT(worst, tolerance) << "positions off the analytic flow (float32 offsets resolve ~6e-8 m here)";
      EXPECT_LT(worst_v, 1e-6) << "velocities off the analytic flow";
    }
  }

  json report() const { return json::parse(read_text(dir_ / "report.json")); }
  static int ran(const json& report, const std::string& node) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == node) return n.at("ran").get<int>();
    throw std::runtime_error("no node " + node + " in the report");
  }

  TempDir dir_;
};

// SPlisHSPlasH's attributes (float x y z, int id, velocity) as binary PLY, Y-up, files numbered from 1 unpadded.
TEST_F(ParticleReaderTest, ReadsSplishSplashStyleBinaryYUpFrames) {
  write_frames("splishsplash", 1, 40);
  write_graph("path: \"in/ParticleData_Fluid_{frame}.ply\", first: 1, last: 40, fps: 25, up_axis: y");
  const auto r = run();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto frames = output();
  ASSERT_TRUE(frames);
  expect_stream(*frames, 40, 1e-6);
  // density is read (the script wrote 1000 everywhere); pressure is ignored.
  ASSERT_TRUE(frames->frame(0).has_density());
  EXPECT_FLOAT_EQ(frames->frame(0).density()[0], 1000.0f);
}

// Houdini-style ASCII: another property order, doubles, uchar colours, centimetres, Y-up, CRLF header lines.
TEST_F(ParticleReaderTest, ReadsHoudiniStyleAsciiInCentimetres) {
  write_frames("houdini", 1, 6);
  write_graph("path: \"in/fluid.####.ply\", first: 1, last: 6, fps: 25, up_axis: y, scale: 0.01");
  const auto r = run();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_stream(*output(), 6, 1e-6);
  EXPECT_FALSE(output()->frame(0).has_density());
}

// Big-endian doubles, ids under particle_id, a face element after the vertices, Z-up: nothing turned.
TEST_F(ParticleReaderTest, ReadsBigEndianWithOtherElementsAndZUp) {
  write_frames("bigendian", 0, 2);
  write_graph("path: \"in/be_{frame:04d}.ply\", last: 2, fps: 25");
  const auto r = run();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_stream(*output(), 3, 1e-6);
}

// The paper's workflow from outside frames: ParticleReader -> CaptureBox -> GroupDB.
TEST_F(ParticleReaderTest, OutsideFramesFeedCaptureBoxAndGroupDB) {
  write_frames("splishsplash", 1, 40);
  write_graph("path: \"in/ParticleData_Fluid_{frame}.ply\", first: 1, last: 40, fps: 25, up_axis: y",
              "  capture:\n    type: CaptureBox\n    inputs: {frames: reader.frames}\n"
              "    params: {box_lower: [0.3, -0.2, 0.0], box_upper: [0.5, 0.2, 0.6], n_min: 30, groups: 5}\n"
              "  db:\n    type: GroupDB\n    inputs: {frames: reader.frames, captures: capture.captures, box: capture.box}\n"
              "  write_db:\n    type: Writer\n    inputs: {value: db.db}\n    params: {path: out/database.h5}\n",
              "[write_db]");
  const auto r = run();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto in = h5::File::open(dir_ / "out/database.h5");
  const auto db = std::dynamic_pointer_cast<const database::GroupDB>(load_value("group_db", in));
  ASSERT_TRUE(db);
  ASSERT_EQ(db->groups().size(), 5u);
  EXPECT_DOUBLE_EQ(db->fps(), kFps);
  for (const auto& g : db->groups()) EXPECT_GT(g.size(), 30u) << "each group holds more than n_min particles";
}

// The example graph as shipped, on the frames its script writes: outside frames all the way to endless frames.
TEST_F(ParticleReaderTest, ImportExampleRunsFromItsScriptsFrames) {
  fs::copy_file(spillway::testing::source_dir() / "graphs" / "import_frames.yaml", dir_ / "import_frames.yaml");
  const auto script = spillway::testing::source_dir() / "tools" / "make_import_example.py";
  const std::string cmd = std::string(kPython) + " '" + script.string() + "' '" +
                          (dir_ / "out/import_frames/source").string() + "' >/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const auto r = run_spillway({"run", "import_frames.yaml", "--quiet", "--frames", "0:4"}, dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int f = 0; f <= 4; ++f)
    EXPECT_TRUE(fs::exists(dir_ / ("out/import_frames/endless.000" + std::to_string(f) + ".ply"))) << f;
  const auto in = h5::File::open(dir_ / "out/import_frames/database.h5");
  const auto db = std::dynamic_pointer_cast<const database::GroupDB>(load_value("group_db", in));
  ASSERT_TRUE(db);
  EXPECT_EQ(db->groups().size(), 8u);
  // The Y-up cache landed upright: water falls along -z after the edge (x > 0), never along y.
  EXPECT_LT(db->box_lower()[2], db->box_upper()[2]);
  const auto imported = run_spillway({"run", "import_frames.yaml", "--quiet", "--target", "write_source"}, dir_.path());
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  const auto frames = std::dynamic_pointer_cast<const ParticleFrames>(
      load_value("particle_frames", h5::File::open(dir_ / "out/import_frames/imported.h5")));
  ASSERT_TRUE(frames);
  const Particles& p = frames->frame(0);
  double lowest = 0.0, widest = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lowest = std::min(lowest, p.absolute_position(i)[2]);
    widest = std::max(widest, std::abs(p.absolute_position(i)[1]));
  }
  EXPECT_LT(lowest, -0.4) << "the sheet falls to z = -0.5";
  EXPECT_LT(widest, 0.2) << "the channel is 0.3 m wide across y";
}

// Editing one frame file changes the cache key: the reader runs again and reads the new content.
TEST_F(ParticleReaderTest, EditedFrameFileRecomputes) {
  write_frames("splishsplash", 1, 5);
  write_graph("path: \"in/ParticleData_Fluid_{frame}.ply\", first: 1, last: 5, fps: 25, up_axis: y");
  ASSERT_EQ(run().exit_code, 0);
  const auto second = run();
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_EQ(ran(report(), "reader"), 0) << "unchanged files: the reader comes from the cache";
  fs::copy_file(dir_ / "in/ParticleData_Fluid_4.ply", dir_ / "in/ParticleData_Fluid_3.ply",
                fs::copy_options::overwrite_existing);
  const auto third = run();
  ASSERT_EQ(third.exit_code, 0) << third.err;
  EXPECT_EQ(ran(report(), "reader"), 1) << "an edited frame must recompute";
  const auto frames = output();
  const Particles& edited = frames->frame(2);
  EXPECT_EQ(std::set<std::uint64_t>(edited.ids().begin(), edited.ids().end()), stream_ids(3));
}

// This project's HDF5: frames a Writer wrote one file per frame, and one file holding the sequence (fps from it).
TEST_F(ParticleReaderTest, ReadsThisProjectsHdf5Frames) {
  write_frames("bigendian", 0, 2);
  write_graph("path: \"in/be_{frame:04d}.ply\", last: 2, fps: 25",
              "  per_frame:\n    type: Writer\n    inputs: {value: reader.frames}\n"
              "    params: {path: \"h5/f.{frame:04d}.h5\"}\n",
              "[write, per_frame]");
  ASSERT_EQ(run().exit_code, 0);
  fs::rename(dir_ / "out/frames.h5", dir_ / "h5/sequence.h5");
  write_graph("path: \"h5/f.{frame:04d}.h5\", last: 2, fps: 25");
  auto r = run();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_stream(*output(), 3, 1e-6);
  write_graph("path: h5/sequence.h5");  // fps: the file's own
  r = run();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_stream(*output(), 3, 1e-6);
}

// Position-only files (no ids): an error saying what to set; ids: order with velocity: difference then works.
TEST_F(ParticleReaderTest, FilesWithoutIdsNeedIdsOrder) {
  write_frames("noids", 0, 4);
  write_graph("path: \"in/noid.{frame:04d}.ply\", last: 4, fps: 25");
  const auto r = run();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("reader"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("parameter 'ids'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("noid.0000.ply"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("x float, y float, z float"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("ids: order"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out/frames.h5"));

  write_graph("path: \"in/noid.{frame:04d}.ply\", last: 4, fps: 25, ids: order, velocity: difference");
  const auto ok = run();
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const auto frames = output();
  ASSERT_EQ(frames->size(), 5u);
  for (std::size_t f = 0; f < 5; ++f) {
    const Particles& p = frames->frame(f);
    ASSERT_EQ(p.size(), 64u);
    for (std::size_t i = 0; i < 64; ++i) {
      ASSERT_EQ(p.ids()[i], i);
      const auto v = p.velocity(i);
      for (int a = 0; a < 3; ++a) EXPECT_NEAR(v[a], kVel[a], 1e-4) << "frame " << f << " particle " << i;
      const std::array<double, 3> grid{static_cast<double>(i / 16), static_cast<double>((i / 4) % 4),
                                       static_cast<double>(i % 4)};
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(p.absolute_position(i)[a], grid[a] * kH + kVel[a] * static_cast<double>(f) / kFps, 1e-6);
    }
  }
}

// A missing frame is found when the graph loads: validate names the first missing file and the parameter's line.
TEST_F(ParticleReaderTest, MissingFrameIsNamedAtLoadTime) {
  write_frames("splishsplash", 1, 10);
  fs::remove(dir_ / "in/ParticleData_Fluid_7.ply");
  fs::remove(dir_ / "in/ParticleData_Fluid_9.ply");
  write_graph("path: \"in/ParticleData_Fluid_{frame}.ply\", first: 1, last: 10, fps: 25");
  const auto r = run("validate");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("graph.yaml:5:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("parameter 'path' of node 'reader' (ParticleReader)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("ParticleData_Fluid_7.ply' not found"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("file 7 of the 10"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("ParticleData_Fluid_9.ply"), std::string::npos) << "only the first missing file: " << r.err;
}

// What the spec's check finds before anything runs.
TEST_F(ParticleReaderTest, RangeAndRateAreCheckedAtLoadTime) {
  write_frames("bigendian", 0, 1);
  write_graph("path: \"in/be_{frame:04d}.ply\", fps: 25");
  auto r = run("validate");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("parameter 'last' of node 'reader'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("set last:"), std::string::npos) << r.err;
  write_graph("path: \"in/be_{frame:04d}.ply\", last: 1");
  r = run("validate");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("parameter 'fps' of node 'reader'"), std::string::npos) << r.err;
  write_graph("path: in/be_0000.ply, last: 1, fps: 25");
  r = run("validate");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no frame pattern"), std::string::npos) << r.err;
}

/// One bad file as frame 0 of a one-frame sequence; the run must fail naming it and what is wrong.
struct BadFile {
  std::string name;
  std::string content;
  std::string says;
};

void expect_refused(const fs::path& dir, const BadFile& bad, const std::string& params = "") {
  SCOPED_TRACE(bad.name);
  write_text(dir / "in" / "bad.0000.ply", bad.content);
  write_text(dir / "graph.yaml",
             "spillway: 1\nnodes:\n  reader:\n    type: ParticleReader\n    params: {path: \"in/bad.{frame:04d}.ply\", "
             "last: 0, fps: 25" + params + "}\n  write:\n    type: Writer\n    inputs: {value: reader.frames}\n"
             "    params: {path: out/frames.h5}\noutputs: [write]\n");
  const auto r = run_spillway({"run", "graph.yaml", "--quiet"}, dir);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("reader"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad.0000.ply"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(bad.says), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out/frames.h5")) << "nothing written for a refused input";
}

const std::string kAsciiHeader =
    "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty int id\n"
    "end_header\n";

std::string binary_header(const std::string& count) {
  return "ply\nformat binary_little_endian 1.0\nelement vertex " + count +
         "\nproperty float x\nproperty float y\nproperty float z\nproperty int id\nend_header\n";
}

TEST_F(ParticleReaderTest, BadFilesAreRefusedNamingFileAndProblem) {
  const std::string record(16, '\0');  // x y z 0.0f, id 0
  for (const BadFile& bad : std::vector<BadFile>{
           {"not PLY", "hello\n", "does not start with the line 'ply'"},
           {"no end_header", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "no end_header"},
           {"unknown type", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n", "property quad x"},
           {"list on vertices", "ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar int v\nend_header\n3 0 1 2\n",
            "list property"},
           {"truncated binary", binary_header("3") + record + record + record.substr(0, 7), "truncated"},
           {"count beyond the file", binary_header("1000000000000") + record, "1000000000000 vertices"},
           {"trailing bytes", binary_header("1") + record + record, "16 bytes each, but 32 bytes"},
           {"truncated ascii", kAsciiHeader + "0.0000000 0.0000000 0.0000000 1\n", "ends at vertex 1 of 2"},
           {"ascii count beyond the file", kAsciiHeader + "0 0 0 1\n", "more than the 8 bytes after the header"},
           {"short ascii line", kAsciiHeader + "0 0 0 1\n0 0 2\n", "has 3 values"},
           {"not a number", kAsciiHeader + "0 0 0 1\n0 zero 0 2\n", "'zero' is not a number"},
           {"non-finite", kAsciiHeader + "0 0 0 1\n0 nan 0 2\n", "non-finite value (nan) in property 'y' of vertex 1"},
           {"duplicate ids", kAsciiHeader + "0 0 0 5\n1 0 0 5\n", "duplicate id 5"},
           {"no positions", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n", "no positions"},
           {"fractional id", kAsciiHeader + "0 0 0 1\n0 0 0 2.5\n", "not a whole number"},
       })
    expect_refused(dir_.path(), bad, ", velocity: zero");
  expect_refused(dir_.path(), {"no velocity", kAsciiHeader + "0 0 0 1\n1 0 0 2\n", "velocity: difference"});
  expect_refused(dir_.path(), {"named id missing", kAsciiHeader + "0 0 0 1\n1 0 0 2\n", "no property 'pid'"},
                 ", velocity: zero, ids: pid");
}

TEST_F(ParticleReaderTest, IdsOrderNeedsEqualCounts) {
  write_text(dir_ / "in/a.0000.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                     "property float z\nend_header\n0 0 0\n");
  write_text(dir_ / "in/a.0001.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                     "property float z\nend_header\n0 0 0\n1 1 1\n");
  write_graph("path: \"in/a.{frame:04d}.ply\", last: 1, fps: 25, ids: order, velocity: zero");
  const auto r = run();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("a.0001.ply' has 2 particles"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("same particles in every frame"), std::string::npos) << r.err;
}

}  // namespace
