// Resumable simulation: an SPHSolver killed part way (a real SIGKILL, as a lost farm node gets)
// resumes from its last checkpoint in the cache and writes the same frame files, byte for byte,
// as a run never interrupted. The real program on a real YAML graph: a tank with a block of water
// and a jittered inflow pouring into it (the emitter's state crosses the checkpoint), a gauge on.
#include <gtest/gtest.h>

#include <csignal>
#include <fstream>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "report_util.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::testing::Child;
using spillway::testing::metric;
using spillway::testing::ProcessResult;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

// 1 s at 20 fps, a checkpoint every 0.2 s: about two seconds of CPU, most of it after the first checkpoint.
const char* kGraph = R"(spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.3, 0.2, 0.08]}
  pour:
    type: Emitter
    inputs: {append: water.emitters}
    params: {kind: inflow, center: [0.08, 0.1, 0.2], direction: [0, 0, -1], width: 0.06, height: 0.06,
             speed: 0.8, jitter: 0.1, seed: 3}
  tank:
    type: Boundary
    params: {shape: box_container, a: [0, 0, 0], b: [0.3, 0.2, 0.25]}
  sim:
    type: SPHSolver
    inputs: {emitters: pour.emitters, boundaries: tank.boundaries}
    params:
      particle_radius: 0.01
      domain_lower: [-0.1, -0.1, -0.1]
      domain_upper: [0.4, 0.3, 0.4]
      duration: 1.0
      fps: 20
      checkpoint_every: 0.2
      gauge_lower: [0.04, 0.04, -0.05]
      gauge_upper: [0.26, 0.16, 0.0]
  write:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/p.{frame:04d}.ply"}
outputs: [write]
)";

constexpr int kFrames = 21;  // frames 0..20

/// The SPHSolver's checkpoint entries in a cache folder (published folders only, not temporaries).
std::vector<fs::path> checkpoints(const fs::path& cache) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(cache / "SPHSolver", ec))
    if (e.path().filename().string().find("-checkpoint-") != std::string::npos &&
        !e.path().filename().string().starts_with("."))
      out.push_back(e.path());
  return out;
}

/// Every frame file of a run, by name.
std::map<std::string, std::string> frame_files(const fs::path& dir) {
  std::map<std::string, std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir / "out", ec)) out[e.path().filename().string()] = read_text(e.path());
  return out;
}

nlohmann::json read_report(const fs::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

/// Starts the graph in `dir` with cache folder `dir/cache`; kills it with `signal` once the first
/// checkpoint is published. Returns the killed run's result.
ProcessResult kill_after_first_checkpoint(const TempDir& dir, int signal, const std::string& graph = kGraph) {
  write_text(dir / "g.yaml", graph);
  Child child({"run", "g.yaml", "--cache-dir", "cache"}, dir.path(), false);
  const auto t0 = std::chrono::steady_clock::now();
  while (checkpoints(dir / "cache").empty() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  kill(child.pid(), signal);
  return child.wait();
}

class SphResume : public ::testing::Test {
 protected:
  // The uninterrupted run, once for the suite: its frames and report are what every other run must give.
  static void SetUpTestSuite() {
    reference_ = new TempDir;
    write_text(*reference_ / "g.yaml", kGraph);
    const ProcessResult r =
        run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, reference_->path(), false);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    frames_ = new std::map<std::string, std::string>(frame_files(reference_->path()));
    report_ = new nlohmann::json(read_report(*reference_ / "report.json"));
  }
  static void TearDownTestSuite() {
    delete reference_;
    delete frames_;
    delete report_;
  }

  /// The frames are the reference's, byte for byte, and so are the solver's metrics (but its timings).
  static void expect_same_as_reference(const fs::path& dir, const nlohmann::json& report) {
    const auto frames = frame_files(dir);
    ASSERT_EQ(frames.size(), static_cast<std::size_t>(kFrames));
    ASSERT_EQ(frames_->size(), frames.size());
    for (const auto& [name, bytes] : *frames_) {
      ASSERT_TRUE(frames.count(name)) << name;
      EXPECT_TRUE(frames.at(name) == bytes) << name << " differs from the uninterrupted run's";
    }
    for (const char* m : {"steps", "dt_mean", "density_error_mean", "density_error_particle_max", "particles_emitted",
                          "particles_alive", "gauge_pressure", "speed_max", "frame_density_error_mean"})
      EXPECT_EQ(metric(report, "sim", m), metric(*report_, "sim", m)) << m;
  }

  static TempDir* reference_;
  static std::map<std::string, std::string>* frames_;
  static nlohmann::json* report_;
};

TempDir* SphResume::reference_ = nullptr;
std::map<std::string, std::string>* SphResume::frames_ = nullptr;
nlohmann::json* SphResume::report_ = nullptr;

TEST_F(SphResume, TheUninterruptedRunLeavesNoCheckpointBehind) {
  // It wrote some (every 0.2 s), and removed them once the frames were stored.
  EXPECT_TRUE(checkpoints(*reference_ / "cache").empty());
  EXPECT_FALSE(report_->dump().find("resumed_from_time") != std::string::npos);
}

TEST_F(SphResume, AKilledRunResumesFromItsLastCheckpointWithIdenticalFrames) {
  TempDir dir;
  const ProcessResult killed = kill_after_first_checkpoint(dir, SIGKILL);
  ASSERT_EQ(killed.exit_code, -SIGKILL) << "the run ended before it was killed:\n" << killed.err;
  ASSERT_FALSE(checkpoints(dir / "cache").empty());
  EXPECT_LT(frame_files(dir.path()).size(), static_cast<std::size_t>(kFrames));  // the Writer had not run

  const ProcessResult rerun =
      run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, dir.path(), false);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_NE(rerun.err.find("node 'sim' resumes from its checkpoint at"), std::string::npos) << rerun.err;
  const auto report = read_report(dir / "report.json");
  const double resumed = metric(report, "sim", "resumed_from_time");
  EXPECT_GE(resumed, 0.2 - 1e-9);
  EXPECT_LT(resumed, 1.0);
  expect_same_as_reference(dir.path(), report);
  EXPECT_TRUE(checkpoints(dir / "cache").empty());  // the frames are stored: the checkpoint went
}

TEST_F(SphResume, ACtrlCKeepsTheCheckpointForTheRerun) {
  TempDir dir;
  const ProcessResult interrupted = kill_after_first_checkpoint(dir, SIGINT);
  ASSERT_NE(interrupted.exit_code, 0) << "the run ended before it was interrupted:\n" << interrupted.err;
  ASSERT_FALSE(checkpoints(dir / "cache").empty());
  const ProcessResult rerun =
      run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, dir.path(), false);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_NE(rerun.err.find("resumes from its checkpoint"), std::string::npos) << rerun.err;
  expect_same_as_reference(dir.path(), read_report(dir / "report.json"));
}

TEST_F(SphResume, ACheckpointByTheClockResumesEvenWithOtherCheckpointSettings) {
  TempDir dir;
  // Checkpoints every 0.12 s of computing instead of every 0.2 s simulated.
  std::string graph = kGraph;
  graph.replace(graph.find("checkpoint_every: 0.2"), std::string("checkpoint_every: 0.2").size(),
                "checkpoint_every: 0\n      checkpoint_minutes: 0.002");
  const ProcessResult killed = kill_after_first_checkpoint(dir, SIGKILL, graph);
  ASSERT_EQ(killed.exit_code, -SIGKILL) << "the run ended before it was killed:\n" << killed.err;
  // The rerun has the first settings back: they are not in the cache key, so it finds the checkpoint.
  write_text(dir / "g.yaml", kGraph);
  const ProcessResult rerun =
      run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, dir.path(), false);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  const auto report = read_report(dir / "report.json");
  EXPECT_GT(metric(report, "sim", "resumed_from_time"), 0.0);
  expect_same_as_reference(dir.path(), report);
}

TEST_F(SphResume, ReadOnlyAndOffModesWriteNoCheckpoint) {
  for (const char* mode : {"read-only", "off"}) {
    TempDir dir;
    fs::create_directories(dir / "cache");
    write_text(dir / "g.yaml", kGraph);
    const ProcessResult r = run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--cache", mode}, dir.path(), false);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    // Nothing removes checkpoints in these modes (no entry is stored), so any written would still be here.
    EXPECT_FALSE(fs::exists(dir / "cache/SPHSolver")) << mode;
    EXPECT_EQ(frame_files(dir.path()).size(), static_cast<std::size_t>(kFrames)) << mode;
  }
}

TEST_F(SphResume, ACheckpointThatCannotBeWrittenOnlyWarns) {
  TempDir dir;
  // A file where the node's cache folder would be: every write under it fails, as on a full disk.
  write_text(dir / "cache/SPHSolver", "in the way\n");
  write_text(dir / "g.yaml", kGraph);
  const ProcessResult r =
      run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string warning = "could not write a checkpoint of node 'sim'";
  const auto first = r.err.find(warning);
  EXPECT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(warning, first + 1), std::string::npos) << "warned more than once:\n" << r.err;
  expect_same_as_reference(dir.path(), read_report(dir / "report.json"));
}

}  // namespace
