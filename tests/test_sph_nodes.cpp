// Emitter, Boundary and SPHSolver as a user runs them: YAML graphs on disk,
// the real spillway program, real PLY and JSON report files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "spillway/h5.hpp"
#include "spillway/particles.hpp"
#include "report_util.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::testing::ProcessResult;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

/// A tank `w` m square filled `h` m deep, offset by `offset` on every axis.
std::string tank_graph(double w, double h, double offset, const std::string& extra_sim = "", double duration = 0.6,
                       const std::string& method = "dfsph") {
  auto v = [&](double x, double y, double z) {
    return "[" + std::to_string(x + offset) + ", " + std::to_string(y + offset) + ", " + std::to_string(z + offset) + "]";
  };
  const double rho_g_h = 1000.0 * 9.81 * h;
  return "spillway: 1\nnodes:\n"
         "  water:\n    type: Emitter\n    params: {kind: block, lower: " + v(0, 0, 0) + ", upper: " + v(w, w, h) + "}\n"
         "  tank:\n    type: Boundary\n    params: {shape: box_container, a: " + v(0, 0, 0) + ", b: " + v(w, w, 1.5 * h) + "}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters, boundaries: tank.boundaries}\n"
         "    params:\n      method: " + method + "\n      particle_radius: 0.01\n"
         "      domain_lower: " + v(-0.1, -0.1, -0.1) + "\n      domain_upper: " + v(w + 0.1, w + 0.1, 2 * h + 0.1) + "\n"
         "      duration: " + std::to_string(duration) + "\n      fps: 10\n      settle_time: 0.3\n"
         "      gauge_lower: " + v(0.04, 0.04, -0.05) + "\n      gauge_upper: " + v(w - 0.04, w - 0.04, 0.0) + "\n"
         "      gauge_from: 0.4\n      gauge_expected: " + std::to_string(rho_g_h) + "\n" + extra_sim +
         "  write:\n    type: Writer\n    inputs: {value: sim.frames}\n    params: {path: \"out/p.{frame:04d}.ply\"}\n"
         "outputs: [write]\n";
}

nlohmann::json run_graph(const TempDir& dir, const std::string& graph, const std::vector<std::string>& extra = {}) {
  write_text(dir.path() / "g.yaml", graph);
  std::vector<std::string> args = {"run", "g.yaml", "--cache", "off", "--report", "report.json"};
  args.insert(args.end(), extra.begin(), extra.end());
  const ProcessResult r = run_spillway(args, dir.path(), false);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir.path() / "report.json");
  return nlohmann::json::parse(in);
}

using spillway::testing::metric;

TEST(SphNodes, HydrostaticTankHoldsItsPressureAndLosesNothing) {
  TempDir dir;
  const auto report = run_graph(dir, tank_graph(0.2, 0.2, 0.0));
  const double error = metric(report, "sim", "gauge_error");
  std::printf("[hydrostatic node] gauge pressure %.1f Pa, error %.2f%%, density error %.4f%%\n",
              metric(report, "sim", "gauge_pressure"), 100 * error, 100 * metric(report, "sim", "density_error_mean"));
  EXPECT_LT(error, 0.10);  // a-priori bound at 10 particles across (docs/validation.md has the resolution study)
  EXPECT_EQ(metric(report, "sim", "particles_lost"), 0.0);
  EXPECT_EQ(metric(report, "sim", "particles_alive"), 1000.0);
  EXPECT_LE(metric(report, "sim", "density_error_predicted_mean"), 0.05 * 0.01);
  // 0.6 s at 10 fps: frames 0..6, one PLY each.
  for (int k = 0; k <= 6; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "out/p.%04d.ply", k);
    EXPECT_TRUE(fs::is_regular_file(dir.path() / name)) << name;
  }
  EXPECT_FALSE(fs::exists(dir.path() / "out/p.0007.ply"));
}

TEST(SphNodes, FarFromTheOriginGivesTheSamePressure) {
  // The same tank at 1e5 m: positions are double in the solver and float offsets in frames.
  TempDir near_dir, far_dir;
  // 1.2 s, the gauge averaged over 0.8 s: the two runs' particle noise differs
  // (rounding at 1e5 m differs), and a longer average keeps it out of the comparison.
  const auto near = run_graph(near_dir, tank_graph(0.2, 0.2, 0.0, "", 1.2));
  const auto far = run_graph(far_dir, tank_graph(0.2, 0.2, 1e5, "", 1.2));
  const double p_near = metric(near, "sim", "gauge_pressure");
  const double p_far = metric(far, "sim", "gauge_pressure");
  std::printf("[1e5 m] gauge pressure %.2f Pa at the origin, %.2f Pa at 1e5 m\n", p_near, p_far);
  EXPECT_NEAR(p_far, p_near, 0.01 * p_near);
  EXPECT_EQ(metric(far, "sim", "particles_lost"), 0.0);
}

TEST(SphNodes, OneAndTwoThreadsWriteIdenticalFrames) {
  TempDir a, b;
  run_graph(a, tank_graph(0.2, 0.1, 0.0, "", 0.3), {"--threads", "1"});
  run_graph(b, tank_graph(0.2, 0.1, 0.0, "", 0.3), {"--threads", "2"});
  for (int k = 0; k <= 3; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "out/p.%04d.ply", k);
    EXPECT_EQ(spillway::testing::read_text(a.path() / name), spillway::testing::read_text(b.path() / name)) << name;
  }
}

std::string channel_graph(const std::string& emitter_params, const std::string& sim_extra = "", double duration = 1.0) {
  return "spillway: 1\nnodes:\n"
         "  inflow:\n    type: Emitter\n    params: {" + emitter_params + "}\n"
         "  channel:\n    type: Boundary\n    params: {shape: open_channel, a: [0, 0, 0], b: [1.0, 0.2, 0.3]}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: inflow.emitters, boundaries: channel.boundaries}\n"
         "    params:\n      particle_radius: 0.01\n      domain_lower: [-0.2, -0.1, -0.1]\n"
         "      domain_upper: [1.2, 0.3, 0.6]\n      terminal: halfspace\n      terminal_point: [0.8, 0, 0]\n"
         "      terminal_normal: [1, 0, 0]\n      duration: " + std::to_string(duration) + "\n      fps: 10\n" + sim_extra +
         "outputs: [sim]\n";
}

TEST(SphNodes, InflowEmitsLayersAndTheTerminalBoundaryRemovesThem) {
  TempDir dir;
  // A 0.2 x 0.1 m inlet at 1 m/s: 10 x 5 particles per layer, a layer per 0.02 s.
  const auto report = run_graph(
      dir, channel_graph("kind: inflow, center: [0.04, 0.1, 0.06], direction: [1, 0, 0], width: 0.2, height: 0.1, speed: 1.0"));
  const double emitted = metric(report, "sim", "particles_emitted");
  const double removed = metric(report, "sim", "particles_removed");
  const double alive = metric(report, "sim", "particles_alive");
  const double lost = metric(report, "sim", "particles_lost");
  std::printf("[inflow] emitted %.0f, alive %.0f, removed %.0f, lost %.0f\n", emitted, alive, removed, lost);
  // Layers at t = 0, 0.02, ..., 1.0: 51 layers of 50.
  EXPECT_EQ(emitted, 51.0 * 50.0);
  EXPECT_GT(removed, 0.0);  // the front passes x = 0.8 m within the second
  EXPECT_EQ(emitted, alive + removed + lost);
  EXPECT_LT(lost, 0.01 * emitted);
}

TEST(SphNodes, AnInflowThatNeverStartsGivesEmptyFrames) {
  TempDir dir;
  const auto report = run_graph(dir, channel_graph("kind: inflow, center: [0.04, 0.1, 0.06], width: 0.2, height: 0.1, "
                                                   "speed: 1.0, start: 5.0"));
  EXPECT_EQ(metric(report, "sim", "particles_emitted"), 0.0);
  EXPECT_EQ(metric(report, "sim", "particles_alive"), 0.0);
}

TEST(SphNodes, ASingleParticleFallsFreely) {
  TempDir dir;
  // A block smaller than two spacings holds one lattice point.
  const auto report = run_graph(
      dir, channel_graph("kind: block, lower: [0.5, 0.095, 0.2], upper: [0.52, 0.115, 0.22]", "", 0.2));
  EXPECT_EQ(metric(report, "sim", "particles_emitted"), 1.0);
  EXPECT_EQ(metric(report, "sim", "particles_lost"), 0.0);
}

TEST(SphNodes, WaterIsNotEmittedInsideAnObstacle) {
  // A block filling a tank that holds a sphere: the samples inside the sphere
  // (and its shell) are left out and counted; nothing explodes out of the tank.
  TempDir dir;
  const auto report = run_graph(
      dir,
      "spillway: 1\nnodes:\n"
      "  water:\n    type: Emitter\n    params: {kind: block, lower: [0, 0, 0], upper: [0.2, 0.2, 0.2]}\n"
      "  tank:\n    type: Boundary\n    params: {shape: box_container, a: [0, 0, 0], b: [0.2, 0.2, 0.3]}\n"
      "  ball:\n    type: Boundary\n    inputs: {append: tank.boundaries}\n"
      "    params: {shape: sphere, a: [0.1, 0.1, 0.08], radius: 0.05}\n"
      "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters, boundaries: ball.boundaries}\n"
      "    params: {domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.3, 0.3, 0.5], duration: 0.5, fps: 10}\n"
      "outputs: [sim]\n");
  const double skipped = metric(report, "sim", "particles_skipped_in_solid");
  // Lattice points within 0.05 m of the centre: 4/3 pi (0.05/0.02)^3 ~ 65 of 1000.
  EXPECT_GT(skipped, 40.0);
  EXPECT_LT(skipped, 100.0);
  EXPECT_EQ(metric(report, "sim", "particles_emitted") + skipped, 1000.0);
  EXPECT_EQ(metric(report, "sim", "particles_lost"), 0.0);
  EXPECT_EQ(metric(report, "sim", "retries"), 0.0);
}

TEST(SphNodes, HighViscosityIsStableWithTheViscousStepBound) {
  // nu = 0.2 m^2/s (20x the default): explicit viscosity needs dt <= 0.125 d^2 / nu = 2.5e-4 s.
  TempDir dir;
  const auto report =
      run_graph(dir, channel_graph("kind: block, lower: [0.0, 0.0, 0.0], upper: [0.2, 0.2, 0.2]",
                                   "      viscosity: 0.2\n", 0.2));
  EXPECT_LE(metric(report, "sim", "dt_max"), 0.125 * 0.02 * 0.02 / 0.2 * (1 + 1e-9));
  EXPECT_EQ(metric(report, "sim", "retries"), 0.0);
  EXPECT_EQ(metric(report, "sim", "particles_lost"), 0.0);
  EXPECT_EQ(metric(report, "sim", "particles_alive"), 1000.0);
}

// DFSPH bounds the density error only where its solve converged: a run whose solves stop at
// max_iterations says so, with the errors reached; at the default cap the tank's never do.
TEST(SphNodes, DensitySolvesStoppedAtTheIterationCapAreReported) {
  TempDir capped;
  write_text(capped.path() / "g.yaml", tank_graph(0.2, 0.1, 0.0, "      max_iterations: 1\n", 0.2));
  const ProcessResult r =
      run_spillway({"run", "g.yaml", "--cache", "off", "--report", "report.json"}, capped.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("DFSPH's density solve stopped at max_iterations (1) in "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("raise max_iterations"), std::string::npos) << r.err;
  std::ifstream in(capped.path() / "report.json");
  const auto report = nlohmann::json::parse(in);
  EXPECT_GT(metric(report, "sim", "density_solves_at_cap"), 0.0);
  EXPECT_GE(metric(report, "sim", "density_error_particle_max"), metric(report, "sim", "density_error_max"));

  TempDir free;
  write_text(free.path() / "g.yaml", tank_graph(0.2, 0.1, 0.0, "", 0.2));
  const ProcessResult ok =
      run_spillway({"run", "g.yaml", "--cache", "off", "--report", "report.json"}, free.path(), false);
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_EQ(ok.err.find("stopped at max_iterations"), std::string::npos) << ok.err;
  std::ifstream in2(free.path() / "report.json");
  EXPECT_EQ(metric(nlohmann::json::parse(in2), "sim", "density_solves_at_cap"), 0.0);
}

TEST(SphNodes, ABlockEntirelyInsideAnObstacleIsAClearError) {
  TempDir dir;
  write_text(dir.path() / "g.yaml",
             "spillway: 1\nnodes:\n"
             "  water:\n    type: Emitter\n    params: {kind: block, lower: [0.4, 0.4, 0.4], upper: [0.6, 0.6, 0.6]}\n"
             "  rock:\n    type: Boundary\n    params: {shape: box, a: [0.2, 0.2, 0.2], b: [0.8, 0.8, 0.8]}\n"
             "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters, boundaries: rock.boundaries}\n"
             "    params: {domain_lower: [0, 0, 0], domain_upper: [1, 1, 1], duration: 0.1}\n"
             "outputs: [sim]\n");
  const ProcessResult r = run_spillway({"run", "g.yaml", "--cache", "off"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("emitter 0 (block): all 1000 of its particles lie inside a boundary's solid"), std::string::npos)
      << r.err;
}

TEST(SphNodes, FramesGoToHdf5PerFrameOrAsOneSequence) {
  TempDir dir;
  std::string graph = tank_graph(0.2, 0.1, 0.0, "", 0.3);
  graph.replace(graph.find("outputs: [write]"), std::string::npos,
                "  per_frame:\n    type: Writer\n    inputs: {value: sim.frames}\n    params: {path: \"out/f.{frame:04d}.h5\"}\n"
                "  whole:\n    type: Writer\n    inputs: {value: sim.frames}\n    params: {path: out/all.h5}\n"
                "outputs: [per_frame, whole]\n");
  run_graph(dir, graph);
  // Frame 3 alone, and the sequence, read back through the value loaders.
  const auto f3 = spillway::h5::File::open(dir.path() / "out/f.0003.h5");
  const auto frame = std::dynamic_pointer_cast<const spillway::Particles>(spillway::load_value("particles", f3));
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->size(), 500u);  // 0.2 x 0.2 x 0.1 m at spacing 0.02
  EXPECT_NEAR(frame->time(), 0.3, 1e-12);
  const auto all = spillway::h5::File::open(dir.path() / "out/all.h5");
  const auto seq = std::dynamic_pointer_cast<const spillway::ParticleFrames>(spillway::load_value("particle_frames", all));
  ASSERT_TRUE(seq);
  ASSERT_EQ(seq->size(), 4u);
  EXPECT_EQ(seq->fps(), 10.0);
  // Ids are stable: the same ids, in the same order, in every frame (no particle left).
  for (std::size_t k = 0; k < seq->size(); ++k) {
    ASSERT_EQ(seq->frame(k).size(), 500u);
    EXPECT_TRUE(std::equal(seq->frame(k).ids().begin(), seq->frame(k).ids().end(), frame->ids().begin()));
  }
}

TEST(SphNodes, ASceneWithoutBoundariesDoesNoBoundaryWork) {
  TempDir dir;
  const auto report = run_graph(
      dir, "spillway: 1\nnodes:\n  water:\n    type: Emitter\n    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}\n"
           "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters}\n"
           "    params: {domain_lower: [-1, -1, -5], domain_upper: [1, 1, 1], duration: 0.3}\noutputs: [sim]\n");
  EXPECT_EQ(metric(report, "sim", "boundary_particles"), 0.0);
  EXPECT_EQ(metric(report, "sim", "particles_alive"), 125.0);
}

ProcessResult run_failing(const TempDir& dir, const std::string& graph) {
  write_text(dir.path() / "g.yaml", graph);
  return run_spillway({"run", "g.yaml", "--cache", "off"}, dir.path(), false);
}

TEST(SphNodes, AnEmitterOutsideTheDomainIsAClearError) {
  TempDir dir;
  const ProcessResult r = run_failing(
      dir, channel_graph("kind: inflow, center: [5.0, 0.1, 0.06], width: 0.2, height: 0.1, speed: 1.0"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("emitter 0 (inflow): the inlet centre (5, 0.1, 0.06) is outside the solver's domain"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("widen domain_lower/domain_upper"), std::string::npos) << r.err;
}

TEST(SphNodes, AParticleCountOverTheMemoryBudgetIsRefusedBeforeAllocating) {
  TempDir dir;
  const ProcessResult r = run_failing(
      dir, channel_graph("kind: block, lower: [0, 0, 0], upper: [1.0, 0.2, 0.3]", "      memory_limit_mb: 10\n"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("MiB"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("over memory_limit_mb 10"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("raise particle_radius"), std::string::npos) << r.err;
}

TEST(SphNodes, AMeshThatIsMissingFailsAtLoadTime) {
  TempDir dir;
  write_text(dir.path() / "g.yaml",
             "spillway: 1\nnodes:\n  m:\n    type: MeshBoundary\n    params: {file: nowhere.obj}\noutputs: [m]\n");
  const ProcessResult r = run_spillway({"validate", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("g.yaml:5:20"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("input file 'nowhere.obj' not found"), std::string::npos) << r.err;
}

TEST(SphNodes, AnOpenMeshIsAClearErrorNamingTheFile) {
  TempDir dir;
  const fs::path mesh = spillway::testing::source_dir() / "tests/data/meshes/open_cube.obj";
  const ProcessResult r = run_failing(
      dir, "spillway: 1\nnodes:\n  water:\n    type: Emitter\n    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}\n"
           "  m:\n    type: MeshBoundary\n    params: {file: \"" + mesh.string() + "\"}\n"
           "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters, boundaries: m.boundaries}\n"
           "    params: {domain_lower: [-1, -1, -1], domain_upper: [2, 2, 2], duration: 0.1}\noutputs: [sim]\n");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("boundary 0 (mesh): mesh '" + mesh.string() + "'"), std::string::npos) << r.err;
}

// ---- Issue 13, item 4: scene mistakes diagnosed when the scene is built ----

/// A run that may fail: its exit code and stderr, and the report (null when none was written).
struct Outcome {
  ProcessResult process;
  nlohmann::json report;
};

Outcome run_outcome(const TempDir& dir, const std::string& graph, const std::vector<std::string>& extra = {}) {
  write_text(dir.path() / "g.yaml", graph);
  std::vector<std::string> args = {"run", "g.yaml", "--cache", "off", "--report", "report.json"};
  args.insert(args.end(), extra.begin(), extra.end());
  Outcome o{run_spillway(args, dir.path(), false), nullptr};
  std::ifstream in(dir.path() / "report.json");
  if (in) o.report = nlohmann::json::parse(in, nullptr, false);
  return o;
}

/// Whether a warning of the report holds every one of `parts`.
bool has_warning(const nlohmann::json& report, const std::vector<std::string>& parts) {
  if (!report.is_object() || !report.contains("warnings")) return false;
  for (const auto& w : report["warnings"]) {
    const std::string text = w.get<std::string>();
    bool all = true;
    for (const auto& p : parts) all = all && text.find(p) != std::string::npos;
    if (all) return true;
  }
  return false;
}

/// A box container [0, 0.4] x [0, 0.2] x [0, 0.3] holding the emitters `emitters` (YAML nodes named
/// water, or water and more2 chained into `last`), d = 0.02 m on the container's lattice.
std::string tank_with(const std::string& emitters, const std::string& last = "water",
                      const std::string& sim_extra = "", double duration = 0.2) {
  return "spillway: 1\nnodes:\n" + emitters +
         "  tank:\n    type: Boundary\n    params: {shape: box_container, a: [0, 0, 0], b: [0.4, 0.2, 0.3]}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: " + last + ".emitters, boundaries: tank.boundaries}\n"
         "    params:\n      particle_radius: 0.01\n      domain_lower: [-0.5, -0.1, -0.6]\n"
         "      domain_upper: [0.5, 0.3, 0.5]\n      duration: " + std::to_string(duration) + "\n      fps: 10\n" +
         sim_extra + "outputs: [sim]\n";
}

TEST(SphNodes, ABlockReachingThroughItsContainersWallIsTrimmedWithAWarning) {
  // x from -0.1: 15 lattice columns (x = -0.09 ... 0.19), the 5 at x < 0 outside the tank (two in the
  // wall's shell, three beyond it, which used to fall outside the tank and end the run as a blow-up).
  TempDir dir;
  const Outcome o = run_outcome(dir, tank_with("  water:\n    type: Emitter\n"
                                               "    params: {kind: block, lower: [-0.1, 0, 0], upper: [0.2, 0.2, 0.1]}\n"));
  ASSERT_EQ(o.process.exit_code, 0) << o.process.err;
  EXPECT_EQ(metric(o.report, "sim", "particles_skipped_outside_container"), 5.0 * 10 * 5);
  EXPECT_EQ(metric(o.report, "sim", "particles_skipped_in_solid"), 0.0);
  EXPECT_EQ(metric(o.report, "sim", "particles_emitted"), 10.0 * 10 * 5);
  EXPECT_EQ(metric(o.report, "sim", "particles_lost"), 0.0);
  EXPECT_TRUE(has_warning(o.report, {"emitter 0 (block)", "boundary 0 (box_container)", "250 of its 750",
                                     "move the block inside the container"}))
      << o.process.err;
  EXPECT_NE(o.process.err.find("emitter 0 (block)"), std::string::npos) << o.process.err;
}

TEST(SphNodes, ABlockInFreeAirBesideAContainerIsKept) {
  // Nowhere inside the tank (x < 0, beside its wall): free-falling water, as a scene may want; nothing is left out.
  TempDir dir;
  const Outcome o = run_outcome(dir, tank_with("  water:\n    type: Emitter\n"
                                               "    params: {kind: block, lower: [-0.3, 0, 0.2], upper: [-0.1, 0.2, 0.3]}\n",
                                               "water", "", 0.1));
  ASSERT_EQ(o.process.exit_code, 0) << o.process.err;
  EXPECT_EQ(metric(o.report, "sim", "particles_skipped_outside_container"), 0.0);
  EXPECT_EQ(metric(o.report, "sim", "particles_emitted"), 10.0 * 10 * 5);
  EXPECT_FALSE(has_warning(o.report, {"outside"})) << o.process.err;
}

TEST(SphNodes, AnInletWiderThanItsPipeIsTrimmedWithAWarning) {
  // A disk inlet of radius 0.1 m in a pipe of radius 0.06 m: of its 80 points (d = 0.02 m) the 48 farther
  // than 0.06 m from the axis lie in or behind the pipe's wall and are left out of every layer.
  TempDir dir;
  const Outcome o = run_outcome(
      dir, "spillway: 1\nnodes:\n"
           "  inflow:\n    type: Emitter\n    params: {kind: inflow, shape: disk, center: [0.02, 0, 0], "
           "direction: [1, 0, 0], radius: 0.1, speed: 1.0}\n"
           "  pipe:\n    type: Boundary\n    params: {shape: pipe, a: [0, 0, 0], b: [1, 0, 0], radius: 0.06}\n"
           "  sim:\n    type: SPHSolver\n    inputs: {emitters: inflow.emitters, boundaries: pipe.boundaries}\n"
           "    params: {particle_radius: 0.01, domain_lower: [-0.2, -0.3, -0.3], domain_upper: [1.2, 0.3, 0.3], "
           "duration: 0.1, fps: 10}\n"
           "outputs: [sim]\n");
  ASSERT_EQ(o.process.exit_code, 0) << o.process.err;
  // Layers at t = 0, 0.02, ..., 0.1.
  EXPECT_EQ(metric(o.report, "sim", "particles_emitted"), 6.0 * 32);
  EXPECT_EQ(metric(o.report, "sim", "particles_skipped_outside_container"), 6.0 * 48);
  EXPECT_TRUE(has_warning(o.report, {"emitter 0 (inflow)", "boundary 0 (pipe)", "48 of its 80", "inside the container"}))
      << o.process.err;
}

TEST(SphNodes, OverlappingBlocksFillTheirUnionOnceAndSaySo) {
  // An L of water from two blocks: a column (5 x 10 x 10) and a floor layer (20 x 10 x 3) sharing
  // 5 x 10 x 3 lattice points, which the later block leaves out (they would be coincident particles).
  TempDir dir;
  const Outcome o = run_outcome(
      dir,
      tank_with("  water:\n    type: Emitter\n    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.2, 0.2]}\n"
                "  floor:\n    type: Emitter\n    inputs: {append: water.emitters}\n"
                "    params: {kind: block, lower: [0, 0, 0], upper: [0.4, 0.2, 0.06]}\n",
                "floor", "", 0.3));
  ASSERT_EQ(o.process.exit_code, 0) << o.process.err;
  EXPECT_EQ(metric(o.report, "sim", "particles_skipped_overlapping"), 150.0);
  EXPECT_EQ(metric(o.report, "sim", "particles_emitted"), 500.0 + 600.0 - 150.0);
  EXPECT_EQ(metric(o.report, "sim", "particles_lost"), 0.0);
  EXPECT_LT(metric(o.report, "sim", "density_error_particle_max"), 0.1);
  EXPECT_TRUE(has_warning(o.report, {"emitter 1 (block)", "emitter 0 (block)", "150 of its 600"})) << o.process.err;
}

TEST(SphNodes, AFastWcsphInflowWarnsAboutItsMachNumber) {
  // 20 m/s at the default speed of sound c = 10 x expected_max_speed = 50 m/s: Mach 0.4, about 16%
  // compression; said when the scene is built, and measured over the frames.
  const std::string inflow = "kind: inflow, center: [0.04, 0.1, 0.04], width: 0.1, height: 0.06, speed: 20";
  TempDir fast;
  const Outcome o = run_outcome(fast, channel_graph(inflow, "      method: wcsph\n", 0.05));
  ASSERT_EQ(o.process.exit_code, 0) << o.process.err;
  EXPECT_TRUE(has_warning(o.report, {"emitter 0 (inflow)", "speed 20 m/s", "expected_max_speed (5 m/s)",
                                     "speed of sound 50 m/s", "Mach 0.4", "speed_of_sound"}))
      << o.process.err;
  EXPECT_GE(metric(o.report, "sim", "speed_max"), 20.0 * (1 - 1e-6));
  EXPECT_GE(metric(o.report, "sim", "mach_max"), 0.4 * (1 - 1e-6));
  EXPECT_TRUE(has_warning(o.report, {"fastest particle", "Mach", "expected_max_speed"})) << o.process.err;
  // With room for the inflow: c = 250 m/s, Mach 0.08; no warning.
  TempDir ok;
  const Outcome q = run_outcome(ok, channel_graph(inflow, "      method: wcsph\n      expected_max_speed: 25\n", 0.05));
  ASSERT_EQ(q.process.exit_code, 0) << q.process.err;
  EXPECT_FALSE(has_warning(q.report, {"expected_max_speed"})) << q.process.err;
  EXPECT_LT(metric(q.report, "sim", "mach_max"), 0.1);
}

TEST(SphNodes, TheSpeedMetricsOfASlowSceneAreQuiet) {
  TempDir dir;
  const auto report = run_graph(dir, tank_graph(0.2, 0.1, 0.0, "", 0.2));
  EXPECT_LT(metric(report, "sim", "speed_max"), 1.0);  // water settling in a 0.1 m deep tank
  EXPECT_FALSE(has_warning(report, {"expected_max_speed"}));
}

/// The coarse dam break (graphs/validation/dam_break.yaml at r = 0.005 m, 1,200 particles) with `jitter`.
Outcome dam_break(const TempDir& dir, double jitter, double duration) {
  const fs::path v = spillway::testing::source_dir() / "graphs" / "validation";
  fs::copy_file(v / "dam_break.yaml", dir.path() / "dam_break.yaml", fs::copy_options::overwrite_existing);
  fs::copy_file(v / "martin_moyce_1952.csv", dir.path() / "martin_moyce_1952.csv",
                fs::copy_options::overwrite_existing);
  std::vector<std::string> args = {"run", "dam_break.yaml", "--cache", "off", "--report", "report.json",
                                   "--set", "sim.particle_radius=0.005", "--set", "front.particle_radius=0.005",
                                   "--set", "column.jitter=" + std::to_string(jitter),
                                   "--set", "sim.duration=" + std::to_string(duration)};
  // Short: the solver alone; else the surge front only (not the column height, which needs 0.75 s).
  if (duration < 0.2) {
    args.insert(args.end(), {"--target", "sim"});
  } else {
    args.insert(args.end(), {"--target", "front", "--set", "front.compare_height=false"});
  }
  Outcome o{run_spillway(args, dir.path(), false), nullptr};
  std::ifstream in(dir.path() / "report.json");
  if (in) o.report = nlohmann::json::parse(in, nullptr, false);
  return o;
}

TEST(SphNodes, AJitteredDamBreakStartsQuietlyAndKeepsItsFront) {
  // jitter 0.3 (the most allowed) used to start the column with particles 0.4 d apart, which the first
  // pressure solve blew apart at about J d / dt (5 m/s in the first 5 ms, front error 110%). Bounds set
  // before the fix: under 0.3 m/s in the first 5 ms (free fall alone gives g t = 0.05 m/s), and a front
  // error within 3 points of the unjittered column's.
  TempDir start;
  const Outcome first = dam_break(start, 0.3, 0.005);
  ASSERT_EQ(first.process.exit_code, 0) << first.process.err;
  const double v_start = metric(first.report, "sim", "speed_max");
  TempDir plain_dir, jittered_dir;
  const Outcome plain = dam_break(plain_dir, 0.0, 0.26);
  const Outcome jittered = dam_break(jittered_dir, 0.3, 0.26);
  ASSERT_EQ(plain.process.exit_code, 0) << plain.process.err;
  ASSERT_EQ(jittered.process.exit_code, 0) << jittered.process.err;
  const double rms0 = metric(plain.report, "front", "rms_error");
  const double rms = metric(jittered.report, "front", "rms_error");
  std::printf("[jitter 0.3] max speed in the first 5 ms %.3f m/s; front error %.1f%% (unjittered %.1f%%)\n", v_start,
              100 * rms, 100 * rms0);
  EXPECT_LT(v_start, 0.3);
  EXPECT_LT(rms, rms0 + 0.03);
  EXPECT_EQ(metric(jittered.report, "sim", "particles_emitted"), 1200.0);
}

}  // namespace
