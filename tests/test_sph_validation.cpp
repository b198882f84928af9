// The dam-break validation (Martin and Moyce 1952) as a user runs it: the real
// graphs/validation/dam_break.yaml and its reference CSV, copied to a temporary
// folder, run by the real spillway program at a coarse resolution
// (r = 0.005 m, a = 0.1 m: 1,200 particles): the surge front (Table 2), the
// residual column height at the wall (Table 6) and the start delay of the
// comparison (SurgeFront, nodes/sph/validation_node.cpp). docs/validation.md has the
// full-resolution figures and the error-against-run-time study
// (tools/validation_study.sh, not part of the test suite).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "report_util.hpp"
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
/// Z), set before the first coarse run; the first run measured 4.4% (DFSPH, cfl 0.4, nu = 0.01 m^2/s);
/// at water's viscosity (the physical model, issue 13) and zero delay 13.3%.
constexpr double kCoarseBound = 0.15;
/// The a-priori bound on the coarse dam break's RMS error of the residual column
/// height (a fraction of H), 25%, set before the first coarse run of the height
/// series; that run measured 6.4% (DFSPH, cfl 0.4, viscosity 0.01 m^2/s), and 11.4%
/// with the solver's physical viscosity model (nu = 1e-6 m^2/s). Coarse: at r = 5 mm the
/// residual layer at Table 6's last point (eta = 0.012 m at a = 0.1 m) is about
/// one particle diameter.
constexpr double kCoarseHeightBound = 0.25;
/// A duration that covers Table 6: its last point, T = t sqrt(g / a) = 7.40, is
/// t = 0.747 s at a = 0.1 m. Set here so the tests do not hang on the graph's own.
const std::string kHeightDuration = "sim.duration=0.76";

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

/// `cache`: "off", or "auto" for a test that runs the graph again with only the SurgeFront's
/// parameters changed (the solver's frames then come from the cache in `dir`).
ProcessResult run_dam_break(const TempDir& dir, std::vector<std::string> extra, const std::string& cache = "off") {
  std::vector<std::string> args = {"run", "dam_break.yaml", "--cache", cache, "--report", "report.json"};
  const auto c = coarse();
  args.insert(args.end(), c.begin(), c.end());
  args.insert(args.end(), extra.begin(), extra.end());
  return run_spillway(args, dir.path(), false);
}

using spillway::testing::metric;

nlohmann::json read_report(const TempDir& dir) {
  std::ifstream in(dir / "report.json");
  return nlohmann::json::parse(in);
}

bool has_metric(const nlohmann::json& report, const std::string& node, const std::string& name) {
  for (const auto& n : report["nodes"]) {
    if (n["name"] == node) return n.contains("metrics") && n["metrics"].contains(name);
  }
  return false;
}

/// A CSV of numbers written by the graph's Writer: column name -> values.
std::map<std::string, std::vector<double>> read_csv(const fs::path& file) {
  std::istringstream in(spillway::testing::read_text(file));
  std::string line, field;
  std::getline(in, line);
  std::vector<std::string> names;
  for (std::istringstream h(line); std::getline(h, field, ',');) names.push_back(field);
  std::map<std::string, std::vector<double>> out;
  for (const auto& n : names) out[n];
  while (std::getline(in, line)) {
    std::istringstream row(line);
    for (std::size_t k = 0; k < names.size() && std::getline(row, field, ','); ++k) out[names[k]].push_back(std::stod(field));
  }
  return out;
}

/// The value of `v` at time `t`, linear between the rows of `t_col`, clamped at both ends.
double interpolate(const std::vector<double>& t_col, const std::vector<double>& v, double t) {
  if (t <= t_col.front()) return v.front();
  if (t >= t_col.back()) return v.back();
  const auto j = static_cast<std::size_t>(std::lower_bound(t_col.begin(), t_col.end(), t) - t_col.begin());
  const double w = (t - t_col[j - 1]) / (t_col[j] - t_col[j - 1]);
  return (1.0 - w) * v[j - 1] + w * v[j];
}

std::string full_precision(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

TEST(SphValidation, CoarseDamBreakFrontFollowsMartinAndMoyce) {
  TempDir dir;
  copy_validation_files(dir);
  // At zero delay (the graph's start_delay is the front's fit; the delay is tested below).
  const ProcessResult r = run_dam_break(dir, {"--set", kHeightDuration, "--set", "front.start_delay=0"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = read_report(dir);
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

  // The residual column height (Table 6), in the same run: all 17 points, T = 0.56 ... 7.40.
  const double height_rms = metric(report, "front", "height_rms_error");
  std::printf("[dam break r = %.4f] RMS height error %.2f%% of H, max %.2f%%, %g points, H_final %.3f\n", kCoarseRadius,
              100 * height_rms, 100 * metric(report, "front", "height_max_error"),
              metric(report, "front", "height_points"), metric(report, "front", "H_final"));
  EXPECT_LT(height_rms, kCoarseHeightBound);
  EXPECT_EQ(metric(report, "front", "height_points"), 17.0);
  const auto height = read_csv(dir / "out/dam_break/height.csv");
  ASSERT_EQ(height.count("H_simulated"), 1u);
  ASSERT_EQ(height.at("T").size(), 17u);
  EXPECT_EQ(height.at("T").front(), 0.56);
  EXPECT_EQ(height.at("T").back(), 7.40);
  // The column falls from its initial height: H = 1 at release, and the simulated H decreases
  // through Table 6 as the measured one does (from 0.94 to 0.06) without reaching the floor.
  const auto trajectory = read_csv(dir / "out/dam_break/trajectory.csv");
  ASSERT_EQ(trajectory.count("T_height"), 1u);
  ASSERT_EQ(trajectory.count("H"), 1u);
  EXPECT_NEAR(trajectory.at("H").front(), 1.0, 1e-6);
  const auto& H_sim = height.at("H_simulated");
  EXPECT_GT(H_sim.front(), 0.8);
  EXPECT_LT(H_sim.back(), 0.2);
  EXPECT_GT(H_sim.back(), 0.0);
  // start_delay 0: the metrics at the delay given are those at zero delay, and the best delay
  // found is no worse than zero delay.
  EXPECT_EQ(metric(report, "front", "rms_error_zero_delay"), rms);
  EXPECT_EQ(metric(report, "front", "height_rms_error_zero_delay"), height_rms);
  EXPECT_LE(metric(report, "front", "rms_error_at_best_delay"), rms);
}

/// start_delay shifts the simulation later: the reference at time t is compared with the simulation at
/// t - start_delay (the trajectory interpolated there; before the first frame, the initial state).
/// Checked against the graph's own trajectory.csv, at front_best_delay (which must reproduce the metric
/// reported at the best delay) and at 0.1 s (past the first reference times: the initial state).
TEST(SphValidation, CoarseDamBreakStartDelayShiftsTheComparison) {
  TempDir dir;
  copy_validation_files(dir);
  ProcessResult r = run_dam_break(dir, {"--set", kHeightDuration}, "auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto first = read_report(dir);
  const double best = metric(first, "front", "front_best_delay");
  const double rms_zero = metric(first, "front", "rms_error_zero_delay");
  const double rms_best = metric(first, "front", "rms_error_at_best_delay");
  const double height_best = metric(first, "front", "height_rms_error_at_front_best_delay");
  std::printf("[dam break r = %.4f] front_best_delay %.4f s: RMS front error %.2f%% (%.2f%% at zero delay), "
              "RMS height error %.2f%% (%.2f%% at zero delay)\n",
              kCoarseRadius, best, 100 * rms_best, 100 * rms_zero, 100 * height_best,
              100 * metric(first, "front", "height_rms_error_zero_delay"));
  EXPECT_GE(best, 0.0);
  EXPECT_LE(best, 0.1);  // best_delay_max
  EXPECT_LE(rms_best, rms_zero);
  const auto trajectory = read_csv(dir / "out/dam_break/trajectory.csv");
  const double T_front_per_t = std::sqrt(2.0 * 9.81 / 0.1), T_height_per_t = std::sqrt(9.81 / 0.1);

  // Again at start_delay = front_best_delay (only the SurgeFront runs again, on the cached frames).
  r = run_dam_break(dir, {"--set", kHeightDuration, "--set", "front.start_delay=" + full_precision(best)}, "auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto at_best = read_report(dir);
  EXPECT_NEAR(metric(at_best, "front", "rms_error"), rms_best, 1e-9 * rms_best);
  EXPECT_NEAR(metric(at_best, "front", "height_rms_error"), height_best, 1e-9 * height_best);
  EXPECT_EQ(metric(at_best, "front", "rms_error_zero_delay"), rms_zero);
  EXPECT_EQ(metric(at_best, "front", "front_best_delay"), best);
  const auto front = read_csv(dir / "out/dam_break/front.csv");
  ASSERT_EQ(front.at("T").size(), 14u);
  for (std::size_t i = 0; i < front.at("T").size(); ++i) {
    const double t = front.at("T")[i] / T_front_per_t - best;
    EXPECT_NEAR(front.at("Z_simulated")[i], interpolate(trajectory.at("t"), trajectory.at("Z"), t), 1e-12)
        << "T = " << front.at("T")[i];
  }

  // At start_delay = 0.1 s the first reference times precede the delay: the initial state (frame 0).
  r = run_dam_break(dir, {"--set", kHeightDuration, "--set", "front.start_delay=0.1"}, "auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto late = read_csv(dir / "out/dam_break/front.csv");
  const auto height = read_csv(dir / "out/dam_break/height.csv");
  ASSERT_LT(late.at("T").front() / T_front_per_t, 0.1);  // T = 0.41: t = 0.093 s
  EXPECT_EQ(late.at("Z_simulated").front(), trajectory.at("Z").front());
  ASSERT_LT(height.at("T").front() / T_height_per_t, 0.1);  // T = 0.56: t = 0.057 s
  EXPECT_EQ(height.at("H_simulated").front(), trajectory.at("H").front());
  for (std::size_t i = 0; i < height.at("T").size(); ++i) {
    const double t = height.at("T")[i] / T_height_per_t - 0.1;
    EXPECT_NEAR(height.at("H_simulated")[i], interpolate(trajectory.at("t"), trajectory.at("H"), t), 1e-12)
        << "T = " << height.at("T")[i];
  }
}

TEST(SphValidation, AReferenceWithoutTheFrontSeriesIsAClearError) {
  TempDir dir;
  copy_validation_files(dir);
  write_text(dir / "heights.csv", "# only Table 6\nseries,T,value\nheight,0.56,0.94\nheight,0.77,0.89\n");
  const ProcessResult r = run_dam_break(dir, {"--set", "front.reference=heights.csv", "--set", "sim.duration=0.24"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("heights.csv: no rows of series 'front' (series found: height)"), std::string::npos) << r.err;
}

/// A reference without Table 6: the error names the file, the series it has and the way out
/// (compare_height: false), and with compare_height false the front alone is compared.
TEST(SphValidation, AReferenceWithoutTheHeightSeriesIsAClearError) {
  TempDir dir;
  copy_validation_files(dir);
  write_text(dir / "fronts.csv", "# only Table 2\nseries,T,value\nfront,0.41,1.11\nfront,0.84,1.22\n");
  ProcessResult r =
      run_dam_break(dir, {"--set", "front.reference=fronts.csv", "--set", "sim.duration=0.24"}, "auto");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("fronts.csv: no rows of series 'height' (series found: front)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("compare_height: false"), std::string::npos) << r.err;
  r = run_dam_break(dir, {"--set", "front.reference=fronts.csv", "--set", "sim.duration=0.24", "--set",
                          "front.compare_height=false"},
                    "auto");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = read_report(dir);
  EXPECT_EQ(metric(report, "front", "points"), 2.0);
  EXPECT_TRUE(has_metric(report, "front", "rms_error"));
  EXPECT_FALSE(has_metric(report, "front", "height_rms_error"));
  EXPECT_EQ(spillway::testing::read_text(dir / "out/dam_break/height.csv"), "T,H_reference,H_simulated\n");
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
  // The hint also says what the height series needs (T_height = 7.40 is t = 0.747132 s).
  EXPECT_NE(r.err.find("the height series needs t = 0.747132 s"), std::string::npos) << r.err;
}

TEST(SphValidation, ASimulationThatStopsBeforeTheLastHeightPointIsAClearError) {
  TempDir dir;
  copy_validation_files(dir);
  // Past the front's t_max_T (t = 0.236 s), short of Table 6's last point.
  const ProcessResult r = run_dam_break(dir, {"--set", "sim.duration=0.3"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("the frames end at t = 0.3 s"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("before the last point of the height series compared, T_height = 7.4"), std::string::npos)
      << r.err;
  // T_height = 7.40 at a = 0.1 m is t = 7.40 / sqrt(9.81 / 0.1) = 0.747132 s.
  EXPECT_NE(r.err.find("simulate until at least t = 0.747132 s"), std::string::npos) << r.err;
}

/// The CFL sweep on the coarse dam break, through `spillway sweep`: cfl 0.1, 0.4 and 1.0, at the
/// graph's water viscosity (physical model: its viscous bound, 0.125 d^2 / (nu + alpha c d / 10) =
/// 0.25 s at r = 5 mm, never binds) and dt_max 5 ms (the default before issue 13; now 2 ms), so
/// that the CFL, not dt_max, sets the step at cfl 0.4 and 1.0. DFSPH must complete at every
/// cfl, take fewer steps as cfl grows, lose nothing and keep the front (at zero start delay, as
/// the bound was set) within the coarse bound. WCSPH must either complete with its step bounded by
/// the acoustic CFL (dt <= cfl * 2r / c, c = sound_speed_factor x expected_max_speed = 50 m/s), or
/// stop with the solver's blow-up diagnosis; the test prints which. The front only, to t = 0.26 s
/// (compare_height false: the sweep is about the solver's step, and Table 6 would need t = 0.747 s).
TEST(SphValidation, CflSweepDfsphStaysStableWcsphShrinksItsStep) {
  TempDir dir;
  copy_validation_files(dir);
  std::vector<std::string> args = {"sweep", "dam_break.yaml", "--cache", "off", "--quiet", "--target", "front",
                                   "--set", "sim.duration=0.26", "--set", "sim.dt_max=0.005", "--set", "front.start_delay=0",
                                   "--set", "front.compare_height=false", "--vary", "sim.method=dfsph,wcsph",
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
