// Gather nodes (FrameMode::Gather), end to end: the real program, real YAML graphs, the real disk
// cache. test.Gather (tests/plugin/test_gather_node.cpp) tabulates the frames it is handed, in the
// order it is handed them, and fails on one out of order or seen twice.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

// clock (per frame) -> gather (once, over the range) -> write (its table, as CSV).
const char* kGraph = R"(spillway: 1
frames: 0:19
nodes:
  clock:
    type: test.Ramp
    params: {step: 0.5}
  gather:
    type: test.Gather
    inputs: {in: clock.out}
  write:
    type: Writer
    inputs: {value: gather.out}
    params: {path: out/gathered.csv}
outputs: [write]
)";

class Gather : public ::testing::Test {
 protected:
  void SetUp() override { write_text(dir_ / "graph.yaml", kGraph); }

  json run(std::vector<std::string> extra, ProcessResult* proc = nullptr) {
    std::vector<std::string> args = {"run", "graph.yaml", "--report", "report.json", "--quiet", "--threads", "4"};
    args.insert(args.end(), extra.begin(), extra.end());
    fs::remove(dir_ / "report.json");
    ProcessResult r = run_spillway(args, dir_.path());
    EXPECT_EQ(r.exit_code, 0) << r.err;
    if (proc) *proc = r;
    return fs::exists(dir_ / "report.json") ? json::parse(read_text(dir_ / "report.json")) : json();
  }

  static const json& node(const json& report, const std::string& name) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == name) return n;
    throw std::runtime_error("no node " + name + " in report");
  }

  // The rows of the gatherer's table as written: (frame, value).
  std::vector<std::pair<int, double>> rows() {
    std::istringstream in(read_text(dir_ / "out/gathered.csv"));
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "frame,value");
    std::vector<std::pair<int, double>> out;
    while (std::getline(in, line)) {
      const auto comma = line.find(',');
      out.emplace_back(std::stoi(line.substr(0, comma)), std::stod(line.substr(comma + 1)));
    }
    return out;
  }

  TempDir dir_;
};

TEST_F(Gather, SeesEveryFrameOnceInFrameOrder) {
  const json report = run({});
  const auto seen = rows();
  ASSERT_EQ(seen.size(), 20u);
  for (int f = 0; f < 20; ++f) {
    EXPECT_EQ(seen[f].first, f);
    EXPECT_DOUBLE_EQ(seen[f].second, 0.5 * f);
  }
  EXPECT_EQ(node(report, "clock").at("ran"), 20);  // the frames themselves ran in parallel
  EXPECT_EQ(node(report, "gather").at("ran"), 1);
  EXPECT_EQ(node(report, "gather").at("metrics").at("gathered_frames").at("last"), 20);
}

TEST_F(Gather, GathersOnlyTheFramesItsInputSelects) {
  std::string g = kGraph;
  g.insert(g.find("    params: {step: 0.5}"), "    frames: 0:19:5\n");
  write_text(dir_ / "graph.yaml", g);
  run({});
  const auto seen = rows();
  ASSERT_EQ(seen.size(), 4u);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(seen[k].first, 5 * k);
}

TEST_F(Gather, IsACacheHitOnRerunAndRecomputesWhenAFrameChanges) {
  run({});
  const json again = run({});
  EXPECT_EQ(node(again, "write").at("disk_hits"), 1);
  EXPECT_EQ(node(again, "gather").at("ran"), 0);  // elided: its consumer hit
  EXPECT_EQ(node(again, "clock").at("ran"), 0);
  // The gatherer's own entry, asked for directly: a hit, its frames not even read.
  const json target = run({"--target", "gather"});
  EXPECT_EQ(node(target, "gather").at("ran"), 0);
  EXPECT_EQ(node(target, "gather").at("disk_hits"), 1);
  EXPECT_EQ(node(target, "clock").at("disk_hits"), 0);

  // Every frame's item changes: the gatherer's key, made of theirs, changes with them.
  const json changed = run({"--set", "clock.step=2"});
  EXPECT_EQ(node(changed, "gather").at("ran"), 1);
  EXPECT_DOUBLE_EQ(rows().at(7).second, 14.0);

  // One more frame: the first 20 are hits, the gatherer sees all 21.
  const json longer = run({"--set", "clock.step=2", "--frames", "0:20"});
  EXPECT_EQ(node(longer, "clock").at("ran"), 1);
  EXPECT_EQ(node(longer, "gather").at("ran"), 1);
  ASSERT_EQ(rows().size(), 21u);
  EXPECT_DOUBLE_EQ(rows().back().second, 40.0);

  // Back to the first range: its entry is still there.
  const json back = run({"--set", "clock.step=2"});
  EXPECT_EQ(node(back, "gather").at("ran"), 0);
  EXPECT_EQ(node(back, "gather").at("disk_hits"), 1);
}

TEST_F(Gather, TargetingThePerFrameNodeAloneLeavesTheGathererOut) {
  const json frames_only = run({"--target", "clock"});
  EXPECT_EQ(node(frames_only, "clock").at("ran"), 20);
  EXPECT_EQ(node(frames_only, "gather").at("ran"), 0);
  EXPECT_FALSE(node(frames_only, "gather").at("needed").get<bool>());
  EXPECT_FALSE(fs::exists(dir_ / "out/gathered.csv"));
  EXPECT_FALSE(fs::exists(dir_ / ".spillway/cache/test.Gather"));
  // The whole graph afterwards gathers the frames that run stored.
  const json whole = run({});
  EXPECT_EQ(node(whole, "clock").at("ran"), 0);
  EXPECT_EQ(node(whole, "gather").at("ran"), 1);
  EXPECT_EQ(rows().size(), 20u);
}

TEST_F(Gather, StillReadsTheFramesWhenTheyAreKeptOutOfTheDiskCache) {
  std::string g = kGraph;
  g.insert(g.find("    params: {step: 0.5}"), "    cache: memory\n");
  write_text(dir_ / "graph.yaml", g);
  // A memory budget too small to keep them: each frame the gatherer reads is computed again.
  const json report = run({"--memory-budget", "1"});
  const auto seen = rows();
  ASSERT_EQ(seen.size(), 20u);
  for (int f = 0; f < 20; ++f) EXPECT_DOUBLE_EQ(seen[f].second, 0.5 * f);
  EXPECT_EQ(node(report, "clock").at("ran"), 40);  // once with the frames, once more for the gatherer
  EXPECT_EQ(node(report, "clock").at("items"), 20);
}

TEST_F(Gather, AGathererWithoutAPerFrameInputIsAGraphError) {
  write_text(dir_ / "static.yaml", R"(spillway: 1
nodes:
  one:
    type: test.Constant
  gather:
    type: test.Gather
    inputs: {in: one.out}
outputs: [gather]
)");
  const ProcessResult r = run_spillway({"validate", "static.yaml"}, dir_.path());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("static.yaml:5:3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("node 'gather' (test.Gather) gathers a per-frame input"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("connect an output of a per-frame node"), std::string::npos) << r.err;
}

TEST_F(Gather, APerFrameNodeFedByAGathererIsAGraphError) {
  std::string g = kGraph;
  g.insert(g.find("outputs:"), "  tick:\n    type: test.Tick\n    inputs: {in: write.files}\n");
  g.replace(g.find("outputs: [write]"), 16, "outputs: [tick]");
  write_text(dir_ / "graph.yaml", g);
  const ProcessResult r = run_spillway({"validate", "graph.yaml"}, dir_.path());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("graph.yaml:16:18: error: node 'tick' (test.Tick) is computed per frame, but its input 'in' "
                       "comes from 'write', which is made once from the whole frame range"),
            std::string::npos)
      << r.err;
}

// Each rank plans only its block of the frames, so a distributed run refuses a gatherer and says how
// to make it instead.
TEST_F(Gather, IsRefusedUnderMpiWithTheWayToRunIt) {
  if (std::system("command -v mpirun >/dev/null 2>&1") != 0) GTEST_SKIP() << "mpirun is not installed";
  if (!fs::exists(fs::path(spillway_bin()).parent_path().parent_path() / "lib/libspillway_mpi.so"))
    GTEST_SKIP() << "built without MPI";
  setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  setenv("OMPI_MCA_btl_vader_single_copy_mechanism", "none", 1);
  const ProcessResult r =
      Child({"run", "graph.yaml", "--quiet"}, dir_.path(), true, {"mpirun", "-n", "2", "--oversubscribe"}).wait();
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("node 'gather' (test.Gather) gathers every frame of the range"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("2 ranks"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--target clock"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out/gathered.csv"));
}

}  // namespace
