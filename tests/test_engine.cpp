// End-to-end tests of the engine: the real spillway program, real YAML files,
// real HDF5 cache entries, real child processes and signals.
#include <gtest/gtest.h>
#include <signal.h>

#include <nlohmann/json.hpp>
#include <set>

#include "spillway/hash.hpp"
#include "spillway/h5.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

// A static branch (base -> doubled), a heavier static branch (noise -> total), a
// per-frame branch (clock -> shifted -> row -> write_rows), and an unused node that
// fails if it is ever constructed.
const char* kGraph = R"(spillway: 1
frames: 0:4
nodes:
  base:
    type: test.Constant
    params: {value: 1.5}
  doubled:
    type: test.Scale
    inputs: {in: base.out}
    params: {factor: 2}
  noise:
    type: test.Noise
    params: {count: 50000, seed: 7}
  total:
    type: test.Sum
    inputs: {in: noise.out}
  clock:
    type: test.Ramp
    params: {step: 0.5}
  shifted:
    type: test.Add
    inputs: {a: clock.out, b: doubled.out}
  row:
    type: test.ToTable
    inputs: {in: shifted.out}
  write_rows:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/row.{frame:04d}.csv"}
  write_total:
    type: Writer
    inputs: {value: total.out}
    params: {path: out/total.h5}
  unused:
    type: test.Explode
    params: {when: construct}
outputs: [write_rows, write_total]
)";

// The graph with extra nodes (YAML text indented under `nodes:`) added before `outputs:`.
std::string with_nodes(const std::string& extra) {
  std::string g = kGraph;
  g.insert(g.find("outputs:"), extra);
  return g;
}

struct RunResult {
  ProcessResult proc;
  json report;
};

class Engine : public ::testing::Test {
 protected:
  void SetUp() override { write_text(dir_ / "graph.yaml", kGraph); }

  RunResult run(std::vector<std::string> extra, const std::string& graph = "graph.yaml") {
    std::vector<std::string> args = {"run", graph, "--report", "report.json", "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    fs::remove(dir_ / "report.json");
    RunResult r;
    r.proc = run_spillway(args, dir_.path());
    if (fs::exists(dir_ / "report.json")) r.report = json::parse(read_text(dir_ / "report.json"));
    return r;
  }

  static const json& node(const json& report, const std::string& name) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == name) return n;
    throw std::runtime_error("no node " + name + " in report");
  }

  static std::set<std::string> nodes_that_ran(const json& report) {
    std::set<std::string> out;
    for (const auto& n : report.at("nodes"))
      if (n.at("ran").get<int>() > 0) out.insert(n.at("name"));
    return out;
  }

  std::vector<fs::path> entries_of(const std::string& node_type) {
    std::vector<fs::path> out;
    fs::path d = dir_ / ".spillway/cache" / node_type;
    if (!fs::exists(d)) return out;
    for (const auto& e : fs::directory_iterator(d))
      if (!e.path().filename().string().starts_with(".")) out.push_back(e.path());
    return out;
  }

  std::vector<fs::path> temporaries() {
    std::vector<fs::path> out;
    if (!fs::exists(dir_ / ".spillway")) return out;
    for (const auto& e : fs::recursive_directory_iterator(dir_ / ".spillway"))
      if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path());
    if (fs::exists(dir_ / "out"))
      for (const auto& e : fs::recursive_directory_iterator(dir_ / "out"))
        if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path());
    return out;
  }

  TempDir dir_;
};

TEST_F(Engine, FirstRunComputesEverythingNeededAndWritesOutputs) {
  RunResult r = run({});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(nodes_that_ran(r.report),
            (std::set<std::string>{"base", "doubled", "noise", "total", "clock", "shifted", "row", "write_rows",
                                   "write_total"}));
  EXPECT_EQ(node(r.report, "row").at("ran"), 5);
  for (int f = 0; f < 5; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "out/row.%04d.csv", f);
    // shifted = 0.5 * frame + 2 * 1.5
    char expect[64];
    std::snprintf(expect, sizeof expect, "frame,value\n%d,%g\n", f, 0.5 * f + 3.0);
    EXPECT_EQ(read_text(dir_ / name), expect) << name;
  }
  EXPECT_TRUE(fs::exists(dir_ / "out/total.h5"));
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(Engine, RerunOfUnchangedGraphIsAllCacheHits) {
  ASSERT_EQ(run({}).proc.exit_code, 0);
  RunResult r = run({});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(r.report.at("totals").at("ran"), 0);
  EXPECT_TRUE(nodes_that_ran(r.report).empty());
  // The targets are hits; everything upstream of them is not even loaded.
  EXPECT_EQ(node(r.report, "write_rows").at("disk_hits"), 5);
  EXPECT_EQ(node(r.report, "write_total").at("disk_hits"), 1);
  for (const char* n : {"base", "doubled", "noise", "total"}) EXPECT_EQ(node(r.report, n).at("status"), "elided") << n;
}

TEST_F(Engine, ChangingOneParameterRecomputesExactlyTheNodesDownstream) {
  ASSERT_EQ(run({}).proc.exit_code, 0);
  RunResult r = run({"--set", "base.value=4"});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(nodes_that_ran(r.report), (std::set<std::string>{"base", "doubled", "shifted", "row", "write_rows"}));
  EXPECT_EQ(node(r.report, "clock").at("disk_hits"), 5);  // needed by shifted, loaded from the cache
  EXPECT_EQ(node(r.report, "noise").at("status"), "elided");
  EXPECT_EQ(read_text(dir_ / "out/row.0002.csv"), "frame,value\n2,9\n");
  // A parameter that does not invalidate (a label) changes nothing.
  RunResult same = run({"--set", "base.value=4", "--set", "doubled.label=renamed"});
  ASSERT_EQ(same.proc.exit_code, 0) << same.proc.err;
  EXPECT_TRUE(nodes_that_ran(same.report).empty());
}

TEST_F(Engine, UnusedBranchIsNeverConstructed) {
  RunResult r = run({});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;  // test.Explode throws if constructed
  EXPECT_EQ(node(r.report, "unused").at("needed"), false);
  EXPECT_EQ(node(r.report, "unused").at("constructed"), false);
  EXPECT_EQ(node(r.report, "unused").at("status"), "skipped");
  // With a narrower target, the other branches are not built either.
  RunResult t = run({"--target", "total", "--cache", "off"});
  ASSERT_EQ(t.proc.exit_code, 0) << t.proc.err;
  for (const char* n : {"base", "doubled", "clock", "shifted", "row", "write_rows", "write_total", "unused"})
    EXPECT_EQ(node(t.report, n).at("constructed"), false) << n;
  EXPECT_EQ(nodes_that_ran(t.report), (std::set<std::string>{"noise", "total"}));
  EXPECT_TRUE(t.report.at("frames").is_null());  // no per-frame node was needed
}

TEST_F(Engine, FrameSubrangeComputesOnlyThoseFrames) {
  RunResult r = run({"--frames", "2:3"});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(node(r.report, "row").at("ran"), 2);
  EXPECT_EQ(node(r.report, "clock").at("ran"), 2);
  EXPECT_FALSE(fs::exists(dir_ / "out/row.0000.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "out/row.0002.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "out/row.0003.csv"));
  EXPECT_FALSE(fs::exists(dir_ / "out/row.0004.csv"));
  // Widening the range computes only the new frames.
  RunResult w = run({"--frames", "0:4"});
  ASSERT_EQ(w.proc.exit_code, 0) << w.proc.err;
  EXPECT_EQ(node(w.report, "row").at("ran"), 3);
  EXPECT_EQ(node(w.report, "write_rows").at("disk_hits"), 2);
}

TEST_F(Engine, NodeFrameSelectionComputesOnlyItsFramesAndWhatFeedsThem) {
  // `frames:` on a per-frame node restricts it and the nodes it feeds; what feeds it is
  // computed only for the frames someone needs; the cache keys do not change.
  write_text(dir_ / "sel.yaml", with_nodes(R"(  every_other:
    type: test.ToTable
    inputs: {in: shifted.out}
    frames: [0:4:2]
  write_sel:
    type: Writer
    inputs: {value: every_other.out}
    params: {path: "out/sel.{frame:04d}.csv"}
)"));
  RunResult r = run({"--target", "write_sel"}, "sel.yaml");
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(node(r.report, "write_sel").at("items"), 3);
  EXPECT_EQ(node(r.report, "write_sel").at("ran"), 3);
  EXPECT_EQ(node(r.report, "clock").at("ran"), 3);  // frames 1 and 3 are not needed by anyone
  for (int f : {0, 2, 4}) EXPECT_TRUE(fs::exists(dir_ / ("out/sel.000" + std::to_string(f) + ".csv"))) << f;
  for (int f : {1, 3}) EXPECT_FALSE(fs::exists(dir_ / ("out/sel.000" + std::to_string(f) + ".csv"))) << f;
  EXPECT_EQ(read_text(dir_ / "out/sel.0002.csv"), "frame,value\n2,4\n");
  // The other outputs still get every frame, reusing the selected frames' upstream items.
  RunResult all = run({}, "sel.yaml");
  ASSERT_EQ(all.proc.exit_code, 0) << all.proc.err;
  EXPECT_EQ(node(all.report, "clock").at("ran"), 2);
  // `row` equals `every_other` (same type, parameters and inputs), so frames 0, 2, 4 are hits.
  EXPECT_EQ(node(all.report, "row").at("ran"), 2);
  EXPECT_EQ(node(all.report, "write_rows").at("ran"), 5);
  EXPECT_EQ(read_text(dir_ / "out/row.0002.csv"), read_text(dir_ / "out/sel.0002.csv"));
  // A range outside the selection computes nothing for it, and says so.
  RunResult none = run({"--frames", "5:7", "--target", "write_sel"}, "sel.yaml");
  ASSERT_EQ(none.proc.exit_code, 0) << none.proc.err;
  EXPECT_EQ(node(none.report, "write_sel").at("items"), 0);
  EXPECT_EQ(node(none.report, "clock").at("ran"), 0);
  ASSERT_FALSE(none.report.at("warnings").empty());
  EXPECT_NE(none.report.at("warnings")[0].get<std::string>().find("none of which is in the run's range 5:7"),
            std::string::npos);
}

TEST_F(Engine, AFarFrameIsComputedOnItsOwn) {
  RunResult r = run({"--frames", "1000000", "--target", "write_rows"});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(node(r.report, "clock").at("ran"), 1);
  EXPECT_EQ(read_text(dir_ / "out/row.1000000.csv"), "frame,value\n1000000,500003\n");
}

TEST_F(Engine, CorruptedCacheEntryIsDetectedWarnedAndRecomputed) {
  ASSERT_EQ(run({"--target", "total"}).proc.exit_code, 0);
  auto entries = entries_of("test.Noise");
  ASSERT_EQ(entries.size(), 1u);
  fs::path data = entries[0] / "data.h5";
  // Flip bytes in the middle of the data: same size, so only the checksum can tell.
  {
    std::fstream f(data, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(data) / 2));
    f.write("\xde\xad\xbe\xef", 4);
  }
  // A new consumer of noise (a new key, unlike another identical test.Sum would be), so noise must be loaded.
  write_text(dir_ / "graph.yaml", with_nodes("  total2:\n    type: Writer\n    inputs: {value: noise.out}\n    params: {path: out/n2.h5}\n"));
  RunResult r = run({"--target", "total2"});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(node(r.report, "noise").at("ran"), 1);
  bool warned = false;
  for (const auto& w : r.report.at("warnings")) warned |= w.get<std::string>().find("checksum mismatch") != std::string::npos;
  EXPECT_TRUE(warned) << r.report.at("warnings").dump();
  // The recomputed entry replaced the bad one: the next use is a clean hit.
  write_text(dir_ / "graph.yaml", with_nodes("  total3:\n    type: Writer\n    inputs: {value: noise.out}\n    params: {path: out/n3.h5}\n"));
  RunResult again = run({"--target", "total3"});
  ASSERT_EQ(again.proc.exit_code, 0) << again.proc.err;
  EXPECT_EQ(node(again.report, "noise").at("disk_hits"), 1);
  EXPECT_TRUE(again.report.at("warnings").empty());
}

TEST_F(Engine, TruncatedAndGarbledEntriesAreRecomputed) {
  ASSERT_EQ(run({"--target", "total"}).proc.exit_code, 0);
  auto sums = entries_of("test.Sum");
  auto noises = entries_of("test.Noise");
  ASSERT_EQ(sums.size(), 1u);
  ASSERT_EQ(noises.size(), 1u);
  fs::resize_file(sums[0] / "data.h5", fs::file_size(sums[0] / "data.h5") / 2);  // truncated
  write_text(noises[0] / "manifest.json", "{ not json");                          // garbled manifest
  RunResult r = run({"--target", "total"});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(node(r.report, "total").at("ran"), 1);
  EXPECT_EQ(node(r.report, "noise").at("ran"), 1);
  EXPECT_GE(r.report.at("warnings").size(), 2u);
  EXPECT_NE(r.proc.err.find("warning"), std::string::npos);
}

TEST_F(Engine, SigintMidNodeLeavesNoPartialEntryAndNoOutput) {
  write_text(dir_ / "sleepy.yaml", R"(spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 2}
  slow:
    type: test.Sleep
    inputs: {in: base.out}
    params: {seconds: 60, marker: started.txt}
  write:
    type: Writer
    inputs: {value: slow.out}
    params: {path: out/slow.h5}
outputs: [write]
)");
  Child child({"run", "sleepy.yaml", "--report", "report.json"}, dir_.path());
  ASSERT_TRUE(wait_for_file(dir_ / "started.txt", std::chrono::seconds(60)));
  ASSERT_EQ(kill(child.pid(), SIGINT), 0);
  ProcessResult r = child.wait();
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("interrupted"), std::string::npos) << r.err;
  EXPECT_TRUE(entries_of("test.Sleep").empty());
  EXPECT_TRUE(entries_of("Writer").empty());
  EXPECT_EQ(entries_of("test.Constant").size(), 1u);  // finished work is kept
  EXPECT_FALSE(fs::exists(dir_ / "out/slow.h5"));
  EXPECT_TRUE(temporaries().empty());
  json report = json::parse(read_text(dir_ / "report.json"));
  EXPECT_TRUE(report.at("interrupted").get<bool>());
  // A rerun resumes: the finished node is a hit.
  RunResult again = run({"--set", "slow.seconds=0"}, "sleepy.yaml");
  ASSERT_EQ(again.proc.exit_code, 0) << again.proc.err;
  EXPECT_EQ(node(again.report, "base").at("disk_hits"), 1);
  EXPECT_TRUE(fs::exists(dir_ / "out/slow.h5"));
}

TEST_F(Engine, TwoConcurrentRunsOnOneCacheBothSucceedAndAgree) {
  write_text(dir_ / "concurrent.yaml", R"(spillway: 1
frames: 0:11
nodes:
  clock:
    type: test.Ramp
  noise:
    type: test.Noise
    inputs: {clock: clock.out}
    params: {count: 200000, seed: 3}
  total:
    type: test.Sum
    inputs: {in: noise.out}
  row:
    type: test.ToTable
    inputs: {in: total.out}
  write:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/{frame:03d}.csv"}
outputs: [write]
)");
  fs::create_directories(dir_ / "a");
  fs::create_directories(dir_ / "b");
  fs::copy_file(dir_ / "concurrent.yaml", dir_ / "a/g.yaml");
  fs::copy_file(dir_ / "concurrent.yaml", dir_ / "b/g.yaml");
  std::string cache = (dir_ / "shared-cache").string();
  Child a({"run", "a/g.yaml", "--cache-dir", cache, "--quiet"}, dir_.path());
  Child b({"run", "b/g.yaml", "--cache-dir", cache, "--quiet"}, dir_.path());
  ProcessResult ra = a.wait(), rb = b.wait();
  ASSERT_EQ(ra.exit_code, 0) << ra.err;
  ASSERT_EQ(rb.exit_code, 0) << rb.err;
  for (int f = 0; f < 12; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "out/%03d.csv", f);
    EXPECT_EQ(read_text(dir_ / "a" / name), read_text(dir_ / "b" / name)) << name;
    EXPECT_FALSE(read_text(dir_ / "a" / name).empty());
  }
  // The shared cache is whole: a third run reads every entry with its checksum and hits.
  RunResult c = run({"--cache-dir", cache, "--target", "total"}, "concurrent.yaml");
  ASSERT_EQ(c.proc.exit_code, 0) << c.proc.err;
  EXPECT_EQ(node(c.report, "total").at("disk_hits"), 12);
  EXPECT_TRUE(c.report.at("warnings").empty()) << c.report.at("warnings").dump();
  for (const auto& e : fs::recursive_directory_iterator(cache))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST_F(Engine, TwoRunsAtOnceNeverComputeTheSameEntryTwice) {
  // A slow static item wanted by two processes sharing a cache: the second waits on the
  // first's claim and loads its result instead of computing it again.
  write_text(dir_ / "claim.yaml", R"(spillway: 1
nodes:
  base: {type: test.Constant, params: {value: 4}}
  slow:
    type: test.Sleep
    inputs: {in: base.out}
    params: {seconds: 1.5, marker: slow.started}
  write:
    type: Writer
    inputs: {value: slow.out}
    params: {path: out/slow.h5}
outputs: [slow]
)");
  fs::create_directories(dir_ / "a");
  fs::create_directories(dir_ / "b");
  fs::copy_file(dir_ / "claim.yaml", dir_ / "a/g.yaml");
  fs::copy_file(dir_ / "claim.yaml", dir_ / "b/g.yaml");
  const std::string cache = (dir_ / "shared-cache").string();
  Child a({"run", "a/g.yaml", "--cache-dir", cache, "--quiet", "--report", "a.json"}, dir_.path());
  ASSERT_TRUE(spillway::testing::wait_for_file(dir_ / "a/slow.started", std::chrono::seconds(30)));
  Child b({"run", "b/g.yaml", "--cache-dir", cache, "--quiet", "--report", "b.json"}, dir_.path());
  ProcessResult ra = a.wait(), rb = b.wait();
  ASSERT_EQ(ra.exit_code, 0) << ra.err;
  ASSERT_EQ(rb.exit_code, 0) << rb.err;
  const json ja = json::parse(read_text(dir_ / "a.json")), jb = json::parse(read_text(dir_ / "b.json"));
  EXPECT_EQ(node(ja, "slow").at("ran"), 1);
  EXPECT_EQ(node(jb, "slow").at("ran"), 0);
  EXPECT_EQ(node(jb, "slow").at("disk_hits"), 1);
  EXPECT_FALSE(fs::exists(dir_ / "b/slow.started"));  // b never started computing it
}

TEST_F(Engine, ResultsDoNotDependOnThreadCount) {
  write_text(dir_ / "threads.yaml", R"(spillway: 1
frames: 0:7
nodes:
  clock:
    type: test.Ramp
  noise:
    type: test.Noise
    inputs: {clock: clock.out}
    params: {count: 100000, seed: 11}
  write:
    type: Writer
    inputs: {value: noise.out}
    params: {path: "out/noise.{frame}.h5"}
  static_noise:
    type: test.Noise
    params: {count: 100000, seed: 11}
  write_static:
    type: Writer
    inputs: {value: static_noise.out}
    params: {path: out/static.h5}
outputs: [write, write_static]
)");
  fs::create_directories(dir_ / "t1");
  fs::create_directories(dir_ / "t2");
  fs::copy_file(dir_ / "threads.yaml", dir_ / "t1/g.yaml");
  fs::copy_file(dir_ / "threads.yaml", dir_ / "t2/g.yaml");
  ASSERT_EQ(run_spillway({"run", "t1/g.yaml", "--threads", "1", "--quiet"}, dir_.path()).exit_code, 0);
  ASSERT_EQ(run_spillway({"run", "t2/g.yaml", "--threads", "2", "--quiet"}, dir_.path()).exit_code, 0);
  std::set<std::string> distinct;
  for (std::string f : {"noise.0.h5", "noise.3.h5", "noise.7.h5", "static.h5"}) {
    auto load = [&](const fs::path& p) {
      auto file = spillway::h5::File::open(p);
      auto v = spillway::load_value("array", file);
      spillway::Hasher h;
      v->hash(h);
      return h.hex();
    };
    std::string h1 = load(dir_ / "t1/out" / f), h2 = load(dir_ / "t2/out" / f);
    EXPECT_EQ(h1, h2) << f;
    EXPECT_EQ(spillway::file_checksum64(dir_ / "t1/out" / f), spillway::file_checksum64(dir_ / "t2/out" / f)) << f;
    distinct.insert(h1);
  }
  EXPECT_EQ(distinct.size(), 4u);  // seeds differ per frame and per node
}

TEST_F(Engine, EditingAnInputFileInvalidatesWhatReadsIt) {
  write_text(dir_ / "data/input.txt", "hello");
  write_text(dir_ / "file.yaml", R"(spillway: 1
nodes:
  size:
    type: test.FileSize
    params: {file: data/input.txt}
outputs: [size]
)");
  RunResult a = run({}, "file.yaml");
  ASSERT_EQ(a.proc.exit_code, 0) << a.proc.err;
  EXPECT_EQ(node(a.report, "size").at("ran"), 1);
  RunResult b = run({}, "file.yaml");
  EXPECT_EQ(node(b.report, "size").at("disk_hits"), 1);
  write_text(dir_ / "data/input.txt", "hello, world");
  RunResult c = run({}, "file.yaml");
  ASSERT_EQ(c.proc.exit_code, 0) << c.proc.err;
  EXPECT_EQ(node(c.report, "size").at("ran"), 1);
}

TEST_F(Engine, CacheModes) {
  RunResult off = run({"--cache", "off"});
  ASSERT_EQ(off.proc.exit_code, 0) << off.proc.err;
  EXPECT_FALSE(fs::exists(dir_ / ".spillway"));
  RunResult ro = run({"--cache", "read-only"});
  ASSERT_EQ(ro.proc.exit_code, 0) << ro.proc.err;
  EXPECT_FALSE(fs::exists(dir_ / ".spillway"));
  ASSERT_EQ(run({}).proc.exit_code, 0);
  RunResult ro2 = run({"--cache", "read-only"});
  EXPECT_EQ(ro2.report.at("totals").at("ran"), 0);
  RunResult refresh = run({"--cache", "refresh"});
  ASSERT_EQ(refresh.proc.exit_code, 0) << refresh.proc.err;
  EXPECT_EQ(node(refresh.report, "noise").at("ran"), 1);
  EXPECT_EQ(node(refresh.report, "row").at("ran"), 5);
}

TEST_F(Engine, MemoryCachedStageStaysOutOfTheDiskCache) {
  std::string g = kGraph;
  g.replace(g.find("  row:\n    type: test.ToTable\n"), std::string("  row:\n    type: test.ToTable\n").size(),
            "  row:\n    type: test.ToTable\n    cache: memory\n");
  write_text(dir_ / "graph.yaml", g);
  ASSERT_EQ(run({}).proc.exit_code, 0);
  EXPECT_TRUE(entries_of("test.ToTable").empty());
  EXPECT_EQ(entries_of("test.Add").size(), 5u);
}

TEST_F(Engine, AGraphCanKeepAllPerFrameStagesOutOfTheDiskCache) {
  std::string g = "cache: {per_frame: memory}\n" + std::string(kGraph);
  g.replace(g.find("  row:\n    type: test.ToTable\n"), std::string("  row:\n    type: test.ToTable\n").size(),
            "  row:\n    type: test.ToTable\n    cache: disk\n");
  write_text(dir_ / "graph.yaml", g);
  ASSERT_EQ(run({}).proc.exit_code, 0);
  EXPECT_TRUE(entries_of("test.Ramp").empty());
  EXPECT_TRUE(entries_of("test.Add").empty());
  EXPECT_EQ(entries_of("test.ToTable").size(), 5u);  // the node's own `cache: disk` wins
  EXPECT_EQ(entries_of("test.Noise").size(), 1u);    // static stages keep their disk cache
}

TEST_F(Engine, DeletedOutputFilesAreWrittenAgain) {
  ASSERT_EQ(run({}).proc.exit_code, 0);
  fs::remove(dir_ / "out/row.0001.csv");
  RunResult r = run({});
  ASSERT_EQ(r.proc.exit_code, 0) << r.proc.err;
  EXPECT_EQ(node(r.report, "write_rows").at("ran"), 1);
  EXPECT_EQ(node(r.report, "row").at("disk_hits"), 1);
  EXPECT_TRUE(fs::exists(dir_ / "out/row.0001.csv"));
}

TEST_F(Engine, NonFiniteValueIsRejectedWhereItIsMadeNamingTheNode) {
  RunResult r = run({"--set", "base.nan=true"});
  EXPECT_EQ(r.proc.exit_code, 1);
  EXPECT_NE(r.proc.err.find("node 'base'"), std::string::npos) << r.proc.err;
  EXPECT_NE(r.proc.err.find("non-finite"), std::string::npos) << r.proc.err;
  EXPECT_FALSE(fs::exists(dir_ / "out/row.0000.csv"));
  EXPECT_TRUE(entries_of("test.Constant").empty());  // nothing non-finite enters the cache
  // Nodes the failure stopped are not reported as elided.
  EXPECT_NE(node(r.report, "doubled").at("status"), "elided");
  // Also when the bad node is itself the target.
  RunResult t = run({"--set", "base.nan=true", "--target", "base"});
  EXPECT_EQ(t.proc.exit_code, 1);
  EXPECT_NE(t.proc.err.find("node 'base'"), std::string::npos) << t.proc.err;
}

TEST_F(Engine, RenamingANodeDoesNotChangeItsValue) {
  RunResult a = run({"--target", "total"});
  ASSERT_EQ(a.proc.exit_code, 0) << a.proc.err;
  std::string g = kGraph;
  for (std::string::size_type at = 0; (at = g.find("noise", at)) != std::string::npos; at += 7) g.replace(at, 5, "grain_");
  write_text(dir_ / "renamed.yaml", g);
  RunResult b = run({"--target", "total", "--cache", "off"}, "renamed.yaml");
  ASSERT_EQ(b.proc.exit_code, 0) << b.proc.err;
  EXPECT_EQ(node(a.report, "total").at("metrics").at("sum").at("last"),
            node(b.report, "total").at("metrics").at("sum").at("last"));
}

TEST_F(Engine, WriterPathProblemsAreFoundBeforeRunning) {
  std::string g = kGraph;
  g.replace(g.find("\"out/row.{frame:04d}.csv\""), std::string("\"out/row.{frame:04d}.csv\"").size(), "out/rows.csv");
  write_text(dir_ / "graph.yaml", g);
  ProcessResult v = run_spillway({"validate", "graph.yaml"}, dir_.path());
  EXPECT_EQ(v.exit_code, 2);
  EXPECT_NE(v.err.find("graph.yaml:29:14: error: parameter 'path' of node 'write_rows'"), std::string::npos) << v.err;
  EXPECT_NE(v.err.find("{frame:04d}"), std::string::npos) << v.err;
  g = kGraph;
  g.replace(g.find("out/total.h5"), std::string("out/total.h5").size(), "out/total.csv");
  write_text(dir_ / "graph.yaml", g);
  ProcessResult c = run_spillway({"validate", "graph.yaml"}, dir_.path());
  EXPECT_EQ(c.exit_code, 2);
  EXPECT_NE(c.err.find("holds only tables, and the input is a scalar"), std::string::npos) << c.err;
}

TEST_F(Engine, FailingNodeStopsTheRunWithItsNameAndHint) {
  write_text(dir_ / "graph.yaml",
             with_nodes("  boom:\n    type: test.Explode\n    inputs: {in: doubled.out}\n    params: {when: compute}\n"));
  RunResult r = run({"--target", "boom"});
  EXPECT_EQ(r.proc.exit_code, 1);
  EXPECT_NE(r.proc.err.find("node 'boom'"), std::string::npos) << r.proc.err;
  EXPECT_NE(r.proc.err.find("hint:"), std::string::npos) << r.proc.err;
  EXPECT_TRUE(entries_of("test.Explode").empty());
  EXPECT_FALSE(r.report.at("error").is_null());
}

TEST_F(Engine, MissingFrameRangeIsAUsageError) {
  std::string g = kGraph;
  g.erase(g.find("frames: 0:4\n"), std::string("frames: 0:4\n").size());
  write_text(dir_ / "graph.yaml", g);
  RunResult r = run({});
  EXPECT_EQ(r.proc.exit_code, 2);
  EXPECT_NE(r.proc.err.find("--frames"), std::string::npos) << r.proc.err;
}

TEST_F(Engine, PlanShowsWhatWouldRunWithoutRunning) {
  ProcessResult p = run_spillway({"plan", "graph.yaml"}, dir_.path());
  ASSERT_EQ(p.exit_code, 0) << p.err;
  EXPECT_NE(p.out.find("skipped (not needed)"), std::string::npos) << p.out;
  EXPECT_FALSE(fs::exists(dir_ / ".spillway"));
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  ASSERT_EQ(run({}).proc.exit_code, 0);
  ProcessResult p2 = run_spillway({"plan", "graph.yaml", "--set", "base.value=9"}, dir_.path());
  ASSERT_EQ(p2.exit_code, 0) << p2.err;
  EXPECT_NE(p2.out.find("not loaded (downstream cached)"), std::string::npos) << p2.out;
  EXPECT_NE(p2.out.find("5 run"), std::string::npos) << p2.out;
}

TEST_F(Engine, PluginsLoadFromOptionAndSearchPathAndAreChecked) {
  ProcessResult none = run_spillway({"validate", "graph.yaml"}, dir_.path(), /*with_plugin=*/false);
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("unknown node type 'test.Constant'"), std::string::npos) << none.err;
  EXPECT_NE(none.err.find("--plugin"), std::string::npos) << none.err;
  setenv("SPILLWAY_PLUGIN_PATH", fs::path(test_plugin()).parent_path().c_str(), 1);
  ProcessResult via_path = run_spillway({"validate", "graph.yaml"}, dir_.path(), false);
  unsetenv("SPILLWAY_PLUGIN_PATH");
  EXPECT_EQ(via_path.exit_code, 0) << via_path.err;
  ProcessResult listed = run_spillway({"nodes"}, dir_.path());
  EXPECT_NE(listed.out.find("test.Noise"), std::string::npos);
  EXPECT_NE(listed.out.find("plugin "), std::string::npos);
  // A shared object that is not a Spillway plugin is refused clearly.
  write_text(dir_ / "not_a_plugin.so", "this is not an ELF file");
  ProcessResult bad = run_spillway({"--plugin", (dir_ / "not_a_plugin.so").string(), "nodes"}, dir_.path(), false);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("cannot load plugin"), std::string::npos) << bad.err;
}

TEST_F(Engine, CacheLsGcClear) {
  ASSERT_EQ(run({}).proc.exit_code, 0);
  ProcessResult ls = run_spillway({"cache", "ls", "graph.yaml"}, dir_.path());
  ASSERT_EQ(ls.exit_code, 0) << ls.err;
  EXPECT_NE(ls.out.find("test.Noise"), std::string::npos) << ls.out;
  ProcessResult lsj = run_spillway({"cache", "ls", "--json", "--cache-dir", ".spillway/cache"}, dir_.path());
  ASSERT_EQ(lsj.exit_code, 0);
  std::size_t before = json::parse(lsj.out).size();
  EXPECT_EQ(before, 1u + 1 + 1 + 1 + 5 * 4 + 1);  // base doubled noise total, 5 frames x 4, write_total
  ProcessResult gc = run_spillway({"cache", "gc", "--max-size", "100K", "--cache-dir", ".spillway/cache"}, dir_.path());
  ASSERT_EQ(gc.exit_code, 0) << gc.err;
  std::size_t after = json::parse(run_spillway({"cache", "ls", "--json", "graph.yaml"}, dir_.path()).out).size();
  EXPECT_LT(after, before);
  ProcessResult clear = run_spillway({"cache", "clear", "graph.yaml"}, dir_.path());
  ASSERT_EQ(clear.exit_code, 0);
  EXPECT_EQ(json::parse(run_spillway({"cache", "ls", "--json", "graph.yaml"}, dir_.path()).out).size(), 0u);
  EXPECT_EQ(run_spillway({"cache", "gc", "graph.yaml"}, dir_.path()).exit_code, 2);  // --max-size required
}

TEST_F(Engine, SweepTabulatesEveryPointAndReusesTheCache) {
  ProcessResult s = run_spillway({"sweep", "graph.yaml", "--vary", "base.value=1,2,3", "--vary", "noise.count=1000,2000",
                                  "--out", "study", "--quiet"},
                                 dir_.path());
  ASSERT_EQ(s.exit_code, 0) << s.err;
  json doc = json::parse(read_text(dir_ / "study.json"));
  ASSERT_EQ(doc.at("rows").size(), 6u);
  // noise depends only on count: computed twice in six points, hit otherwise.
  int noise_runs = 0;
  for (const auto& row : doc.at("rows")) noise_runs += row.at("nodes").at("noise").at("status") == "run";
  EXPECT_EQ(noise_runs, 2);
  // The metric of a cached stage is still reported (from the entry's manifest).
  for (const auto& row : doc.at("rows")) EXPECT_TRUE(row.at("nodes").at("doubled").contains("metrics")) << row.dump();
  std::string csv = read_text(dir_ / "study.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 7);
  EXPECT_EQ(csv.rfind("point,base.value,noise.count,status,wall_seconds", 0), 0u) << csv;
  EXPECT_NE(csv.find("doubled:factor"), std::string::npos) << csv;
  EXPECT_EQ(doc.at("rows")[0].at("params").at("noise.count"), 1000);
  ProcessResult bad = run_spillway({"sweep", "graph.yaml", "--vary", "base.valu=1,2"}, dir_.path());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("did you mean 'value'"), std::string::npos) << bad.err;
}

TEST_F(Engine, ValidateChecksTargetsAndFramesWhenGiven) {
  ProcessResult ok = run_spillway({"validate", "graph.yaml", "--target", "row", "--frames", "3:4"}, dir_.path());
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  ProcessResult bad = run_spillway({"validate", "graph.yaml", "--target", "rw"}, dir_.path());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("target names unknown node 'rw'"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("did you mean 'row'"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir_ / ".spillway"));  // validate never touches the cache
}

TEST_F(Engine, DotNamesEveryEdge) {
  ProcessResult d = run_spillway({"dot", "graph.yaml"}, dir_.path());
  ASSERT_EQ(d.exit_code, 0) << d.err;
  EXPECT_NE(d.out.find("\"base\" -> \"doubled\""), std::string::npos) << d.out;
  EXPECT_NE(d.out.find("\"row\" -> \"write_rows\""), std::string::npos) << d.out;
}

TEST_F(Engine, EveryCommandHasHelp) {
  for (std::vector<std::string> cmd : std::vector<std::vector<std::string>>{
           {"--help"}, {"run", "--help"}, {"plan", "--help"}, {"validate", "--help"}, {"nodes", "--help"},
           {"sweep", "--help"}, {"cache", "--help"}, {"dot", "--help"}}) {
    ProcessResult r = run_spillway(cmd, dir_.path());
    EXPECT_EQ(r.exit_code, 0) << cmd[0];
    EXPECT_NE(r.out.find("usage"), std::string::npos) << cmd[0] << ": " << r.out;
  }
  // `spillway help CMD` prints CMD's own help, not the general usage.
  for (const std::string cmd : {"run", "sweep", "cache"}) {
    ProcessResult help = run_spillway({"help", cmd}, dir_.path());
    ProcessResult own = run_spillway({cmd, "--help"}, dir_.path());
    EXPECT_EQ(help.exit_code, 0) << cmd;
    EXPECT_EQ(help.out, own.out) << cmd;
    EXPECT_NE(help.out.find("usage: spillway " + cmd), std::string::npos) << help.out;
  }
  EXPECT_EQ(run_spillway({"frobnicate"}, dir_.path()).exit_code, 2);
  EXPECT_EQ(run_spillway({"run", "graph.yaml", "--frames", "9:1"}, dir_.path()).exit_code, 2);
  EXPECT_EQ(run_spillway({"run", "graph.yaml", "--bogus"}, dir_.path()).exit_code, 2);
}

}  // namespace

namespace {

TEST(Docs, NodeReferenceIsUpToDate) {
  TempDir dir;
  unsetenv("SPILLWAY_PLUGIN_PATH");
  ProcessResult r = run_spillway({"nodes", "--markdown"}, dir.path(), /*with_plugin=*/false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, read_text(source_dir() / "docs/nodes.md"))
      << "docs/nodes.md is stale: regenerate it with `build/bin/spillway nodes --markdown > docs/nodes.md`";
}

}  // namespace
