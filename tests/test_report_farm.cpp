// What a render farm reads of a run: the report's files (path, bytes, checksum), the program's
// version, start time, host, peak memory, threads and command line, from real runs of the real
// program; and the progress line's elapsed time, rate and ETA on a real pseudo-terminal.
#include <gtest/gtest.h>
#include <unistd.h>
#include <xxhash.h>

#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <string>

#include "spillway/version.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

// Per-frame tables to CSV and a static scalar to HDF5: both kinds of Writer item.
constexpr const char* kGraph = R"(spillway: 1
frames: 0:3
nodes:
  clock: {type: test.Ramp}
  row:
    type: test.ToTable
    inputs: {in: clock.out}
  write_rows:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/row.{frame:04d}.csv"}
  base:
    type: test.Constant
    params: {value: 2}
  write_base:
    type: Writer
    inputs: {value: base.out}
    params: {path: out/base.h5}
outputs: [write_rows, write_base]
)";

/// XXH3-64 of a file's bytes as `xxhsum -H3` prints it, computed here rather than by the engine.
std::string xxh3_of(const fs::path& file) {
  const std::string bytes = read_text(file);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016" PRIx64, static_cast<std::uint64_t>(XXH3_64bits(bytes.data(), bytes.size())));
  return hex;
}

std::string utc_now() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buf;
}

json run_with_report(const TempDir& dir, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"run", "g.yaml", "--quiet", "--report", "report.json"};
  args.insert(args.end(), extra.begin(), extra.end());
  const auto r = run_spillway(args, dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return json::parse(read_text(dir / "report.json"));
}

TEST(ReportFarm, ListsEveryFileWrittenWithItsSizeAndChecksum) {
  TempDir dir;
  write_text(dir / "g.yaml", kGraph);
  const json report = run_with_report(dir);
  const json& files = report.at("files");

  // Exactly the files under out/, each once, each as it is on disk.
  std::set<std::string> on_disk, listed;
  for (const auto& entry : fs::directory_iterator(dir / "out")) on_disk.insert(fs::canonical(entry.path()).string());
  ASSERT_EQ(files.size(), 5u) << files.dump(2);
  for (const auto& f : files) {
    const fs::path path = f.at("path").get<std::string>();
    ASSERT_TRUE(fs::is_regular_file(path)) << path;
    listed.insert(fs::canonical(path).string());
    EXPECT_EQ(f.at("bytes").get<std::uint64_t>(), fs::file_size(path)) << path;
    EXPECT_EQ(f.at("xxh3_64").get<std::string>(), xxh3_of(path)) << path;
    EXPECT_TRUE(f.at("written").get<bool>()) << path;
  }
  EXPECT_EQ(listed, on_disk);

  // Which node wrote each, for which frame; sorted by path.
  EXPECT_EQ(files[0].at("node"), "write_base");
  EXPECT_TRUE(files[0].at("frame").is_null());
  for (int k = 0; k < 4; ++k) {
    const json& f = files[1 + k];
    EXPECT_EQ(f.at("node"), "write_rows");
    EXPECT_EQ(f.at("frame"), k);
    EXPECT_EQ(fs::path(f.at("path").get<std::string>()).filename(), "row.000" + std::to_string(k) + ".csv");
  }
}

TEST(ReportFarm, ARerunListsTheFilesItFoundAsWrittenAndAChangedOneAsRewritten) {
  TempDir dir;
  write_text(dir / "g.yaml", kGraph);
  const json first = run_with_report(dir);
  write_text(dir / "out/row.0002.csv", "edited\n");
  const json second = run_with_report(dir);
  ASSERT_EQ(second.at("files").size(), first.at("files").size());
  for (std::size_t i = 0; i < second.at("files").size(); ++i) {
    const json& f = second.at("files")[i];
    const bool rewritten = fs::path(f.at("path").get<std::string>()).filename() == "row.0002.csv";
    EXPECT_EQ(f.at("written").get<bool>(), rewritten) << f.dump();
    EXPECT_EQ(f.at("xxh3_64"), first.at("files")[i].at("xxh3_64"));  // the same content again
    EXPECT_EQ(f.at("xxh3_64").get<std::string>(), xxh3_of(f.at("path").get<std::string>()));
  }
}

TEST(ReportFarm, SaysWhichProgramRanWhereWhenWithWhatAndHowMuchMemory) {
  TempDir dir;
  write_text(dir / "g.yaml", kGraph);
  const std::string before = utc_now();
  const json report = run_with_report(dir, {"--threads", "2"});
  const std::string after = utc_now();

  EXPECT_EQ(report.at("version").get<std::string>(), spillway::version());
  const std::string start = report.at("start_time").get<std::string>();
  EXPECT_TRUE(std::regex_match(start, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)"))) << start;
  EXPECT_LE(before, start);  // ISO 8601 in UTC sorts as text
  EXPECT_LE(start, after);

  char host[256] = {};
  ASSERT_EQ(gethostname(host, sizeof host - 1), 0);
  EXPECT_EQ(report.at("host").get<std::string>(), host);
  EXPECT_EQ(report.at("threads").get<int>(), 2);

  // The whole argv, as the test started it (run_spillway adds the plugin).
  const std::vector<std::string> expected = {spillway::testing::spillway_bin(), "--plugin",
                                             spillway::testing::test_plugin(),  "run",
                                             "g.yaml",                          "--quiet",
                                             "--report",                        "report.json",
                                             "--threads",                       "2"};
  EXPECT_EQ(report.at("command_line").get<std::vector<std::string>>(), expected);

  // A process with the engine and its libraries loaded holds megabytes, and this one no more than a few hundred.
  const auto peak = report.at("peak_memory_bytes").get<std::uint64_t>();
  EXPECT_GT(peak, 4u << 20);
  EXPECT_LT(peak, 1ull << 30);
}

TEST(ReportFarm, PeakMemoryGrowsWithWhatTheRunHolds) {
  // A run that holds an array of 32 Mi floats (128 MiB) peaks at least about that much higher than one that does not.
  TempDir small, large;
  const std::string graph = R"(spillway: 1
nodes:
  noise:
    type: test.Noise
    params: {count: COUNT}
  write:
    type: Writer
    inputs: {value: noise.out}
    params: {path: out/noise.h5}
outputs: [write]
)";
  auto with_count = [&](const char* count) {
    std::string g = graph;
    g.replace(g.find("COUNT"), 5, count);
    return g;
  };
  write_text(small / "g.yaml", with_count("16"));
  write_text(large / "g.yaml", with_count("33554432"));
  const auto a = run_with_report(small, {"--cache", "off"}).at("peak_memory_bytes").get<std::uint64_t>();
  const json big = run_with_report(large, {"--cache", "off"});
  const auto b = big.at("peak_memory_bytes").get<std::uint64_t>();
  EXPECT_GT(b, a + (100ull << 20)) << "small " << a << ", large " << b;
  EXPECT_EQ(big.at("files").at(0).at("bytes").get<std::uint64_t>(), fs::file_size(large / "out/noise.h5"));
}

TEST(ReportFarm, ADistributedRunListsTheFilesOfEveryRank) {
  if (std::system("command -v mpirun >/dev/null 2>&1") != 0) GTEST_SKIP() << "mpirun is not installed";
  setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);  // as tests/test_mpi.cpp: root in CI containers, no CMA
  setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  setenv("OMPI_MCA_btl_vader_single_copy_mechanism", "none", 1);
  TempDir dir;
  write_text(dir / "g.yaml", kGraph);
  const auto r = spillway::testing::Child({"run", "g.yaml", "--quiet", "--report", "report.json"}, dir.path(), true,
                                          {"mpirun", "-n", "2", "--oversubscribe"})
                     .wait();
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json report = json::parse(read_text(dir / "report.json"));
  ASSERT_EQ(report.at("ranks"), 2);
  // Frames 0:1 on rank 0, 2:3 on rank 1, the static writer on one of them: all five, once each.
  ASSERT_EQ(report.at("files").size(), 5u) << report.at("files").dump(2);
  std::set<std::int64_t> frames;
  for (const auto& f : report.at("files")) {
    const fs::path path = f.at("path").get<std::string>();
    ASSERT_TRUE(fs::is_regular_file(path)) << path;
    EXPECT_EQ(f.at("bytes").get<std::uint64_t>(), fs::file_size(path));
    EXPECT_EQ(f.at("xxh3_64").get<std::string>(), xxh3_of(path));
    if (!f.at("frame").is_null()) frames.insert(f.at("frame").get<std::int64_t>());
  }
  EXPECT_EQ(frames, (std::set<std::int64_t>{0, 1, 2, 3}));
  EXPECT_GT(report.at("peak_memory_bytes").get<std::uint64_t>(), 4u << 20);
}

/// Runs spillway on a pseudo-terminal (util-linux `script`), so that it draws its progress line;
/// returns what the terminal received.
std::string run_on_terminal(const TempDir& dir, const std::string& args) {
  const std::string command = "cd '" + dir.path().string() + "' && script -qec \"'" +
                              spillway::testing::spillway_bin() + "' --plugin '" + spillway::testing::test_plugin() +
                              "' " + args + "\" /dev/null 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {};
  std::string out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
  pclose(pipe);
  return out;
}

TEST(ReportFarm, ProgressOnATerminalShowsElapsedTimeRateAndEta) {
  if (std::system("command -v script >/dev/null 2>&1") != 0) GTEST_SKIP() << "util-linux's script is not installed";
  TempDir dir;
  // A static node of 1.6 s, then 16 frames of 0.15 s on one thread (about 2.4 s): each long
  // enough for a rate (shown after 1 s).
  write_text(dir / "g.yaml", R"(spillway: 1
frames: 0:15
nodes:
  base: {type: test.Constant}
  nap:
    type: test.Sleep
    inputs: {in: base.out}
    params: {seconds: 1.6, marker: nap.started}
  write_nap:
    type: Writer
    inputs: {value: nap.out}
    params: {path: out/nap.h5}
  clock: {type: test.Ramp}
  slow:
    type: test.Sleep
    inputs: {in: clock.out}
    params: {seconds: 0.15}
  row:
    type: test.ToTable
    inputs: {in: slow.out}
  write:
    type: Writer
    inputs: {value: row.out}
    params: {path: "out/row.{frame:04d}.csv"}
outputs: [write_nap, write]
)");
  const std::string out = run_on_terminal(dir, "run g.yaml --cache off --threads 1");
  ASSERT_NE(out.find("spillway: finished"), std::string::npos) << out;
  // "frames 9/16  1s elapsed  6.1 frames/s  ETA 1s": a measured rate and a time left.
  const std::regex frames(R"(frames (\d+)/16  (\d+s|\d+:\d\d) elapsed  ([0-9.]+) frames/s  ETA (\d+s|\d+:\d\d))");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, frames)) << out;
  const double rate = std::stod(m[3].str());
  EXPECT_GT(rate, 2.0);  // at most 6.7 frames/s of 0.15 s sleeps, at least a third of it on a busy machine
  EXPECT_LT(rate, 7.0);
  // A node that reports its own progress gets an ETA of its own: "[nap]  80.0%  1s elapsed  ETA 0s".
  EXPECT_TRUE(std::regex_search(out, std::regex(R"(\[nap\] +\d+\.\d%  (\d+s|\d+:\d\d) elapsed  ETA \d+s)"))) << out;
}

TEST(ReportFarm, NoProgressLineWithoutATerminal) {
  TempDir dir;
  write_text(dir / "g.yaml", kGraph);
  const auto r = run_spillway({"run", "g.yaml"}, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("elapsed"), std::string::npos) << r.err;
}

}  // namespace
