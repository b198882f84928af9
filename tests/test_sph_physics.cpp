// The SPH stage's physics as a user meets it (issue 13): the wall pressure of
// water at rest, the compression the frames actually carry, the viscosity the
// time step cannot follow. Real YAML graphs, the real program, real HDF5 frames,
// and every figure recomputed from the files the graph wrote.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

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

/// A 0.2 m square tank filled 0.2 m deep (1,000 particles at r = 0.01 m), every
/// frame written as HDF5; `sim` holds extra SPHSolver parameter lines.
std::string tank_graph(const std::string& sim, double duration) {
  return "spillway: 1\nnodes:\n"
         "  water:\n    type: Emitter\n    params: {kind: block, lower: [0, 0, 0], upper: [0.2, 0.2, 0.2]}\n"
         "  tank:\n    type: Boundary\n    params: {shape: box_container, a: [0, 0, 0], b: [0.2, 0.2, 0.3]}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters, boundaries: tank.boundaries}\n"
         "    params:\n      particle_radius: 0.01\n"
         "      domain_lower: [-0.1, -0.1, -0.1]\n      domain_upper: [0.3, 0.3, 0.5]\n"
         "      duration: " + std::to_string(duration) + "\n      fps: 10\n      settle_time: 0.3\n" + sim +
         "  write:\n    type: Writer\n    inputs: {value: sim.frames}\n    params: {path: \"out/f.{frame:04d}.h5\"}\n"
         "outputs: [write]\n";
}

nlohmann::json run_graph(const TempDir& dir, const std::string& graph, ProcessResult* out = nullptr) {
  write_text(dir.path() / "g.yaml", graph);
  const ProcessResult r = run_spillway({"run", "g.yaml", "--cache", "off", "--report", "report.json"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (out) *out = r;
  std::ifstream in(dir.path() / "report.json");
  return nlohmann::json::parse(in);
}

using spillway::testing::metric;

std::shared_ptr<const spillway::Particles> read_frame(const TempDir& dir, int k) {
  char name[32];
  std::snprintf(name, sizeof name, "out/f.%04d.h5", k);
  const auto file = spillway::h5::File::open(dir.path() / name);
  return std::dynamic_pointer_cast<const spillway::Particles>(spillway::load_value("particles", file));
}

/// Per particle: max(rho / rho0 - 1, 0) from a frame's densities.
std::vector<double> compression(const spillway::Particles& f) {
  std::vector<double> out;
  for (const float rho : f.density()) out.push_back(std::max(static_cast<double>(rho) / 1000.0 - 1.0, 0.0));
  return out;
}

// WCSPH's pressure is its equation of state applied to the density, so a floor
// that lets the bottom layer crowd against it shows as pressure there. Under
// Akinci's single wall term that layer read +76% (3,330 Pa against 1,890) in
// this tank; with the wall pressure extrapolated from the fluid (Adami et al.
// 2012) it reads its hydrostatic pressure. The bound, 10%, is the issue's.
TEST(SphPhysics, WcsphFloorLayerReadsItsHydrostaticPressure) {
  TempDir dir;
  // c = 10 x 2 m/s = 20 m/s: ten times sqrt(2 g H) = 2 m/s, the fastest speed water falling H reaches.
  run_graph(dir, tank_graph("      method: wcsph\n      expected_max_speed: 2.0\n", 1.0));
  const double c = 20.0, rho0 = 1000.0, B = rho0 * c * c / 7.0, g = 9.81, r = 0.01;
  double ratio_sum = 0.0;
  int frames = 0;
  for (int k = 8; k <= 10; ++k) {  // t = 0.8, 0.9, 1.0 s: after the damped start (0.3 s)
    const auto f = read_frame(dir, k);
    ASSERT_TRUE(f);
    double z_min = 1e9, z_max = -1e9;
    for (std::size_t i = 0; i < f->size(); ++i) {
      z_min = std::min(z_min, f->absolute_position(i)[2]);
      z_max = std::max(z_max, f->absolute_position(i)[2]);
    }
    const double H = z_max + r;  // the free surface: the top layer's centres plus a radius
    // The bottom layer away from the side walls (two spacings in), its mean pressure from the equation of state.
    double p_sum = 0.0, z_sum = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < f->size(); ++i) {
      const auto x = f->absolute_position(i);
      if (x[2] > z_min + r || x[0] < 0.04 || x[0] > 0.16 || x[1] < 0.04 || x[1] > 0.16) continue;
      p_sum += B * (std::pow(static_cast<double>(f->density()[i]) / rho0, 7.0) - 1.0);
      z_sum += x[2];
      ++n;
    }
    ASSERT_GT(n, 20) << "frame " << k;
    const double expected = rho0 * g * (H - z_sum / n);
    ratio_sum += (p_sum / n) / expected;
    ++frames;
    std::printf("[wcsph tank] frame %d: bottom layer %.0f Pa against rho0 g (H - z) = %.0f Pa\n", k, p_sum / n,
                expected);
  }
  EXPECT_NEAR(ratio_sum / frames, 1.0, 0.10);
}

// The compression the SPHSolver reports is the frames': recomputed here from the
// HDF5 files, it matches the metrics; a solve held to one iteration against a
// tolerance of 0.005% leaves the water more compressed than that, and the run says so.
TEST(SphPhysics, CompressionIsReportedAsTheFramesCarryItAndWarnedPastTheTolerance) {
  TempDir dir;
  ProcessResult r;
  const auto report = run_graph(dir, tank_graph("      max_iterations: 1\n      density_tolerance: 0.005\n", 0.5), &r);
  double worst = 0.0, mean_sum = 0.0, mean_max = 0.0;
  for (int k = 0; k <= 5; ++k) {
    const auto f = read_frame(dir, k);
    ASSERT_TRUE(f);
    const auto e = compression(*f);
    double sum = 0.0;
    for (const double x : e) {
      sum += x;
      worst = std::max(worst, x);
    }
    mean_sum += sum / e.size();
    mean_max = std::max(mean_max, sum / e.size());
  }
  EXPECT_NEAR(metric(report, "sim", "frame_density_error_particle_max"), worst, 1e-9);
  EXPECT_NEAR(metric(report, "sim", "frame_density_error_mean"), mean_sum / 6.0, 1e-9);
  EXPECT_NEAR(metric(report, "sim", "frame_density_error_mean_max"), mean_max, 1e-9);
  // The steps' own measure (densities recomputed after every step) is at least the frames' worst.
  EXPECT_GE(metric(report, "sim", "density_error_particle_max"), worst * (1 - 1e-6));
  ASSERT_GT(metric(report, "sim", "density_error_mean"), 2.0 * 0.00005) << "the capped solve should compress";
  EXPECT_NE(r.err.find("more compressed than DFSPH's density_tolerance"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("lower cfl or dt_max"), std::string::npos) << r.err;
}

// At the defaults the same tank stays within the tolerance, and says nothing.
TEST(SphPhysics, TheDefaultsKeepTheTankWithinTheTolerance) {
  TempDir dir;
  ProcessResult r;
  const auto report = run_graph(dir, tank_graph("", 0.5), &r);
  EXPECT_LE(metric(report, "sim", "density_error_mean"), 0.0005);
  EXPECT_LE(metric(report, "sim", "density_error_particle_max"), 0.05);
  EXPECT_EQ(r.err.find("compressed"), std::string::npos) << r.err;
}

// The explicit viscosity needs dt <= 0.125 d^2 / nu. At r = 5 mm, nu = 20 m^2/s
// bounds the step at 6.25e-7 s, under the default dt_min of 1e-6 s: before, dt
// was clamped up to dt_min and the run blew up with advice to raise the viscosity.
TEST(SphPhysics, AViscosityTheStepCannotFollowIsRefusedAtLoadTime) {
  TempDir dir;
  std::string graph = tank_graph("      viscosity: 20\n", 0.2);
  graph.replace(graph.find("particle_radius: 0.01"), 21, "particle_radius: 0.005");
  write_text(dir.path() / "g.yaml", graph);
  const ProcessResult r = run_spillway({"validate", "g.yaml"}, dir.path(), false);
  EXPECT_NE(r.exit_code, 0);
  for (const char* part : {"g.yaml:", "sim", "viscosity", "dt_min", "6.2498", "lower viscosity below 12.5"}) {
    EXPECT_NE(r.err.find(part), std::string::npos) << part << "\n" << r.err;
  }
  EXPECT_EQ(r.err.find("raise the viscosity"), std::string::npos) << r.err;
}

}  // namespace
