// The dam-break validation (Martin and Moyce 1952) as a user runs it: the real
// graphs/validation/dam_break.yaml and its reference CSV, copied to a temporary
// folder, run by the real spillway program at a coarse resolution
// (r = 0.005 m, a = 0.1 m: 1,200 particles). docs/validation.md has the
// full-resolution figures and the error-against-run-time study
// (tools/validation_study.sh, not part of the test suite).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::testing::ProcessResult;
using spillway::testing::run_spillway;
using spillway::testing::source_dir;
using spillway::testing::TempDir;
using spillway::testing::write_text;

constexpr double kCoarseRadius = 0.005;
/// The a-priori bound on the coarse dam break's RMS front error (a fraction of
/// Z), set before the first coarse run; the first run measured 4.4% (DFSPH, cfl 0.4).
constexpr double kCoarseBound = 0.15;

/// A temporary folder holding the validation graph and its reference data.
void copy_validation_files(const TempDir& dir) {
  const fs::path v = source_dir() / "graphs" / "validation";
  fs::copy_file(v / "dam_break.yaml", dir / "dam_break.yaml");
  fs::copy_file(v / "martin_moyce_1952.csv", dir / "martin_moyce_1952.csv");
}

std::vector<std::string> coarse() {
  const std::string r = std::to_string(kCoarseRadius);
  return {"--set", "sim.particle_radius=" + r, "--set", "front.particle_radius=" + r};
}

ProcessResult run_dam_break(const TempDir& dir, std::vector<std::string> extra) {
  std::vector<std::string> args = {"run", "dam_break.yaml", "--cache", "off", "--report", "report.json"};
  const auto c = coarse();
  args.insert(args.end(), c.begin(), c.end());
  args.insert(args.end(), extra.begin(), extra.end());
  return run_spillway(args, dir.path(), false);
}

double metric(const nlohmann::json& report, const std::string& node, const std::string& name) {
  for (const auto& n : report["nodes"]) {
    if (n["name"] == node) return n["metrics"].at(name)["last"].get<double>();
  }
  ADD_FAILURE() << "no node " << node;
  return NAN;
}

TEST(SphValidation, CoarseDamBreakFrontFollowsMartinAndMoyce) {
  TempDir dir;
  copy_validation_files(dir);
  const ProcessResult r = run_dam_break(dir, {});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir / "report.json");
  const auto report = nlohmann::json::parse(in);
  const double rms = metric(report, "front", "rms_error");
  std::printf("[dam break r = %.4f] RMS front error %.2f%% of Z, max %.2f%%, %g points, Z_final %.3f\n", kCoarseRadius,
              100 * rms, 100 * metric(report, "front", "max_error"), metric(report, "front", "points"),
              metric(report, "front", "Z_final"));
  EXPECT_LT(rms, kCoarseBound);
  // T = 0.41 ... 3.11 of Table 2 (3.33 is past t_max_T = 3.3).
  EXPECT_EQ(metric(report, "front", "points"), 14.0);
  EXPECT_EQ(metric(report, "sim", "particles_lost"), 0.0);
  // The table written by the graph: a header and one row per reference point.
  const std::string csv = spillway::testing::read_text(dir / "out/dam_break/front.csv");
  EXPECT_EQ(csv.rfind("T,Z_reference,Z_simulated\n", 0), 0u) << csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 15) << csv;
  EXPECT_TRUE(fs::is_regular_file(dir / "out/dam_break/trajectory.csv"));
}

TEST(SphValidation, AReferenceWithoutTheFrontSeriesIsAClearError) {
  TempDir dir;
  copy_validation_files(dir);
  write_text(dir / "heights.csv", "# only Table 6\nseries,T,value\nheight,0.56,0.94\nheight,0.77,0.89\n");
  const ProcessResult r = run_dam_break(dir, {"--set", "front.reference=heights.csv", "--set", "sim.duration=0.24"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("heights.csv: no rows of series 'front' (series found: height)"), std::string::npos) << r.err;
}

TEST(SphValidation, AMalformedReferenceLineIsNamed) {
  TempDir dir;
  copy_validation_files(dir);
  write_text(dir / "bad.csv", "# a comment\nseries,T,value\nfront,0.41,1.11\nfront,zero,1.22\n");
  const ProcessResult r = run_dam_break(dir, {"--set", "front.reference=bad.csv", "--set", "sim.duration=0.24"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.csv:4: T and value must be finite numbers ('front,zero,1.22')"), std::string::npos) << r.err;
}

TEST(SphValidation, ASimulationThatStopsBeforeTMaxIsAClearError) {
  TempDir dir;
  copy_validation_files(dir);
  const ProcessResult r = run_dam_break(dir, {"--set", "sim.duration=0.1"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("the frames end at t = 0.1 s"), std::string::npos) << r.err;
  // T = 3.3 at a = 0.1 m is t = 3.3 / sqrt(2 * 9.81 / 0.1) = 0.2356 s.
  EXPECT_NE(r.err.find("simulate until at least t = 0.235594 s"), std::string::npos) << r.err;
}

/// The CFL sweep on the coarse dam break, through `spillway sweep`: cfl 0.1, 0.4 and 1.0.
/// At viscosity 1e-3 m^2/s, so that the CFL bounds DFSPH's step (at the graph's 0.01 and
/// r = 0.005 the viscous bound 0.125 d^2 / nu = 1.25 ms is smaller than the CFL step from
/// cfl 0.4 up, and cfl 0.4 and 1.0 take the same 251 steps). DFSPH must complete at every
/// cfl, take fewer steps as cfl grows, lose nothing and keep the front within the coarse
/// bound. WCSPH must either complete with its step bounded by the acoustic CFL
/// (dt <= cfl * 2r / c, c = sound_speed_factor x expected_max_speed = 50 m/s), or stop
/// with the solver's blow-up diagnosis; the test prints which.
TEST(SphValidation, CflSweepDfsphStaysStableWcsphShrinksItsStep) {
  TempDir dir;
  copy_validation_files(dir);
  std::vector<std::string> args = {"sweep", "dam_break.yaml", "--cache", "off", "--quiet", "--target", "front",
                                   "--set", "sim.viscosity=0.001", "--vary", "sim.method=dfsph,wcsph",
                                   "--vary", "sim.cfl=0.1,0.4,1.0", "--out", "cfl"};
  const auto c = coarse();
  args.insert(args.end(), c.begin(), c.end());
  const ProcessResult r = run_spillway(args, dir.path(), false);
  ASSERT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.err;
  std::ifstream in(dir / "cfl.json");
  const auto sweep = nlohmann::json::parse(in);
  ASSERT_EQ(sweep["rows"].size(), 6u);
  const double c_sound = 10.0 * 5.0;
  const double d = 2.0 * kCoarseRadius;
  std::vector<double> dfsph_steps;
  for (const auto& row : sweep["rows"]) {
    const std::string method = row["params"]["sim.method"].get<std::string>();
    const double cfl = row["params"]["sim.cfl"].get<double>();
    const std::string status = row["status"].get<std::string>();
    if (status != "ok") {
      const std::string error = row["error"].is_string() ? row["error"].get<std::string>() : "";
      std::printf("[cfl %.1f %s] failed: %s\n", cfl, method.c_str(), error.c_str());
      EXPECT_EQ(method, "wcsph") << "DFSPH failed at cfl " << cfl << ": " << error;
      // The solver's diagnosis of a blow-up (solver.cpp), passed on by the node.
      EXPECT_NE(error.find("what to change"), std::string::npos) << error;
      EXPECT_NE(error.find("no frame past the blow-up is output"), std::string::npos) << error;
      continue;
    }
    const auto& sim = row["nodes"]["sim"]["metrics"];
    const auto& front = row["nodes"]["front"]["metrics"];
    const double dt_max = sim["dt_max"].get<double>();
    const double rms = front["rms_error"].get<double>();
    std::printf("[cfl %.1f %s] ok: %g steps, dt_max %.3g s (acoustic bound %.3g s), lost %g, RMS front error %.2f%%\n",
                cfl, method.c_str(), sim["steps"].get<double>(), dt_max, cfl * d / c_sound,
                sim["particles_lost"].get<double>(), 100 * rms);
    EXPECT_EQ(sim["particles_lost"].get<double>(), 0.0) << method << " cfl " << cfl;
    if (method == "dfsph") {
      EXPECT_LT(rms, kCoarseBound) << "cfl " << cfl;
      dfsph_steps.push_back(sim["steps"].get<double>());
    } else {
      EXPECT_LE(dt_max, cfl * d / c_sound * (1.0 + 1e-9)) << "cfl " << cfl;
    }
  }
  // Rows in grid order: cfl 0.1, 0.4, 1.0.
  ASSERT_EQ(dfsph_steps.size(), 3u);
  EXPECT_GT(dfsph_steps[0], dfsph_steps[1]);
  EXPECT_GT(dfsph_steps[1], dfsph_steps[2]);
}

}  // namespace

namespace {

TEST(SphValidation, HydrostaticGraphAtACoarseResolution) {
  // graphs/validation/hydrostatic.yaml itself, at r = 0.02 m (1,000 particles):
  // the floor gauge against rho0 g H within the a-priori 10% used for coarse tanks
  // (docs/validation.md: 4.2% here, 1.9% at the graph's r = 0.01).
  TempDir dir;
  fs::copy_file(source_dir() / "graphs" / "validation" / "hydrostatic.yaml", dir.path() / "hydrostatic.yaml");
  const ProcessResult r = run_spillway({"run", "hydrostatic.yaml", "--cache", "off", "--report", "report.json",
                                        "--set", "sim.particle_radius=0.02", "--target", "sim"},
                                       dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir.path() / "report.json");
  const auto report = nlohmann::json::parse(in);
  EXPECT_LT(metric(report, "sim", "gauge_error"), 0.10);
  EXPECT_EQ(metric(report, "sim", "particles_alive"), 1000.0);
  EXPECT_EQ(metric(report, "sim", "particles_lost"), 0.0);
}

}  // namespace
