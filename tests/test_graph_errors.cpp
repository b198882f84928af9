// Malformed graph files, run through the real `spillway` program.
//
// The table lives with the files: each tests/graphs/bad/*.yaml starts with
//   # expect LINE:COL SUBSTRING
// optionally followed by lines `# and SUBSTRING` for more text the messages must hold,
// and the program must exit 2, print nothing on stdout, and print on stderr
// `FILE:LINE:COL: error:` (FILE as passed on the command line) and every SUBSTRING.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <ostream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace fs = std::filesystem;
using spillway::testing::ProcessResult;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::source_dir;
using spillway::testing::TempDir;
using spillway::testing::write_text;

namespace {

fs::path bad_dir() { return source_dir() / "tests" / "graphs" / "bad"; }

struct Expectation {
  std::string file;  ///< name relative to bad_dir()
  int line = 0, col = 0;
  std::vector<std::string> substrings;  ///< the first from the `# expect` line, then the `# and` lines
  std::string header_error;              ///< non-empty if the header is malformed
};

void PrintTo(const Expectation& e, std::ostream* os) { *os << e.file; }

Expectation read_expectation(const fs::path& file) {
  Expectation e;
  e.file = file.filename().string();
  std::istringstream text(read_text(file));
  std::string first;
  std::getline(text, first);
  static const std::regex header(R"(#\s*expect\s+(\d+):(\d+)\s+(.+?)\s*)");
  std::smatch m;
  if (!std::regex_match(first, m, header)) {
    e.header_error = "first line must be '# expect LINE:COL SUBSTRING', got '" + first + "'";
    return e;
  }
  e.line = std::stoi(m[1]);
  e.col = std::stoi(m[2]);
  e.substrings.push_back(m[3]);
  static const std::regex more(R"(#\s*and\s+(.+?)\s*)");
  for (std::string line; std::getline(text, line) && std::regex_match(line, m, more);) e.substrings.push_back(m[1]);
  return e;
}

std::vector<Expectation> discover() {
  std::vector<Expectation> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(bad_dir(), ec))
    if (entry.path().extension() == ".yaml") out.push_back(read_expectation(entry.path()));
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.file < b.file; });
  return out;
}

const std::vector<Expectation>& cases() {
  static const std::vector<Expectation> all = discover();
  return all;
}

std::string test_name(const ::testing::TestParamInfo<Expectation>& info) {
  std::string s = fs::path(info.param.file).stem().string();
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

// What every graph error must look like, whatever the file.
void expect_graph_error(const ProcessResult& r, const std::string& location, const std::vector<std::string>& substrings) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.out, "") << "nothing may be written to stdout";
  EXPECT_NE(r.err.find(location + ": error:"), std::string::npos)
      << "expected '" << location << ": error:' in:\n" << r.err;
  for (const auto& substring : substrings)
    EXPECT_NE(r.err.find(substring), std::string::npos) << "expected '" << substring << "' in:\n" << r.err;
  EXPECT_NE(r.err.find("\n  hint: "), std::string::npos) << "every error says what to change:\n" << r.err;
  EXPECT_NE(r.err.find("nothing was run"), std::string::npos) << r.err;
}

class BadGraph : public ::testing::TestWithParam<Expectation> {};

TEST_P(BadGraph, ValidateReportsTheErrorAtItsLocation) {
  const Expectation& e = GetParam();
  ASSERT_EQ(e.header_error, "") << e.file;
  ProcessResult r = run_spillway({"validate", e.file}, bad_dir());
  expect_graph_error(r, e.file + ":" + std::to_string(e.line) + ":" + std::to_string(e.col), e.substrings);
}

INSTANTIATE_TEST_SUITE_P(Files, BadGraph, ::testing::ValuesIn(cases()), test_name);

TEST(BadGraphFiles, AtLeast25AreFound) {
  EXPECT_GE(cases().size(), 25u) << "in " << bad_dir();
}

// Every diagnostic (not only the first) carries file:line:col and a hint.
TEST(BadGraphFiles, EveryDiagnosticHasALocationAndAHint) {
  for (const auto& e : cases()) {
    ProcessResult r = run_spillway({"validate", e.file}, bad_dir());
    std::size_t errors = 0, hints = 0;
    std::size_t pos = 0;
    while ((pos = r.err.find(": error: ", pos)) != std::string::npos) {
      ++errors;
      std::size_t line_start = r.err.rfind('\n', pos);
      line_start = line_start == std::string::npos ? 0 : line_start + 1;
      std::string prefix = r.err.substr(line_start, pos - line_start);
      EXPECT_TRUE(std::regex_match(prefix, std::regex(std::regex_replace(e.file, std::regex(R"([.])"), R"(\.)") +
                                                      R"(:[1-9][0-9]*:[1-9][0-9]*)")))
          << e.file << ": '" << prefix << "' is not FILE:LINE:COL";
      pos += 9;
    }
    pos = 0;
    while ((pos = r.err.find("\n  hint: ", pos)) != std::string::npos) {
      ++hints;
      pos += 9;
    }
    EXPECT_GE(errors, 1u) << e.file;
    EXPECT_EQ(errors, hints) << e.file << ":\n" << r.err;
  }
}

// ---- --set overrides, against a valid graph.

const char* const kValidGraph = R"(spillway: 1
nodes:
  base:
    type: test.Constant
    params: {value: 1.5}
  doubled:
    type: test.Scale
    inputs: {in: base.out}
    params: {factor: 2}
outputs: [doubled]
)";

ProcessResult validate_with(const std::string& set) {
  TempDir dir;
  write_text(dir / "good.yaml", kValidGraph);
  EXPECT_EQ(run_spillway({"validate", "good.yaml"}, dir.path()).exit_code, 0) << "the graph itself is valid";
  return run_spillway({"validate", "good.yaml", "--set", set}, dir.path());
}

void expect_override_error(const ProcessResult& r, const std::string& substring) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_NE(r.err.find("--set"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(": error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(substring), std::string::npos) << "expected '" << substring << "' in:\n" << r.err;
  EXPECT_NE(r.err.find("\n  hint: "), std::string::npos) << r.err;
}

TEST(Overrides, UnknownParameterNamesTheOverride) {
  ProcessResult r = validate_with("doubled.factr=3");
  expect_override_error(r, "unknown parameter 'factr'");
  EXPECT_NE(r.err.find("did you mean 'factor'?"), std::string::npos) << r.err;
}

TEST(Overrides, BadValueType) {
  ProcessResult r = validate_with("doubled.factor=[1, 2]");
  expect_override_error(r, "expected a number, got a list");
}

TEST(Overrides, UnknownNode) {
  ProcessResult r = validate_with("dubled.factor=3");
  expect_override_error(r, "unknown node 'dubled'");
  EXPECT_NE(r.err.find("did you mean 'doubled'?"), std::string::npos) << r.err;
}

// ---- `run` checks the same things, before anything runs.

TEST(Run, BadGraphExitsTwoBeforeRunning) {
  TempDir dir;
  fs::copy_file(bad_dir() / "unknown_parameter.yaml", dir / "unknown_parameter.yaml");
  Expectation e = read_expectation(dir / "unknown_parameter.yaml");
  ProcessResult r = run_spillway({"run", "unknown_parameter.yaml"}, dir.path());
  expect_graph_error(r, "unknown_parameter.yaml:" + std::to_string(e.line) + ":" + std::to_string(e.col), e.substrings);
  EXPECT_FALSE(fs::exists(dir / ".spillway")) << "no cache folder may be created";
}

TEST(Run, BadOverrideExitsTwoBeforeRunning) {
  TempDir dir;
  write_text(dir / "good.yaml", kValidGraph);
  ProcessResult r = run_spillway({"run", "good.yaml", "--set", "doubled.factr=3"}, dir.path());
  expect_override_error(r, "unknown parameter 'factr'");
  EXPECT_FALSE(fs::exists(dir / ".spillway")) << "no cache folder may be created";
}

}  // namespace

namespace {

/// A chain of n test.Scale nodes fed by one test.Constant, written downstream-first (the loader's
/// depth-first walk then goes the whole length at once); `close` feeds the constant's consumer from
/// the last node instead, which makes the whole chain one cycle.
std::string long_chain(int n, bool close) {
  std::ostringstream y;
  y << "spillway: 1\nnodes:\n";
  for (int i = n - 1; i >= 1; --i) {
    y << "  s" << i << ": {type: test.Scale, inputs: {in: s" << (i - 1) << ".out}}\n";
  }
  if (close) {
    y << "  s0: {type: test.Scale, inputs: {in: s" << (n - 1) << ".out}}\n";
  } else {
    y << "  s0: {type: test.Scale, inputs: {in: c.out}}\n  c: {type: test.Constant}\n";
  }
  y << "outputs: [s" << (n - 1) << "]\n";
  return y.str();
}

// The cycle check walked the graph recursively: a valid 50,000-node chain written downstream-first,
// and a 100,000-node cycle, overflowed the stack (SIGSEGV) in `validate`.
TEST(GraphErrors, LongChainsAndLongCyclesAreCheckedWithoutOverflowingTheStack) {
  TempDir dir;
  write_text(dir.path() / "chain.yaml", long_chain(50000, false));
  const ProcessResult chain = run_spillway({"validate", "chain.yaml"}, dir.path());
  EXPECT_EQ(chain.exit_code, 0) << chain.err.substr(0, 2000);
  write_text(dir.path() / "cycle.yaml", long_chain(100000, true));
  const ProcessResult cycle = run_spillway({"validate", "cycle.yaml"}, dir.path());
  EXPECT_EQ(cycle.exit_code, 2) << cycle.err.substr(0, 2000);
  EXPECT_NE(cycle.err.find("cycle in the graph: "), std::string::npos) << cycle.err.substr(0, 2000);
  EXPECT_NE(cycle.err.find("s99999 -> s0"), std::string::npos) << cycle.err.substr(0, 300);
}

}  // namespace

namespace {

// 10,000 inputs naming missing nodes: each error's hint listed all 10,000 node names (690 MB of
// messages) and each looked for a spelling among all of them. Now the hint lists at most 20 names,
// and the first 100 errors get a did-you-mean.
TEST(GraphErrors, ThousandsOfUnknownNodesGiveBoundedHints) {
  TempDir dir;
  std::ostringstream y;
  y << "spillway: 1\nnodes:\n";
  for (int i = 0; i < 10000; ++i) y << "  node" << i << ": {type: test.Scale, inputs: {in: nodx" << i << ".out}}\n";
  y << "outputs: [node0]\n";
  write_text(dir.path() / "g.yaml", y.str());
  const ProcessResult r = run_spillway({"validate", "g.yaml"}, dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("spillway: 10000 errors; nothing was run"), std::string::npos) << r.err.substr(r.err.size() - 300);
  EXPECT_LT(r.err.size(), 4'000'000u);  // 10,000 errors of about 200 bytes each
  EXPECT_NE(r.err.find("names unknown node 'nodx0'\n  hint: did you mean 'node0'?"), std::string::npos)
      << r.err.substr(0, 500);
  EXPECT_NE(r.err.find("names unknown node 'nodx9999'\n  hint: known nodes: node0, node1, "), std::string::npos);
  EXPECT_NE(r.err.find(", node19 and 9980 more"), std::string::npos);
}

}  // namespace

namespace {

// A graph path that is a FIFO blocked the read forever; /dev/zero was read until memory ran out.
// Both, and a folder, are refused before a byte is read (the FIFO test would hang on the old code:
// it runs under a timeout of its own, the ctest timeout).
TEST(GraphErrors, AGraphPathThatIsNoRegularFileIsRefusedBeforeReading) {
  TempDir dir;
  const auto fifo = dir.path() / "graph.yaml";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  const ProcessResult p = run_spillway({"validate", "graph.yaml"}, dir.path());
  EXPECT_EQ(p.exit_code, 2);
  EXPECT_NE(p.err.find("graph.yaml: error: the graph path is not a regular file (a pipe, socket or device)"),
            std::string::npos) << p.err;
  const ProcessResult z = run_spillway({"validate", "/dev/zero"}, dir.path());
  EXPECT_EQ(z.exit_code, 2);
  EXPECT_NE(z.err.find("/dev/zero: error: the graph path is not a regular file"), std::string::npos) << z.err;
  const ProcessResult d = run_spillway({"run", "."}, dir.path());
  EXPECT_EQ(d.exit_code, 2);
  EXPECT_NE(d.err.find("the graph path is a folder, not a file"), std::string::npos) << d.err;
}

}  // namespace

namespace {

// `--frames 0:1000000000000` sized the per-frame plans of the whole range up front (std::bad_alloc),
// then was refused; a plan now reads what the cache holds, not every frame of the range, so the
// range plans at once in bounded memory (tests/test_frame_plans.cpp has the rest), writing nothing.
TEST(GraphErrors, AHugeFrameRangeIsPlannedWithoutSizingTheRange) {
  TempDir dir;
  const std::string river = (source_dir() / "graphs" / "river.yaml").string();
  const ProcessResult r = run_spillway(
      {"plan", river, "--frames", "0:1000000000000", "--cache-dir", "cache", "--report", "report.json"}, dir.path(),
      false);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(\nendless +FrameAssembly +1000000000001 +1000000000001 run\n)")))
      << r.out;
  std::smatch peak;
  const std::string report = read_text(dir.path() / "report.json");
  ASSERT_TRUE(std::regex_search(report, peak, std::regex(R"("peak_memory_bytes": *([0-9]+))"))) << report;
  EXPECT_LT(std::stod(peak[1]), 1024.0 * 1024 * 1024);
  EXPECT_FALSE(fs::exists(dir.path() / "cache")) << "a plan writes nothing";
}

}  // namespace
