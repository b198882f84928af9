// The Replay node: a simulation's frames, one per run frame, as particles for the per-frame nodes.
// The real program on a real (small) simulation; what it wrote is read back from the HDF5 files.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "spillway/h5.hpp"
#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"
#include "test_graphs.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

namespace {

// A block of water settling in a tank: 3 frames (0, 0.05 and 0.1 s), written whole to sim.h5 and,
// through Replay, frame by frame as particles and as MarchingCubes surfaces, and frame 1 as a Preview.
const std::string kGraph = spillway::testing::settling_block_graph() + R"(
  whole:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: out/sim.h5}
  particles:
    type: Writer
    inputs: {value: frame.particles}
    params: {path: "out/frame.{frame:04d}.h5"}
  meshes:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/surface.{frame:04d}.h5"}
  look:
    type: Preview
    inputs: {mesh: surface.mesh, particles: frame.particles}
    frames: 1
    params: {width: 80, height: 48}
  picture:
    type: Writer
    inputs: {value: look.image}
    params: {path: "out/look.{frame:04d}.png"}
outputs: [whole, particles, meshes, picture]
)";

template <class T>
std::shared_ptr<const T> load(const fs::path& file) {
  h5::File in = h5::File::open(file);
  auto value = std::dynamic_pointer_cast<const T>(load_value(in.attr_string("type"), in));
  if (!value) throw std::runtime_error(file.string() + " does not hold a " + T::type());
  return value;
}

void expect_same_frame(const Particles& a, const Particles& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.time(), b.time());
  EXPECT_EQ(a.origin(), b.origin());
  EXPECT_TRUE(std::equal(a.ids().begin(), a.ids().end(), b.ids().begin()));
  EXPECT_TRUE(std::equal(a.positions().begin(), a.positions().end(), b.positions().begin()));
  EXPECT_TRUE(std::equal(a.velocities().begin(), a.velocities().end(), b.velocities().begin()));
}

class ReplayTest : public ::testing::Test {
 protected:
  void SetUp() override { write_text(dir_ / "replay.yaml", kGraph); }
  fs::path out(const std::string& name) const { return dir_ / "out" / name; }
  TempDir dir_;
};

TEST_F(ReplayTest, EachRunFrameIsTheSequencesFrameAndFeedsMarchingCubesAndPreview) {
  const auto r = run_spillway({"run", "replay.yaml", "--quiet"}, dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto sequence = load<ParticleFrames>(out("sim.h5"));
  ASSERT_EQ(sequence->size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const std::string n = "000" + std::to_string(k);
    SCOPED_TRACE("frame " + n);
    expect_same_frame(*load<Particles>(out("frame." + n + ".h5")), sequence->frame(k));
    const auto mesh = load<Mesh>(out("surface." + n + ".h5"));
    EXPECT_GT(mesh->triangle_count(), 100u);
    EXPECT_EQ(mesh->open_edges(), 0u);
    // The surface encloses the water: 0.4 x 0.2 x 0.1 m, give or take a kernel's rounding.
    EXPECT_NEAR(mesh->signed_volume(), 0.008, 0.002);
  }
  EXPECT_EQ(sequence->frame(2).time(), 0.1);
  // The picture of the simulation's frame 1 (Preview's own tests check what it draws).
  EXPECT_TRUE(fs::exists(out("look.0001.png")));
  EXPECT_GT(fs::file_size(out("look.0001.png")), 200u);
  EXPECT_FALSE(fs::exists(out("look.0000.png")));
}

TEST_F(ReplayTest, AFramePastTheEndIsAnErrorThatSaysHowManyThereAre) {
  const auto r = run_spillway({"run", "replay.yaml", "--frames", "0:5", "--target", "particles"}, dir_.path());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("node 'frame'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("it has 3 frames (0 to 2)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("parameter 'wrap'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--frames 0:2"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out("frame.0003.h5")));
}

TEST_F(ReplayTest, WrapLoopStartsAgainAndHoldKeepsTheLastFrame) {
  auto r = run_spillway({"run", "replay.yaml", "--quiet", "--target", "whole"}, dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto sequence = load<ParticleFrames>(out("sim.h5"));
  r = run_spillway(
      {"run", "replay.yaml", "--quiet", "--frames", "3:7", "--target", "particles", "--set", "frame.wrap=loop"},
      dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int f = 3; f <= 7; ++f) {
    SCOPED_TRACE("loop, frame " + std::to_string(f));
    expect_same_frame(*load<Particles>(out("frame.000" + std::to_string(f) + ".h5")), sequence->frame(f % 3));
  }
  r = run_spillway(
      {"run", "replay.yaml", "--quiet", "--frames", "8:9", "--target", "particles", "--set", "frame.wrap=hold"},
      dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* n : {"0008", "0009"}) {
    SCOPED_TRACE(std::string("hold, frame ") + n);
    expect_same_frame(*load<Particles>(out(std::string("frame.") + n + ".h5")), sequence->frame(2));
  }
}

TEST_F(ReplayTest, ItsFramesStayOutOfTheDiskCache) {
  // Each is already in the simulation's entry; a disk entry per frame would store the simulation twice.
  const auto r = run_spillway({"run", "replay.yaml", "--quiet"}, dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ / ".spillway/cache/SPHSolver"));
  EXPECT_FALSE(fs::exists(dir_ / ".spillway/cache/Replay"));
}

}  // namespace
