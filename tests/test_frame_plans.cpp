// Plans and runs whose cost follows what is computed, not the requested range (issue 15) and
// per-frame values that go with their frame (issue 16): the real program on real graphs, the
// report's counts and peak memory. Figures (time) are measured in bench/, not here.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

// A per-frame branch written per frame, a node that selects every 100th frame, and a gatherer
// of it: every kind of per-frame item a plan counts.
const char* kGraph = R"(spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1.5}
  clock:
    type: test.Ramp
    params: {step: 0.5}
  shifted:
    type: test.Add
    inputs: {a: clock.out, b: base.out}
  row:
    type: test.ToTable
    inputs: {in: shifted.out}
  write_rows:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/row.{frame:04d}.csv"}
  picked:
    type: test.Scale
    inputs: {in: clock.out}
    frames: 0:999999999:100
    params: {factor: 3}
  gathered:
    type: test.Gather
    inputs: {in: picked.out}
outputs: [write_rows, gathered]
)";

constexpr double kMiB = 1024.0 * 1024.0;

class FramePlans : public ::testing::Test {
 protected:
  void SetUp() override { write_text(dir_ / "graph.yaml", kGraph); }

  // `command` (plan or run) with `args`; the report it wrote.
  json report_of(const std::string& command, std::vector<std::string> args, const std::string& graph = "graph.yaml") {
    std::vector<std::string> all = {command, graph, "--report", "report.json", "--quiet"};
    all.insert(all.end(), args.begin(), args.end());
    fs::remove(dir_ / "report.json");
    const ProcessResult r = run_spillway(all, dir_.path());
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return fs::exists(dir_ / "report.json") ? json::parse(read_text(dir_ / "report.json")) : json::object();
  }

  static const json& node(const json& report, const std::string& name) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == name) return n;
    throw std::runtime_error("no node " + name + " in report");
  }

  TempDir dir_;
};

TEST_F(FramePlans, PlanOfAHugeRangeSaysWhatTheCachedFramesAndTheRestSay) {
  report_of("run", {"--frames", "0:9"});
  const json small = report_of("plan", {"--frames", "0:9"});
  const json huge = report_of("plan", {"--frames", "0:999999999"});
  EXPECT_LT(huge.at("peak_memory_bytes").get<double>(), 1024 * kMiB) << "a plan's state grew with the range";
  for (const char* name : {"clock", "shifted", "row", "write_rows", "picked"}) {
    const json& s = node(small, name);
    const json& h = node(huge, name);
    SCOPED_TRACE(name);
    // The ten cached frames plan as they did alone (but for what the gatherer, which runs over
    // another range, now demands); every other frame has nothing cached, so all of it runs.
    const auto not_run = [](const json& n) {
      return n.at("disk_hits").get<std::int64_t>() + n.at("elided").get<std::int64_t>() +
             n.at("memory_hits").get<std::int64_t>();
    };
    EXPECT_EQ(not_run(h), not_run(s));
    if (std::string(name) != "picked") {
      EXPECT_EQ(h.at("disk_hits"), s.at("disk_hits"));
    }
    EXPECT_EQ(h.at("ran").get<std::int64_t>() - s.at("ran").get<std::int64_t>(),
              h.at("items").get<std::int64_t>() - s.at("items").get<std::int64_t>());
    EXPECT_EQ(h.at("keys"), s.at("keys"));  // the first frame's
  }
  EXPECT_GT(node(small, "write_rows").at("disk_hits").get<int>(), 0);
  EXPECT_EQ(node(huge, "clock").at("items").get<std::int64_t>(), 1000000000);
  EXPECT_EQ(node(huge, "picked").at("items").get<std::int64_t>(), 10000000);  // every 100th frame
  EXPECT_EQ(node(small, "gathered").at("disk_hits"), 1);
  EXPECT_EQ(node(huge, "picked").at("disk_hits"), 1);  // frame 0, which the gatherer now demands
  EXPECT_EQ(node(huge, "gathered").at("ran"), 1);  // over another range: another key
}

// A range longer than the cache has entries is planned from what the entries hold; what such a
// plan says is what the run then does.
TEST_F(FramePlans, PlanOfARangeMostlyUncachedIsWhatTheRunDoes) {
  report_of("run", {"--frames", "0:9"});
  report_of("run", {"--frames", "100:109", "--target", "picked"});
  const json plan = report_of("plan", {"--frames", "0:299"});  // 300 frames, 52 entries
  const json run = report_of("run", {"--frames", "0:299"});
  for (const char* name : {"clock", "shifted", "row", "write_rows", "picked", "gathered"}) {
    SCOPED_TRACE(name);
    for (const char* count : {"ran", "disk_hits", "memory_hits", "elided", "items"})
      EXPECT_EQ(node(plan, name).at(count), node(run, name).at(count)) << count;
    EXPECT_EQ(node(plan, name).at("keys"), node(run, name).at("keys"));
  }
  EXPECT_EQ(node(plan, "picked").at("disk_hits"), 2);  // frames 0 and 100
  EXPECT_EQ(node(run, "gathered").at("metrics").at("gathered_frames").at("mean"), 3);
  EXPECT_TRUE(fs::exists(dir_ / "out/row.0299.csv"));
}

// Per-frame state is made as each frame runs, not for the whole range up front.
TEST_F(FramePlans, RunOfALongRangeDoesNotHoldTheRange) {
  write_text(dir_ / "scalar.yaml", R"(spillway: 1
nodes:
  clock:
    type: test.Ramp
  scaled:
    type: test.Scale
    inputs: {in: clock.out}
outputs: [scaled]
)");
  const json few = report_of("run", {"--frames", "0:999", "--cache", "off"}, "scalar.yaml");
  const json many = report_of("run", {"--frames", "0:199999", "--cache", "off"}, "scalar.yaml");
  EXPECT_EQ(node(many, "scaled").at("ran"), 200000);
  EXPECT_LT(many.at("peak_memory_bytes").get<double>() - few.at("peak_memory_bytes").get<double>(), 64 * kMiB);
}

// 500,000 floats a frame that only the frame's Sum reads: under the default 2 GiB budget the
// memory store must not keep them, so the peak is the same for 20 frames as for 300, and the
// values are those of a run with a tiny budget.
TEST_F(FramePlans, PerFrameValuesNobodyRereadsAreNotKept) {
  write_text(dir_ / "noise.yaml", R"(spillway: 1
nodes:
  clock:
    type: test.Ramp
  noise:
    type: test.Noise
    inputs: {clock: clock.out}
    params: {count: 500000}
  total:
    type: test.Sum
    inputs: {in: noise.out}
  row:
    type: test.ToTable
    inputs: {in: total.out}
  write:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/{frame:04d}.csv"}
outputs: [write]
)");
  const json few = report_of("run", {"--frames", "0:19", "--cache", "off"}, "noise.yaml");
  const json many = report_of("run", {"--frames", "0:299", "--cache", "off"}, "noise.yaml");
  const double growth = many.at("peak_memory_bytes").get<double>() - few.at("peak_memory_bytes").get<double>();
  EXPECT_LT(growth, 100 * kMiB) << "280 more frames of 2 MB each were kept";
  std::vector<std::string> files;
  for (int f = 0; f < 300; f += 37) files.push_back(read_text(dir_ / ("out/" + std::to_string(10000 + f).substr(1) + ".csv")));
  fs::remove_all(dir_ / "out");
  report_of("run", {"--frames", "0:299", "--cache", "off", "--memory-budget", "1M"}, "noise.yaml");
  for (int f = 0, k = 0; f < 300; f += 37, ++k)
    EXPECT_EQ(read_text(dir_ / ("out/" + std::to_string(10000 + f).substr(1) + ".csv")), files[k]) << f;
}

}  // namespace
