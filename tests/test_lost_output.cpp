// Output that must not be lost or left behind (issue 15): paths that are not UTF-8, corrupt
// manifests, report paths that are folders, temporaries of killed runs, names near NAME_MAX,
// a read-only cache, two runs sharing one cache, and the program's library search path. Every
// test drives the real program on real files and folders.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "process_util.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

// A per-frame chain ending in a Writer; `path` is written into the YAML as it is (any bytes).
std::string chain_graph(const std::string& path, const std::string& frames = "0:2") {
  return "spillway: 1\nframes: " + frames +
         "\nnodes:\n"
         "  clock: {type: test.Ramp}\n"
         "  row: {type: test.ToTable, inputs: {in: clock.out}}\n"
         "  write: {type: Writer, inputs: {value: row.out}, params: {path: \"" + path + "\"}}\n"
         "outputs: [write]\n";
}

json read_json(const fs::path& file) { return json::parse(read_text(file)); }

std::int64_t total(const json& report, const char* field) { return report.at("totals").at(field).get<std::int64_t>(); }

const json& node_of(const json& report, const std::string& name) {
  for (const auto& n : report.at("nodes"))
    if (n.at("name") == name) return n;
  throw std::runtime_error("no node " + name + " in the report");
}

std::vector<fs::path> manifests(const fs::path& cache) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(cache))
    if (e.path().filename() == "manifest.json") out.push_back(e.path());
  return out;
}

// ---- Paths that are not UTF-8

TEST(NonUtf8, LatinOneFolderAndRawBytePathKeepTheReportAndTheCacheEntries) {
  TempDir tmp;
  const fs::path folder = tmp / "lat\xe9in";  // "latéin" in Latin-1: the byte 0xe9 alone is not UTF-8
  // A graph file is YAML, which must be UTF-8 (a raw 0xff in it is refused, naming the place): a path's raw
  // bytes come from the folder it lies in, or from the command line (--set), as a shell gives them.
  write_text(folder / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  const std::string raw_path = "write.path=out/row\xff.{frame:04d}.csv";
  for (const char* command : {"plan", "run"}) {
    auto r = run_spillway({command, (folder / "g.yaml").string(), "--quiet", "--set", raw_path, "--report",
                           (folder / "r.json").string()},
                          tmp.path());
    ASSERT_EQ(r.exit_code, 0) << command << ": " << r.err;
    const json report = read_json(folder / "r.json");  // the parser refuses text that is not UTF-8
    EXPECT_EQ(report.at("command"), command);
    EXPECT_NE(report.at("graph").get<std::string>().find("lat\\xe9in/g.yaml"), std::string::npos)
        << "the byte is written as \\xe9: " << report.at("graph");
    EXPECT_NE(report.at("cache").at("dir").get<std::string>().find("lat\\xe9in"), std::string::npos);
  }
  for (int f = 0; f <= 2; ++f) EXPECT_TRUE(fs::exists(folder / "out" / ("row\xff.000" + std::to_string(f) + ".csv")));
  const auto entries = manifests(folder / ".spillway" / "cache");
  EXPECT_EQ(entries.size(), 9u) << "three frames of clock, row and write";
  for (const auto& m : entries) {
    const json manifest = read_json(m);
    if (manifest.at("node_type") == "Writer") {
      EXPECT_NE(manifest.at("params").at("path").get<std::string>().find("row\\xff."), std::string::npos);
    }
  }
  auto again = run_spillway({"run", (folder / "g.yaml").string(), "--quiet", "--set", raw_path, "--report",
                             (folder / "r.json").string()},
                            tmp.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(total(read_json(folder / "r.json"), "ran"), 0) << "the second run finds every entry";
  EXPECT_TRUE(temporaries(tmp.path()).empty());
}

TEST(NonUtf8, SweepWritesItsTableWhateverBytesThePathsAndValuesHold) {
  // The table's JSON holds the graph's path, the varied values and each point's error: a Latin-1
  // folder, a --vary value and a --set path with a raw byte (the message that names the path holds
  // it) each ended the sweep with nlohmann's type_error 316 before its table was written.
  TempDir tmp;
  const fs::path folder = tmp / "lat\xe9in";
  write_text(folder / "g.yaml", chain_graph("out/row.{frame:04d}.csv", "0:1"));
  write_text(folder / "blocker", "a file where the Writer needs a folder\n");
  auto failing = run_spillway({"sweep", (folder / "g.yaml").string(), "--quiet", "--vary", "clock.step=1,2", "--set",
                               "write.path=blocker/row\xff.{frame:04d}.csv", "--out", (folder / "failing").string()},
                              tmp.path());
  EXPECT_EQ(failing.exit_code, 1) << failing.err;
  EXPECT_EQ(failing.err.find("type_error"), std::string::npos) << failing.err;
  const json failed = read_json(folder / "failing.json");  // the parser refuses text that is not UTF-8
  EXPECT_NE(failed.at("graph").get<std::string>().find("lat\\xe9in/g.yaml"), std::string::npos) << failed.at("graph");
  ASSERT_EQ(failed.at("rows").size(), 2u);
  for (const auto& row : failed.at("rows")) {
    EXPECT_EQ(row.at("status"), "failed");
    EXPECT_NE(row.at("error").get<std::string>().find("blocker/row\\xff.000"), std::string::npos) << row.at("error");
  }
  EXPECT_TRUE(fs::exists(folder / "failing.csv"));

  auto varied = run_spillway({"sweep", (folder / "g.yaml").string(), "--quiet", "--vary",
                              "write.path=out/a\xff.{frame:04d}.csv,out/b.{frame:04d}.csv", "--out",
                              (folder / "varied").string()},
                             tmp.path());
  ASSERT_EQ(varied.exit_code, 0) << varied.err;
  const json table = read_json(folder / "varied.json");
  EXPECT_EQ(table.at("vary").at("write.path").at(0), "out/a\\xff.{frame:04d}.csv");
  EXPECT_NE(table.at("rows").at(0).at("params").at("write.path").get<std::string>().find("out/a\\xff."),
            std::string::npos);
  EXPECT_TRUE(fs::exists(folder / "out" / "a\xff.0001.csv"));
  EXPECT_TRUE(fs::exists(folder / "out" / "b.0001.csv"));
  EXPECT_TRUE(temporaries(tmp.path()).empty());
}

TEST(NonUtf8, ManifestOfRandomBytesIsAMissWithAWarning) {
  TempDir tmp;
  write_text(tmp / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  ASSERT_EQ(run_spillway({"run", "g.yaml", "--quiet"}, tmp.path()).exit_code, 0);
  // Not JSON, not UTF-8: what a crash or a bad disk leaves.
  const std::string garbage = "\xff\xfe\x80{\"key\xc3\x28: \x01\x02\xf0\x9f";
  for (const auto& m : manifests(tmp / ".spillway" / "cache")) write_text(m, garbage);
  auto r = run_spillway({"run", "g.yaml", "--quiet", "--report", "r.json"}, tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json report = read_json(tmp / "r.json");
  EXPECT_EQ(node_of(report, "write").at("ran"), 3) << "every unusable entry is recomputed";
  bool warned = false;
  for (const auto& w : report.at("warnings")) warned = warned || w.get<std::string>().find("manifest unreadable") != std::string::npos;
  EXPECT_TRUE(warned) << report.at("warnings");
  EXPECT_NE(r.err.find("manifest unreadable"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\xff'), std::string::npos) << "the message quotes the bytes escaped";
  auto again = run_spillway({"run", "g.yaml", "--quiet", "--report", "r.json"}, tmp.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(total(read_json(tmp / "r.json"), "ran"), 0) << "the entries were replaced";
}

// ---- The report's path

TEST(ReportPath, FolderIsRefusedBeforeRunningAndLeavesNothingBeside) {
  TempDir tmp;
  write_text(tmp / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  fs::create_directories(tmp / "reports");
  for (const std::string& report : {std::string("reports"), std::string("reports/"), std::string("missing/")}) {
    auto r = run_spillway({"run", "g.yaml", "--quiet", "--report", report}, tmp.path());
    EXPECT_EQ(r.exit_code, 2) << report << ": " << r.err;
    EXPECT_NE(r.err.find("--report: '" + report + "' is a folder"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("report.json"), std::string::npos) << "the hint names a file: " << r.err;
  }
  EXPECT_FALSE(fs::exists(tmp / "out")) << "nothing was run";
  EXPECT_TRUE(temporaries(tmp.path()).empty());
  EXPECT_TRUE(fs::is_empty(tmp / "reports"));
}

TEST(ReportPath, GraphFileIsRefused) {
  TempDir tmp;
  const std::string graph = chain_graph("out/row.{frame:04d}.csv");
  write_text(tmp / "g.yaml", graph);
  for (const char* command : {"run", "plan"}) {
    auto r = run_spillway({command, "g.yaml", "--quiet", "--report", "./g.yaml"}, tmp.path());
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("is the graph file itself"), std::string::npos) << r.err;
  }
  EXPECT_EQ(read_text(tmp / "g.yaml"), graph);
}

// ---- The Writer's temporaries

// A process id that is certainly not alive: a child that has exited and been reaped.
pid_t dead_pid() {
  pid_t pid = fork();
  if (pid == 0) _exit(0);
  int status = 0;
  waitpid(pid, &status, 0);
  return pid;
}

TEST(WriterTemporaries, LeftoversOfAKilledRunAreReclaimedAndNothingElse) {
  TempDir tmp;
  write_text(tmp / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  const auto old = fs::file_time_type::clock::now() - std::chrono::minutes(5);
  auto leftover = [&](const std::string& name, bool aged) {
    write_text(tmp / "out" / name, "half a file");
    if (aged) fs::last_write_time(tmp / "out" / name, old);
    return tmp / "out" / name;
  };
  const std::string dead = std::to_string(dead_pid()), alive = std::to_string(getpid());
  const fs::path stale = leftover(".row.0001.csv.tmp-" + dead + "-3f9a0c17d2e4b5a6", true);
  const fs::path shortened = leftover(".row~0123456789abcdef.tmp-" + dead + "-ab", true);
  const fs::path fresh = leftover(".row.0002.csv.tmp-" + dead + "-77", false);  // may be another machine's
  const fs::path live = leftover(".row.0000.csv.tmp-" + alive + "-1234abcd", true);
  const fs::path other = leftover(".notes.tmp-" + dead + "-xyz", true);  // not hex: not ours
  const fs::path plain = leftover("row.tmp-" + dead + "-ab", true);      // no leading dot: not ours
  auto r = run_spillway({"run", "g.yaml", "--quiet"}, tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_FALSE(fs::exists(shortened));
  for (const auto& kept : {fresh, live, other, plain}) EXPECT_TRUE(fs::exists(kept)) << kept;
  EXPECT_EQ(read_text(tmp / "out" / "row.0001.csv").find("half"), std::string::npos);
}

// ---- Cache entries in flight when a run was killed

TEST(CacheInFlight, FoldersOfAKilledRunAreReclaimedByTheNextRunThatStoresThere) {
  // A cache entry is written in <cache>/<Type>/.tmp-KEY-PID-SALT-N and renamed into place, and a
  // removed one renamed to .trash-... first: a kill -9 between leaves the folder, which only
  // `spillway cache gc` removed. The next run that stores an entry of the type takes back those whose
  // process is dead and which nothing changed for a minute, by the rule of the Writer's temporaries.
  TempDir tmp;
  write_text(tmp / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  const fs::path type_dir = tmp / ".spillway" / "cache" / "test.Ramp";
  const auto old = fs::file_time_type::clock::now() - std::chrono::minutes(5);
  const std::string key = "0123456789abcdef0123456789abcdef";
  auto leftover = [&](const std::string& name, bool data_aged, bool folder_aged) {
    const fs::path dir = type_dir / name;
    write_text(dir / "data.h5", "half an entry");
    if (data_aged) fs::last_write_time(dir / "data.h5", old);
    if (folder_aged) fs::last_write_time(dir, old);
    return dir;
  };
  const std::string dead = std::to_string(dead_pid()), alive = std::to_string(getpid());
  const fs::path stale = leftover(".tmp-" + key + "-" + dead + "-4711-0", true, true);
  const fs::path trash = leftover(".trash-" + key + "-" + dead + "-4711-3", true, true);
  const fs::path writing = leftover(".tmp-" + key + "-" + dead + "-4711-1", false, true);  // its data file is fresh
  const fs::path live = leftover(".tmp-" + key + "-" + alive + "-4711-2", true, true);
  const fs::path other = leftover(".tmp-notes", true, true);  // not of the cache's form: not ours

  // A read-only cache is never written to: it reclaims nothing.
  auto read_only = run_spillway({"run", "g.yaml", "--quiet", "--cache", "read-only"}, tmp.path());
  ASSERT_EQ(read_only.exit_code, 0) << read_only.err;
  EXPECT_TRUE(fs::exists(stale));

  auto r = run_spillway({"run", "g.yaml", "--quiet"}, tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_FALSE(fs::exists(trash));
  for (const auto& kept : {writing, live, other}) EXPECT_TRUE(fs::exists(kept)) << kept;
  std::size_t ramp_entries = 0;
  for (const auto& m : manifests(tmp / ".spillway" / "cache")) ramp_entries += m.parent_path().parent_path() == type_dir;
  EXPECT_EQ(ramp_entries, 3u) << "the run's own entries are stored beside";
}

TEST(WriterTemporaries, NameOf250BytesIsWritten) {
  TempDir tmp;
  const std::string name = std::string(246, 'w') + ".csv";  // legal: NAME_MAX is 255
  ASSERT_EQ(name.size(), 250u);
  write_text(tmp / "g.yaml",
             "spillway: 1\nnodes:\n  c: {type: test.Constant, params: {value: 2}}\n"
             "  t: {type: test.ToTable, inputs: {in: c.out}}\n"
             "  write: {type: Writer, inputs: {value: t.out}, params: {path: \"out/" + name + "\"}}\n"
             "outputs: [write]\n");
  auto r = run_spillway({"run", "g.yaml", "--quiet"}, tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / name));
  EXPECT_NE(read_text(tmp / "out" / name).find("2"), std::string::npos);
  EXPECT_TRUE(temporaries(tmp.path()).empty());
}

// ---- A read-only cache

// Every file and folder of `dir` with its size, modification time and content.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    std::ostringstream os;
    os << fs::last_write_time(e.path()).time_since_epoch().count();
    if (e.is_regular_file()) os << " " << e.file_size() << " " << read_text(e.path());
    out[fs::relative(e.path(), dir).string()] = os.str();
  }
  return out;
}

TEST(ReadOnlyCache, RunWritesNothingInTheCacheFolder) {
  TempDir tmp;
  write_text(tmp / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  ASSERT_EQ(run_spillway({"run", "g.yaml", "--quiet", "--frames", "0:1"}, tmp.path()).exit_code, 0);
  const fs::path cache = tmp / ".spillway" / "cache";
  const auto before = snapshot(cache);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a rewrite would show in the times
  // Frames 0 and 1 hit (loaded, checksums verified), frame 2 misses (computed, not stored).
  auto r = run_spillway({"run", "g.yaml", "--quiet", "--frames", "0:2", "--cache", "read-only", "--report", "r.json"},
                        tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json report = read_json(tmp / "r.json");
  EXPECT_EQ(node_of(report, "write").at("disk_hits"), 2);
  EXPECT_EQ(node_of(report, "write").at("ran"), 1);
  const auto after = snapshot(cache);
  EXPECT_EQ(before.size(), after.size()) << "no file or folder added or removed";
  for (const auto& [path, state] : before) EXPECT_EQ(after.count(path) ? after.at(path) : "(gone)", state) << path;
}

// ---- Two runs sharing one cache

TEST(ConcurrentRuns, SecondRunReusesWhatTheFirstComputedOrIsComputing) {
  TempDir tmp;
  // Twelve slow frames (0.25 s each). The second run starts just after the first and on one
  // thread, so it falls behind: most items it planned to compute are published by the first
  // run before it reaches them (it used to compute those again), the rest it waits for.
  write_text(tmp / "g.yaml",
             "spillway: 1\nframes: 0:11\nnodes:\n"
             "  clock: {type: test.Ramp}\n"
             "  slow: {type: test.Sleep, inputs: {in: clock.out}, params: {seconds: 0.25, marker: out/slow.started}}\n"
             "  row: {type: test.ToTable, inputs: {in: slow.out}}\n"
             "  write: {type: Writer, inputs: {value: row.out}, params: {path: \"out/row.{frame:04d}.csv\"}}\n"
             "outputs: [write]\n");
  Child first({"run", "g.yaml", "--quiet", "--threads", "2", "--report", "first.json"}, tmp.path());
  ASSERT_TRUE(wait_for_file(tmp / "out" / "slow.started", std::chrono::seconds(60)));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  Child second({"run", "g.yaml", "--quiet", "--threads", "1", "--report", "second.json"}, tmp.path());
  const auto a = first.wait(), b = second.wait();
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const json ra = read_json(tmp / "first.json"), rb = read_json(tmp / "second.json");
  std::int64_t computed = 0;
  for (const json* r : {&ra, &rb}) {
    const json& slow = node_of(*r, "slow");
    const auto obtained = slow.at("ran").get<std::int64_t>() + slow.at("disk_hits").get<std::int64_t>() +
                          slow.at("memory_hits").get<std::int64_t>() + slow.at("elided").get<std::int64_t>();
    EXPECT_EQ(obtained, 12) << "each run accounts for every frame";
    computed += slow.at("ran").get<std::int64_t>();
  }
  // One run alone computes 12; two that shared nothing would compute up to 24.
  EXPECT_GE(computed, 12);
  EXPECT_LE(computed, 13) << "first ran " << node_of(ra, "slow").at("ran") << ", second ran "
                          << node_of(rb, "slow").at("ran");
  for (int f = 0; f <= 11; ++f) EXPECT_TRUE(fs::exists(tmp / "out" / ("row.00" + std::string(f < 10 ? "0" : "") +
                                                                        std::to_string(f) + ".csv")));
}

// ---- The library search path

// The RUNPATH and RPATH entries of an ELF file, as readelf -d prints them.
std::vector<std::string> search_path(const fs::path& file) {
  const std::string command = "readelf -d '" + file.string() + "' 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run readelf");
  std::string text;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, pipe)) text.append(buf, n);
  if (pclose(pipe) != 0) throw std::runtime_error("readelf failed on " + file.string() + ": " + text);
  std::vector<std::string> entries;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.find("(RUNPATH)") == std::string::npos && line.find("(RPATH)") == std::string::npos) continue;
    const auto open = line.find('['), close = line.rfind(']');
    const std::string list = line.substr(open + 1, close - open - 1);
    std::size_t start = 0;
    for (std::size_t colon; (colon = list.find(':', start)) != std::string::npos; start = colon + 1)
      entries.push_back(list.substr(start, colon - start));
    entries.push_back(list.substr(start));
  }
  return entries;
}

TEST(LibrarySearchPath, ProgramAndLibrariesSearchNoRelativeFolder) {
  const fs::path program = spillway_bin();
  std::vector<fs::path> files = {program, test_plugin()};
  for (const auto& e : fs::directory_iterator(program.parent_path().parent_path() / "lib"))
    if (e.path().extension() == ".so") files.push_back(e.path());
  ASSERT_GE(files.size(), 8u) << "the program, the test plugin, core and the five families";
  for (const auto& file : files) {
    const auto entries = search_path(file);
    EXPECT_FALSE(entries.empty()) << file << " has no RUNPATH: it would not find libspillway_core";
    for (const auto& entry : entries) {
      // An empty entry is the current directory; a relative one is resolved against it.
      EXPECT_FALSE(entry.empty()) << file << " has an empty search path entry";
      EXPECT_TRUE(entry.starts_with("/") || entry.starts_with("$ORIGIN")) << file << ": '" << entry << "'";
    }
  }
}

// Moving a project folder (graph, outputs and cache together) keeps every key: the Writer's path is
// hashed relative to the graph's folder and its files are looked for where they moved to, so nothing
// is computed or written again. A copy without the outputs writes them at the new place.
TEST(MovedProject, MovingTheFolderRecomputesAndRewritesNothing) {
  TempDir tmp;
  const fs::path a = tmp.path() / "a", b = tmp.path() / "b", c = tmp.path() / "c";
  fs::create_directories(a);
  write_text(a / "g.yaml", chain_graph("out/row.{frame:04d}.csv"));
  ASSERT_EQ(run_spillway({"run", "g.yaml", "--quiet"}, a).exit_code, 0);
  const auto written = fs::last_write_time(a / "out/row.0001.csv");
  fs::rename(a, b);
  ASSERT_EQ(run_spillway({"run", "g.yaml", "--quiet", "--report", "r.json"}, b).exit_code, 0);
  const json moved = read_json(b / "r.json");
  EXPECT_EQ(total(moved, "ran"), 0) << moved.dump(2);
  EXPECT_EQ(fs::last_write_time(b / "out/row.0001.csv"), written);
  fs::copy(b, c, fs::copy_options::recursive);
  fs::remove_all(c / "out");
  ASSERT_EQ(run_spillway({"run", "g.yaml", "--quiet", "--report", "r.json"}, c).exit_code, 0);
  for (const char* f : {"out/row.0000.csv", "out/row.0001.csv", "out/row.0002.csv"}) EXPECT_TRUE(fs::exists(c / f)) << f;
  EXPECT_EQ(total(read_json(c / "r.json"), "ran"), 3);  // the three Writer items; the rest are cache hits
}

}  // namespace
