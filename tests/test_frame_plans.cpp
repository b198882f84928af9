// Plans and runs whose cost follows what is computed, not the requested range (issue 15) and
// per-frame values that go with their frame (issue 16): the real program on real graphs, the
// report's counts and peak memory. Figures (time) are measured in bench/, not here.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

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

// The frame index of each node type's cache folder (<cache>/<Type>/.frames, docs/formats.md),
// which a plan reads instead of the manifests of the entries it has lines for.
class FrameIndex : public FramePlans {
 protected:
  fs::path cache() const { return dir_ / ".spillway/cache"; }
  // The per-frame node types of kGraph, each with entries after a run.
  static std::vector<std::string> types() { return {"test.Ramp", "test.Add", "test.ToTable", "Writer"}; }

  // The disk hits, runs and elisions of every node of a plan of the whole range.
  std::map<std::string, std::vector<std::int64_t>> huge_plan(std::string* warnings = nullptr) {
    const json report = report_of("plan", {"--frames", "0:999999999"});
    std::map<std::string, std::vector<std::int64_t>> counts;
    for (const auto& n : report.at("nodes"))
      counts[n.at("name")] = {n.at("disk_hits").get<std::int64_t>(), n.at("ran").get<std::int64_t>(),
                              n.at("elided").get<std::int64_t>()};
    if (warnings) *warnings = report.at("warnings").dump();
    return counts;
  }

  // key -> frame ("-" for none) of every line of a type's index, the check field's form checked.
  std::map<std::string, std::string> index_of(const std::string& type, std::size_t* lines = nullptr) const {
    std::istringstream in(read_text(cache() / type / ".frames"));
    std::map<std::string, std::string> out;
    std::size_t count = 0;
    for (std::string line; std::getline(in, line); ++count) {
      std::istringstream fields(line);
      std::string key, frame, check;
      fields >> key >> frame >> check;
      EXPECT_EQ(check.size(), 16u) << line;
      out[key] = frame;
    }
    if (lines) *lines = count;
    return out;
  }

  // key -> frame ("-" for none) of every entry of a type, from the manifests.
  std::map<std::string, std::string> entries_of(const std::string& type) const {
    std::map<std::string, std::string> out;
    for (const auto& e : fs::directory_iterator(cache() / type)) {
      if (e.path().filename().string().front() == '.') continue;
      const json m = json::parse(read_text(e.path() / "manifest.json"));
      out[e.path().filename().string()] = m.at("frame").is_null() ? "-" : std::to_string(m.at("frame").get<int>());
    }
    return out;
  }

  // The entries of frame `frame` of a type.
  std::vector<fs::path> entries_of_frame(const std::string& type, int frame) const {
    std::vector<fs::path> out;
    for (const auto& [key, f] : entries_of(type))
      if (f == std::to_string(frame)) out.push_back(cache() / type / key);
    return out;
  }

  // Every file and folder under the cache with its size and modification time.
  std::map<std::string, std::pair<std::uintmax_t, std::int64_t>> cache_tree() const {
    std::map<std::string, std::pair<std::uintmax_t, std::int64_t>> out;
    for (const auto& e : fs::recursive_directory_iterator(cache())) {
      const auto size = e.is_regular_file() ? e.file_size() : 0;
      out[e.path().string()] = {size, e.last_write_time().time_since_epoch().count()};
    }
    return out;
  }
};

TEST_F(FrameIndex, EachStoredEntryHasALineWithItsFrame) {
  report_of("run", {"--frames", "0:9"});
  for (const auto& type : types()) {
    SCOPED_TRACE(type);
    std::size_t lines = 0;
    const auto index = index_of(type, &lines);
    EXPECT_EQ(index, entries_of(type));
    EXPECT_EQ(lines, index.size()) << "one line per entry";
  }
  const auto gather = index_of("test.Gather");  // a static entry: "-"
  EXPECT_EQ(gather, entries_of("test.Gather"));
  ASSERT_EQ(gather.size(), 1u);
  EXPECT_EQ(gather.begin()->second, "-");
}

// The frames a plan looks at come from the index: frame 5 of write_rows, the only entry of frame
// 5 left, with its manifest made unreadable, is still planned (and found unusable), whereas
// reading the manifests would not have found that it holds frame 5.
TEST_F(FrameIndex, APlanTakesTheFramesFromTheIndexNotTheManifests) {
  report_of("run", {"--frames", "0:9"});
  for (const char* type : {"test.Ramp", "test.Add", "test.ToTable"})
    for (const auto& e : entries_of_frame(type, 5)) fs::remove_all(e);  // their lines stay: stale
  const auto writer = entries_of_frame("Writer", 5);
  ASSERT_EQ(writer.size(), 1u);
  write_text(writer[0] / "manifest.json", "{not json");
  std::string warnings;
  const auto plan = huge_plan(&warnings);
  EXPECT_NE(warnings.find("write_rows' frame 5 is unusable"), std::string::npos) << warnings;
  EXPECT_EQ(plan.at("write_rows")[0], 9);  // the other nine frames are hits
  EXPECT_EQ(plan.at("row")[0] + plan.at("shifted")[0] + plan.at("clock")[0], 0);  // all elided or run
  EXPECT_EQ(plan.at("clock")[2], 9);
}

// No index (an older cache), part of one, or lines of entries since removed: the plan is the one the
// manifests give; `plan` writes no line, and a run adds the missing ones.
TEST_F(FrameIndex, MissingAndStaleLinesPlanAsTheManifestsSay) {
  report_of("run", {"--frames", "0:9"});
  const auto full = huge_plan();
  for (const auto& type : types()) fs::remove(cache() / type / ".frames");
  EXPECT_EQ(huge_plan(), full);
  for (const auto& type : types()) EXPECT_FALSE(fs::exists(cache() / type / ".frames")) << "plan wrote " << type;
  report_of("run", {"--frames", "0:9"});  // all hits: only the lines are written
  for (const auto& type : types()) EXPECT_EQ(index_of(type), entries_of(type)) << type;

  // Half of each index gone, and frame 3's entries removed (their lines stale).
  for (const auto& type : types()) {
    const std::string text = read_text(cache() / type / ".frames");
    std::size_t cut = 0;
    for (int k = 0; k < 5; ++k) cut = text.find('\n', cut) + 1;
    write_text(cache() / type / ".frames", text.substr(0, cut));
    for (const auto& e : entries_of_frame(type, 3)) fs::remove_all(e);
  }
  const auto partial = huge_plan();
  EXPECT_EQ(partial.at("write_rows")[0], 9);
  EXPECT_EQ(partial.at("write_rows")[1], full.at("write_rows")[1] + 1);
  for (const auto& type : types()) fs::remove(cache() / type / ".frames");
  EXPECT_EQ(huge_plan(), partial);  // as the manifests alone say
}

// Garbage, torn lines, an edited frame, a huge line, a folder or a FIFO for the index: never a
// crash, a hang or another plan; each bad line counts as missing.
TEST_F(FrameIndex, CorruptIndexesPlanAsNoIndex) {
  report_of("run", {"--frames", "0:9"});
  const auto good = huge_plan();
  std::map<std::string, std::string> saved;
  for (const auto& type : types()) saved[type] = read_text(cache() / type / ".frames");
  const auto edit_frame_5 = [](const std::string& text) {  // "KEY 5 CHECK" -> "KEY 500 CHECK", check kept
    std::string out;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
      const std::size_t a = line.find(' '), b = line.rfind(' ');
      out += (line.substr(a + 1, b - a - 1) == "5" ? line.substr(0, a) + " 500" + line.substr(b) : line) + "\n";
    }
    return out;
  };
  const std::vector<std::pair<std::string, std::function<void(const fs::path&, const std::string&)>>> modes = {
      {"random bytes", [](const fs::path& f, const std::string&) {
         std::string junk;
         for (int k = 0; k < 5000; ++k) junk.push_back(static_cast<char>((k * 7919) % 256));
         write_text(f, junk);
       }},
      {"frame edited", [&](const fs::path& f, const std::string& text) { write_text(f, edit_frame_5(text)); }},
      {"torn lines", [](const fs::path& f, const std::string& text) {
         std::string torn;
         for (std::size_t k = 0; k < text.size(); k += 40) torn += text.substr(k, 25);  // lines glued, cut
         write_text(f, torn);
       }},
      {"one huge line", [](const fs::path& f, const std::string& text) { write_text(f, std::string(1 << 22, '7') + text); }},
      {"empty", [](const fs::path& f, const std::string&) { write_text(f, ""); }},
      {"a folder", [](const fs::path& f, const std::string&) { fs::create_directory(f); }},
      {"a FIFO", [](const fs::path& f, const std::string&) { ASSERT_EQ(::mkfifo(f.c_str(), 0644), 0); }},
  };
  for (const auto& [name, corrupt] : modes) {
    SCOPED_TRACE(name);
    for (const auto& type : types()) {
      fs::remove_all(cache() / type / ".frames");
      corrupt(cache() / type / ".frames", saved[type]);
    }
    EXPECT_EQ(huge_plan(), good);
  }
}

// Two runs storing into one cache at once append whole lines: every entry of each has its line.
TEST_F(FrameIndex, ConcurrentRunsAppendWholeLines) {
  Child a({"run", "graph.yaml", "--frames", "0:149", "--quiet", "--target", "write_rows"}, dir_.path());
  Child b({"run", "graph.yaml", "--frames", "100:249", "--quiet", "--target", "write_rows"}, dir_.path());
  const ProcessResult ra = a.wait(), rb = b.wait();
  ASSERT_EQ(ra.exit_code, 0) << ra.err;
  ASSERT_EQ(rb.exit_code, 0) << rb.err;
  for (const auto& type : types()) {
    SCOPED_TRACE(type);
    std::size_t lines = 0;
    EXPECT_EQ(index_of(type, &lines), entries_of(type));
    EXPECT_EQ(entries_of(type).size(), 250u);
    EXPECT_GE(lines, 250u);
  }
}

// `--cache read-only` and `plan` write nothing in the cache folder, an index included.
TEST_F(FrameIndex, ReadOnlyRunsAndPlansWriteNoIndex) {
  report_of("run", {"--frames", "0:4"});
  for (const auto& type : types()) fs::remove(cache() / type / ".frames");
  const auto before = cache_tree();
  report_of("run", {"--frames", "0:9", "--cache", "read-only"});  // reads five frames, computes five
  EXPECT_TRUE(fs::exists(dir_ / "out/row.0009.csv"));
  EXPECT_EQ(cache_tree(), before);
  report_of("plan", {"--frames", "0:999999999"});
  report_of("plan", {"--frames", "0:999999999", "--cache", "read-only"});
  EXPECT_EQ(cache_tree(), before);
}

// gc and clear rewrite the indexes from the entries that remain: garbage and stale lines go.
TEST_F(FrameIndex, GcAndClearRewriteTheIndex) {
  report_of("run", {"--frames", "0:9"});
  for (const auto& type : types()) {
    std::ofstream(cache() / type / ".frames", std::ios::app) << "garbage line\n"
                                                              << "0123456789abcdef0123456789abcdef 7 0000000000000000\n";
    for (const auto& e : entries_of_frame(type, 8)) fs::remove_all(e);
  }
  ASSERT_EQ(run_spillway({"cache", "gc", "graph.yaml", "--max-size", "1T"}, dir_.path()).exit_code, 0);
  for (const auto& type : types()) {
    SCOPED_TRACE(type);
    std::size_t lines = 0;
    EXPECT_EQ(index_of(type, &lines), entries_of(type));
    EXPECT_EQ(lines, entries_of(type).size());
    EXPECT_EQ(entries_of(type).size(), 9u);
  }
  const ProcessResult ls = run_spillway({"cache", "ls", "graph.yaml", "--json"}, dir_.path());
  double total = 0;
  for (const auto& e : json::parse(ls.out)) total += e.at("bytes").get<double>();
  const std::string half = std::to_string(static_cast<long long>(total / 2));
  ASSERT_EQ(run_spillway({"cache", "gc", "graph.yaml", "--max-size", half}, dir_.path()).exit_code, 0);
  std::size_t left = 0;
  for (const auto& type : types()) {
    left += entries_of(type).size();
    if (fs::exists(cache() / type / ".frames")) EXPECT_EQ(index_of(type), entries_of(type)) << type;
    else EXPECT_TRUE(entries_of(type).empty()) << type;
  }
  EXPECT_LT(left, 36u) << "gc removed nothing: the test says nothing";
  EXPECT_GT(left, 0u) << "gc removed everything: the test says little";
  ASSERT_EQ(run_spillway({"cache", "clear", "graph.yaml"}, dir_.path()).exit_code, 0);
  for (const auto& type : types()) EXPECT_FALSE(fs::exists(cache() / type / ".frames")) << type;
  EXPECT_EQ(huge_plan().at("write_rows")[0], 0);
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
