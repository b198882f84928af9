// The Writer's HDF5 files describe themselves: format and version, producer, frame, fps and time,
// and on every dataset its unit (openPMD's unit/unitSI) and, on positions, what they are offsets
// from. Read by a generic h5py reader (tests/read_h5_generic.py, Debian's /usr/bin/python3) from
// files the real program wrote, and checked against what Spillway itself loads from them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "spillway/h5.hpp"
#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"
#include "spillway/version.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

constexpr const char* kPython = "/usr/bin/python3";

/// Empty when /usr/bin/python3 has h5py, else what is missing and how to get it.
std::string missing_h5py() {
  if (!fs::exists(kPython)) return std::string(kPython) + " is missing: run tools/setup.sh";
  const std::string probe = std::string(kPython) + " -c 'import h5py' >/dev/null 2>&1";
  if (std::system(probe.c_str()) != 0)
    return std::string("h5py is missing for ") + kPython + ": run tools/setup.sh (it installs python3-h5py)";
  return {};
}

/// What the generic reader makes of `group` (empty: the root) of `file`.
json read_generically(const fs::path& file, const std::string& group = "") {
  const fs::path script = spillway::testing::source_dir() / "tests/read_h5_generic.py";
  const std::string command = std::string(kPython) + " '" + script.string() + "' '" + file.string() + "' " + group;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {};
  std::string out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
  EXPECT_EQ(pclose(pipe), 0) << command;
  return json::parse(out);
}

// A small tank of water 1.5 m from the world origin on every axis (so that a reader that takes
// the offsets for positions is visibly off), written frame by frame and whole; and a per-frame
// scalar, written per frame.
constexpr const char* kGraph = R"(spillway: 1
frames: 3:4
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [1.5, 1.5, 1.5], upper: [1.6, 1.6, 1.6]}
  tank:
    type: Boundary
    params: {shape: box_container, a: [1.5, 1.5, 1.5], b: [1.6, 1.6, 1.65]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters, boundaries: tank.boundaries}
    params: {particle_radius: 0.01, domain_lower: [1.4, 1.4, 1.4], domain_upper: [1.8, 1.8, 1.9], duration: 0.2,
             fps: 10, settle_time: 0.1}
  frames:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/p.{frame:04d}.h5"}
  whole:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: out/all.h5}
  clock: {type: test.Ramp}
  ramp:
    type: Writer
    inputs: {value: clock.out}
    params: {path: "out/ramp.{frame:04d}.h5"}
outputs: [frames, whole, ramp]
)";

class H5Described : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    write_text(*dir_ / "g.yaml", kGraph);
    const auto r = run_spillway({"run", "g.yaml", "--quiet"}, dir_->path());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() { delete dir_; }
  void SetUp() override {
    if (std::string why = missing_h5py(); !why.empty()) GTEST_SKIP() << why;
  }
  static TempDir* dir_;
};
TempDir* H5Described::dir_ = nullptr;

/// The frame Spillway loads from `group` of `file`.
std::shared_ptr<const spillway::Particles> load_frame(const fs::path& file, const std::string& group = "") {
  spillway::h5::File in = spillway::h5::File::open(file);
  if (group.empty()) return std::dynamic_pointer_cast<const spillway::Particles>(spillway::load_value("particles", in));
  return std::dynamic_pointer_cast<const spillway::Particles>(spillway::load_value("particles", in.open_group(group)));
}

/// Every dataset of a particle frame says its unit, SI factor and what it is; positions are offsets from origin.
void expect_units(const json& datasets, bool density) {
  const std::map<std::string, std::string> units = {
      {"origin", "m"}, {"ids", "1"}, {"positions", "m"}, {"velocities", "m/s"}, {"density", "kg/m^3"}};
  for (const auto& [name, unit] : units) {
    if (name == "density" && !density) continue;
    ASSERT_TRUE(datasets.contains(name)) << name;
    const json& attrs = datasets.at(name).at("attrs");
    EXPECT_EQ(attrs.at("unit"), unit) << name;
    EXPECT_EQ(attrs.at("unitSI"), 1.0) << name;
    EXPECT_FALSE(attrs.at("description").get<std::string>().empty()) << name;
  }
  EXPECT_EQ(datasets.at("positions").at("attrs").at("offset_from"), "origin");
  EXPECT_FALSE(datasets.at("ids").at("attrs").contains("offset_from"));
}

/// The generic reader's absolute positions (offsets + origin) are Spillway's own, to float precision.
void expect_absolute_positions(const json& read, const spillway::Particles& frame) {
  ASSERT_GT(frame.size(), 0u);
  std::array<double, 3> lo{}, hi{};
  lo.fill(std::numeric_limits<double>::infinity());
  hi.fill(-std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < frame.size(); ++i) {
    const auto p = frame.absolute_position(i);
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  }
  const json& positions = read.at("datasets").at("positions");
  const auto first = frame.absolute_position(0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(positions.at("absolute_min")[k].get<double>(), lo[k], 1e-9);
    EXPECT_NEAR(positions.at("absolute_max")[k].get<double>(), hi[k], 1e-9);
    EXPECT_NEAR(positions.at("absolute_first")[k].get<double>(), first[k], 1e-9);
    // The water is 1.5 m from the world origin: taken alone, the offsets would be that far off.
    EXPECT_GT(lo[k], 1.45);
    EXPECT_LT(hi[k], 1.65);
  }
}

TEST_F(H5Described, AFrameOfASequenceSaysItsFormatProducerFrameFpsTimeAndUnits) {
  const fs::path file = dir_->path() / "out/p.0001.h5";
  const json read = read_generically(file);
  const json& attrs = read.at("attrs");
  EXPECT_EQ(attrs.at("format"), "spillway-particles");
  EXPECT_EQ(attrs.at("format_version"), 2);
  EXPECT_EQ(attrs.at("producer"), std::string("spillway ") + spillway::version());
  EXPECT_EQ(attrs.at("type"), "particles");
  EXPECT_EQ(attrs.at("frame"), 1);
  EXPECT_EQ(attrs.at("fps"), 10.0);
  EXPECT_EQ(attrs.at("timeUnitSI"), 1.0);

  const auto frame = load_frame(file);
  ASSERT_TRUE(frame);
  EXPECT_EQ(attrs.at("time").get<double>(), frame->time());
  // Frame k of a sequence is at start_time + k / fps (the whole sequence's file has start_time).
  const json whole = read_generically(dir_->path() / "out/all.h5");
  EXPECT_NEAR(frame->time(), whole.at("attrs").at("start_time").get<double>() + 1 / 10.0, 1e-12);

  expect_units(read.at("datasets"), frame->has_density());
  expect_absolute_positions(read, *frame);
}

TEST_F(H5Described, AWholeSequenceSaysItsFormatAndFpsAndEachFrameItsTimeAndUnits) {
  const fs::path file = dir_->path() / "out/all.h5";
  const json read = read_generically(file, "frame_000002");
  const json& attrs = read.at("attrs");
  EXPECT_EQ(attrs.at("format"), "spillway-particle_frames");
  EXPECT_EQ(attrs.at("format_version"), 2);
  EXPECT_EQ(attrs.at("producer"), std::string("spillway ") + spillway::version());
  EXPECT_EQ(attrs.at("fps"), 10.0);
  EXPECT_EQ(attrs.at("count"), 3);
  EXPECT_FALSE(attrs.contains("frame"));  // one file for every frame

  const auto frame = load_frame(file, "frame_000002");
  ASSERT_TRUE(frame);
  EXPECT_EQ(read.at("group_attrs").at("time").get<double>(), frame->time());
  expect_units(read.at("datasets"), frame->has_density());
  expect_absolute_positions(read, *frame);
}

TEST_F(H5Described, APerFrameValueSaysItsFrame) {
  const json read = read_generically(dir_->path() / "out/ramp.0004.h5");
  const json& attrs = read.at("attrs");
  EXPECT_EQ(attrs.at("format"), "spillway-scalar");
  EXPECT_EQ(attrs.at("frame"), 4);
  EXPECT_EQ(attrs.at("value"), 4.0);  // test.Ramp: the frame number
  EXPECT_FALSE(attrs.contains("fps"));  // a per-frame value alone does not know the frame rate
  EXPECT_FALSE(attrs.contains("time"));
}

TEST(H5DescribedOldFiles, AFrameWithoutTheAttributesStillLoads) {
  // A frame as the files before format_version 2 held it: no units, no format, no producer.
  TempDir dir;
  const fs::path file = dir / "old.h5";
  {
    spillway::h5::File out = spillway::h5::File::create(file);
    out.set_attr("type", std::string("particles"));
    out.set_attr("time", 0.5);
    const std::vector<double> origin{1.5, 0, 0};
    const std::vector<std::uint64_t> ids{7, 9};
    const std::vector<float> positions{0.25f, 0, 0, -0.25f, 0, 0}, velocities(6, 1.0f);
    out.write("origin", std::span<const double>(origin));
    out.write("ids", std::span<const std::uint64_t>(ids));
    out.write("positions", std::span<const float>(positions), {2, 3});
    out.write("velocities", std::span<const float>(velocities), {2, 3});
    out.close();
  }
  const auto frame = load_frame(file);
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->size(), 2u);
  EXPECT_EQ(frame->time(), 0.5);
  EXPECT_EQ(frame->absolute_position(0)[0], 1.75);
  EXPECT_EQ(frame->absolute_position(1)[0], 1.25);
}

TEST(H5DescribedValues, SavedFramesCarryTheUnitsTheLoaderIgnores) {
  // The cache's copy of a frame has the same attributes (Particles::save writes them), and a
  // saved frame loads back equal: the attributes are description only.
  TempDir dir;
  spillway::ParticlesBuilder b;
  b.time(0.25).add(3, {2.0, 1.0, 0.5}, {1.0, 0.0, 0.0}, 1000.0f);
  const auto built = std::make_shared<spillway::Particles>(std::move(b).build());
  {
    spillway::h5::File out = spillway::h5::File::create(dir / "f.h5");
    built->save(out);
    out.close();
  }
  spillway::h5::File in = spillway::h5::File::open(dir / "f.h5");
  EXPECT_EQ(in.dataset_attr_string("positions", "offset_from"), "origin");
  EXPECT_EQ(in.dataset_attr_string("density", "unit"), "kg/m^3");
  EXPECT_FALSE(in.has_dataset_attr("ids", "offset_from"));
  const auto loaded = load_frame(dir / "f.h5");
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->absolute_position(0), built->absolute_position(0));
  EXPECT_EQ(loaded->time(), 0.25);
}

TEST(H5DescribedValues, AMeshSaysItsUnitsAndThatItsVerticesAreOffsets) {
  TempDir dir;
  const spillway::Mesh mesh({1.5, 0.0, 0.0}, {0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2}, {0, 0, 1, 0, 0, 1, 0, 0, 1});
  {
    spillway::h5::File out = spillway::h5::File::create(dir / "m.h5");
    mesh.save(out);
    out.close();
  }
  spillway::h5::File in = spillway::h5::File::open(dir / "m.h5");
  EXPECT_EQ(in.dataset_attr_string("vertices", "offset_from"), "origin");
  EXPECT_EQ(in.dataset_attr_string("vertices", "unit"), "m");
  EXPECT_EQ(in.dataset_attr_string("origin", "unit"), "m");
  EXPECT_EQ(in.dataset_attr_string("triangles", "unit"), "1");
  EXPECT_EQ(in.dataset_attr_string("normals", "unit"), "1");
  const auto loaded = std::dynamic_pointer_cast<const spillway::Mesh>(spillway::load_value("mesh", in));
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->vertex_count(), 3u);
}

}  // namespace
