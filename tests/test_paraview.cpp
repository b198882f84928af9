// What ParaView reads from the Writer's particle files: the real program writes a small simulation as
// .vtp, .ply and .h5, ParaView 5.11's pvpython opens the numbered series headless
// (tests/paraview_read.py), and what it holds is compared with the HDF5 of the same run, bit for bit.
// Skipped only where pvpython is not installed.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "fake_context.hpp"
#include "spillway/h5.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway;
using nlohmann::json;
using spillway::testing::TempDir;

namespace {

std::optional<fs::path> find_pvpython() {
  std::stringstream dirs(spillway::testing::env_or("PATH"));
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const fs::path candidate = fs::path(dir) / "pvpython";
    if (!dir.empty() && ::access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return std::nullopt;
}

class ParaView : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::optional<fs::path> found = find_pvpython();
    if (!found) GTEST_SKIP() << "pvpython is not installed (apt-get install paraview python3-paraview)";
    pvpython = *found;
  }
  fs::path pvpython;
};

std::string quoted(const std::string& s) {
  return "'" + s + "'";
}

/// What ParaView reads from each `label=glob` series (tests/paraview_read.py).
json paraview_read(const fs::path& pvpython, const TempDir& dir, const std::vector<std::string>& series) {
  const fs::path out = dir / "paraview.json", log = dir / "pvpython.log";
  std::string command = quoted(pvpython.string()) + " " +
                        quoted((spillway::testing::source_dir() / "tests/paraview_read.py").string()) + " " +
                        quoted(out.string());
  for (const std::string& s : series) command += " " + quoted(s);
  command += " > " + quoted(log.string()) + " 2>&1";
  const int status = std::system(command.c_str());
  if (status != 0) throw std::runtime_error("pvpython failed:\n" + spillway::testing::read_text(log));
  return json::parse(spillway::testing::read_text(out));
}

std::shared_ptr<const ParticleFrames> load_frames(const fs::path& file) {
  h5::File in = h5::File::open(file);
  auto frames = std::dynamic_pointer_cast<const ParticleFrames>(load_value(in.attr_string("type"), in));
  if (!frames) throw std::runtime_error(file.string() + " holds no particle_frames");
  return frames;
}

/// Two tanks of falling water, 0.1 s at 30 fps (4 frames): one near the world origin, one 100 km away.
const char* kTanks = R"(spillway: 1
nodes:
  near_water: {type: Emitter, params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}}
  near_tank: {type: Boundary, params: {shape: box_container, a: [0, 0, 0], b: [0.2, 0.1, 0.2]}}
  near:
    type: SPHSolver
    inputs: {emitters: near_water.emitters, boundaries: near_tank.boundaries}
    params: {particle_radius: 0.01, domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.3, 0.2, 0.3],
             duration: 0.1, fps: 30}
  far_water: {type: Emitter, params: {kind: block, lower: [100000, 20000, 0], upper: [100000.1, 20000.1, 0.1]}}
  far_tank: {type: Boundary, params: {shape: box_container, a: [100000, 20000, 0], b: [100000.2, 20000.1, 0.2]}}
  far:
    type: SPHSolver
    inputs: {emitters: far_water.emitters, boundaries: far_tank.boundaries}
    params: {particle_radius: 0.01, domain_lower: [99999.9, 19999.9, -0.1], domain_upper: [100000.3, 20000.2, 0.3],
             duration: 0.1, fps: 30}
  near_vtp: {type: Writer, inputs: {value: near.frames}, params: {path: "out/near.{frame:04d}.vtp"}}
  near_ply: {type: Writer, inputs: {value: near.frames}, params: {path: "out/near.{frame:04d}.ply"}}
  near_h5: {type: Writer, inputs: {value: near.frames}, params: {path: "out/near.h5"}}
  far_vtp: {type: Writer, inputs: {value: far.frames}, params: {path: "out/far.{frame:04d}.vtp"}}
  far_h5: {type: Writer, inputs: {value: far.frames}, params: {path: "out/far.h5"}}
outputs: [near_vtp, near_ply, near_h5, far_vtp, far_h5]
)";

/// Runs the tanks graph in `dir` with the real program.
void run_tanks(const TempDir& dir) {
  spillway::testing::write_text(dir / "tanks.yaml", kTanks);
  const auto result = spillway::testing::run_spillway({"run", "tanks.yaml", "--cache", "off", "--quiet"}, dir.path());
  ASSERT_EQ(result.exit_code, 0) << result.err;
}

/// Expects the point array `name` of a step to hold exactly `expected`, of `type` (as ParaView names it).
template <class T>
void expect_array(const json& step, const std::string& name, const std::string& type, int components,
                  std::span<const T> expected) {
  ASSERT_TRUE(step["arrays"].contains(name)) << "no point array '" << name << "' in " << step["arrays"].dump();
  const json& a = step["arrays"][name];
  EXPECT_EQ(a["type"], type) << name;
  EXPECT_EQ(a["components"], components) << name;
  ASSERT_EQ(a["values"].size(), expected.size()) << name;
  for (std::size_t i = 0; i < expected.size(); ++i)
    ASSERT_EQ(a["values"][i].get<T>(), expected[i]) << name << " value " << i;
}

}  // namespace

// The .vtp series carries every attribute as a point array and plays in seconds; the .ply series of the
// same run still opens (points only: ParaView 5.11's PLY reader keeps no other properties).
TEST_F(ParaView, VtpSeriesHasEveryArrayAndFrameTimesInSeconds) {
  TempDir dir;
  run_tanks(dir);
  const auto frames = load_frames(dir / "out/near.h5");
  ASSERT_EQ(frames->size(), 4u);
  const json pv = paraview_read(
      pvpython, dir, {"vtp=" + (dir / "out/near.*.vtp").string(), "ply=" + (dir / "out/near.*.ply").string()});
  const json& vtp = pv["vtp"];
  EXPECT_EQ(vtp["reader"], "XMLPolyDataReader");
  ASSERT_EQ(vtp["times"].size(), frames->size());
  ASSERT_EQ(vtp["steps"].size(), frames->size());
  for (std::size_t k = 0; k < frames->size(); ++k) {
    const Particles& f = frames->frame(k);
    SCOPED_TRACE("frame " + std::to_string(k));
    EXPECT_EQ(vtp["times"][k].get<double>(), f.time());  // seconds, exactly: not the index k
    const json& step = vtp["steps"][k];
    ASSERT_EQ(step["points"], f.size());
    EXPECT_EQ(step["cells"], f.size());  // one vertex each, so every representation draws them
    EXPECT_EQ(step["points_type"], "float");
    for (std::size_t i = 0; i < f.size(); ++i)
      for (std::size_t c = 0; c < 3; ++c)
        ASSERT_EQ(step["xyz"][3 * i + c].get<double>(), static_cast<float>(f.absolute_position(i)[c])) << i;
    expect_array(step, "velocity", "float", 3, f.velocities());
    expect_array(step, "id", "unsigned long long", 1, f.ids());
    expect_array(step, "density", "float", 1, f.density());
    EXPECT_FALSE(step["arrays"].contains("weight"));  // a simulation's frames have none

    const json& ply = pv["ply"]["steps"][k];
    ASSERT_EQ(ply["points"], f.size());
    for (std::size_t i = 0; i < 3 * f.size(); ++i) ASSERT_EQ(ply["xyz"][i], step["xyz"][i]) << i;
  }
  ::testing::Test::RecordProperty("ply_point_arrays", pv["ply"]["steps"][0]["arrays"].size());
  ::testing::Test::RecordProperty("ply_times", pv["ply"]["times"].dump());
}

// 100 km from the origin a float32 steps by ~8 mm: the points are Float64, origin + offset exactly.
TEST_F(ParaView, VtpFarFromTheOriginKeepsExactDoublePositions) {
  TempDir dir;
  run_tanks(dir);
  const auto frames = load_frames(dir / "out/far.h5");
  const json pv = paraview_read(pvpython, dir, {"far=" + (dir / "out/far.*.vtp").string()});
  ASSERT_EQ(pv["far"]["steps"].size(), frames->size());
  double float_error = 0.0;  // what Float32 points would have lost
  for (std::size_t k = 0; k < frames->size(); ++k) {
    const Particles& f = frames->frame(k);
    const json& step = pv["far"]["steps"][k];
    ASSERT_EQ(step["points"], f.size());
    EXPECT_EQ(step["points_type"], "double");
    for (std::size_t i = 0; i < f.size(); ++i) {
      for (std::size_t c = 0; c < 3; ++c) {
        const double x = f.absolute_position(i)[c];
        ASSERT_EQ(step["xyz"][3 * i + c].get<double>(), x) << "frame " << k << " particle " << i;
        float_error = std::max(float_error, std::fabs(static_cast<double>(static_cast<float>(x)) - x));
      }
    }
  }
  EXPECT_GT(float_error, 1e-3);  // the scene really is where float32 would have moved it by millimetres
}

// Endless frames carry cross-fade weights and 64-bit ids (standing water from 2^63): both arrive whole;
// frames written one per frame keep their own times; an empty frame opens as no points.
TEST_F(ParaView, VtpCarriesWeightsSixtyFourBitIdsAndEmptyFrames) {
  TempDir dir;
  const std::uint64_t standing = (std::uint64_t{1} << 63) + (std::uint64_t{3} << 40);
  std::vector<std::shared_ptr<const Particles>> written;
  for (std::int64_t frame = 0; frame < 3; ++frame) {
    ParticlesBuilder b;
    b.time(1000.0 + static_cast<double>(frame) / 24.0).origin({2.5, 0.5, 1.0});
    for (std::uint64_t i = 0; frame < 2 && i < 5; ++i) {
      const double d = static_cast<double>(i);
      b.add(i % 2 ? standing + i : (std::uint64_t{7} << 24) + i, {2.5 + 0.1 * d, 0.5, 1.0 + 0.01 * d}, {d, -d, 0.5},
            998.0f + static_cast<float>(i), 0.2f * static_cast<float>(i));
    }
    auto particles = std::make_shared<const Particles>(std::move(b).build());
    written.push_back(particles);
    spillway::testing::FakeContext ctx;
    ctx.params_.set("path", (dir / "endless.{frame:04d}.vtp").string());
    ctx.params_.set("format", std::string("auto"));
    ctx.inputs["value"] = particles;
    ctx.frame_number = frame;
    Registry::instance().find("Writer")->factory(ctx.params_)->compute(ctx);
  }
  const json pv = paraview_read(pvpython, dir, {"endless=" + (dir / "endless.*.vtp").string()});
  const json& series = pv["endless"];
  ASSERT_EQ(series["steps"].size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const Particles& f = *written[k];
    const json& step = series["steps"][k];
    EXPECT_EQ(series["times"][k].get<double>(), f.time());
    ASSERT_EQ(step["points"], f.size());
    if (f.empty()) continue;
    expect_array(step, "id", "unsigned long long", 1, f.ids());
    expect_array(step, "weight", "float", 1, f.weight());
    expect_array(step, "density", "float", 1, f.density());
    expect_array(step, "velocity", "float", 3, f.velocities());
  }
}
