// Hostile graph files and paths (issue 15), run through the real `spillway` program: each must
// exit 2 with `FILE:LINE:COL: error:` and a message that says what is wrong (the nesting that is
// too deep, the bytes that are no UTF-8, the NUL, the folder or pipe where a file belongs, the OS's
// reason a graph file does not open), leave nothing behind, and stay under 1 GB at its peak.
//
// Two tables: the checked-in corpus, tests/graphs/bad/*.yaml (each file states its expected error in
// its header; test_graph_errors.cpp checks the messages of `validate`, this file checks that `run`
// refuses every one of them cleanly), and the cases below whose bytes a text file cannot hold or
// should not hold (NUL bytes, invalid UTF-8, 200,000 levels of nesting, a FIFO): they are written
// by the test, to a fresh folder.
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <fcntl.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::testing::read_text;
using spillway::testing::source_dir;
using spillway::testing::TempDir;
using spillway::testing::write_text;

/// Handled means under 1 GB at its peak (issue 15).
constexpr long kPeakLimitKb = 1024 * 1024;

struct Outcome {
  int exit_code = -1;  ///< -signal if killed by one
  std::string out, err;
  long peak_kb = 0;  ///< this child's peak resident memory (wait4's rusage is the child's own)
};

/// Runs spillway (with the test plugin) in `dir`; its stdout and stderr go to files outside `dir`,
/// so that what the run leaves in `dir` can be compared with what was there.
Outcome run_in(const std::vector<std::string>& args, const fs::path& dir) {
  static TempDir logs;
  static int counter = 0;
  const fs::path out = logs / ("out" + std::to_string(counter)), err = logs / ("err" + std::to_string(counter++));
  std::vector<std::string> argv = {spillway::testing::spillway_bin(), "--plugin", spillway::testing::test_plugin()};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addchdir_np(&fa, dir.c_str());
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, cargv[0], &fa, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  Outcome r;
  if (rc != 0) return r;
  int status = 0;
  rusage usage{};
  wait4(pid, &status, 0, &usage);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  r.peak_kb = usage.ru_maxrss;
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

/// Every path under `root`, relative to it.
std::set<std::string> listing(const fs::path& root) {
  std::set<std::string> found;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::recursive_directory_iterator(); ++it)
    found.insert(fs::relative(it->path(), root).string());
  return found;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

/// What every refused graph must look like: exit 2, nothing on stdout, the location, the texts, a
/// hint, nothing run, no byte a terminal would not show as written (NUL, ESC, invalid UTF-8), and
/// a bounded peak.
void expect_refused(const Outcome& r, const std::string& location, const std::vector<std::string>& texts,
                    const std::string& what) {
  EXPECT_EQ(r.exit_code, 2) << what << "\n" << r.err.substr(0, 2000);
  EXPECT_EQ(r.out, "") << what;
  EXPECT_TRUE(contains(r.err, location + ": error: ")) << what << ": expected '" << location << ": error: ' in\n"
                                                        << r.err.substr(0, 2000);
  for (const auto& t : texts) EXPECT_TRUE(contains(r.err, t)) << what << ": expected '" << t << "' in\n" << r.err;
  EXPECT_TRUE(contains(r.err, "\n  hint: ")) << what << "\n" << r.err;
  EXPECT_TRUE(contains(r.err, "nothing was run")) << what << ": the message was cut short?\n" << r.err;
  for (const unsigned char c : r.err)
    EXPECT_TRUE(c == '\n' || (c >= 0x20 && c != 0x7F)) << what << ": raw byte " << int(c) << " in the message";
  EXPECT_LT(r.peak_kb, kPeakLimitKb) << what;
}

// ---- The checked-in corpus, run: refused before anything runs, nothing left behind.

std::vector<fs::path> corpus() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(source_dir() / "tests" / "graphs" / "bad"))
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

TEST(HostileCorpus, RunRefusesEveryBadGraphLeavingNothingBehindInBoundedMemory) {
  TempDir dir;
  const auto files = corpus();
  for (const auto& f : files) fs::copy_file(f, dir / f.filename().string());
  const auto before = listing(dir.path());
  for (const auto& f : files) {
    const std::string name = f.filename().string();
    const Outcome r = run_in({"run", name, "--cache-dir", "cache", "--quiet"}, dir.path());
    // The header `# expect LINE:COL TEXT` (test_graph_errors.cpp checks `validate` against all of
    // it): the same refusal from `run`, and nothing written.
    std::smatch m;
    const std::string header = read_text(f).substr(0, read_text(f).find('\n'));
    ASSERT_TRUE(std::regex_match(header, m, std::regex(R"(#\s*expect\s+(\d+:\d+)\s+(.+?)\s*)"))) << name;
    expect_refused(r, name + ":" + m[1].str(), {m[2].str()}, name);
    EXPECT_EQ(listing(dir.path()), before) << name << " left something behind";
  }
}

// ---- Generated cases.

struct Generated {
  std::string name;
  std::function<void(const fs::path&)> make;  ///< writes what the case needs into the folder
  std::vector<std::string> args;
  std::string location;  ///< "FILE:LINE:COL", or "FILE" where there is no line
  std::vector<std::string> texts;
};

void PrintTo(const Generated& g, std::ostream* os) { *os << g.name; }

const char* const kHead = "spillway: 1\nnodes:\n  a:\n";

/// A graph of one test.Constant whose `type:` line (line 4) is written as given.
std::function<void(const fs::path&)> with_type_line(std::string line) {
  return [line](const fs::path& dir) { write_text(dir / "g.yaml", kHead + line + "\noutputs: [a]\n"); };
}

/// A graph whose one parameter value (line 5, after "    params: {value: ") is `value`.
std::function<void(const fs::path&)> with_value(std::string value) {
  return [value](const fs::path& dir) {
    write_text(dir / "g.yaml", std::string(kHead) + "    type: test.Constant\n    params: {value: " + value +
                                   "}\noutputs: [a]\n");
  };
}

std::string repeat(const std::string& s, int n) {
  std::string out;
  out.reserve(s.size() * static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out += s;
  return out;
}

std::function<void(const fs::path&)> input_file_graph(std::function<void(const fs::path&)> make_input) {
  return [make_input](const fs::path& dir) {
    make_input(dir);
    write_text(dir / "g.yaml", "spillway: 1\nnodes:\n  size:\n    type: test.FileSize\n    params: {file: input}\n"
                               "outputs: [size]\n");
  };
}

std::vector<Generated> generated() {
  using namespace std::string_literals;
  const std::vector<std::string> validate = {"validate", "g.yaml"};
  std::vector<Generated> g;
  // Encoding: a NUL or a byte that is no UTF-8 is said, where it is, escaped.
  g.push_back({"raw_nul_in_quoted_scalar", with_type_line("    type: \"test.Con\0stant\""s), validate, "g.yaml:4:20",
               {"the graph file holds NUL, \\0, which YAML does not allow", "(in 'type: \"test.Con\\0stant\"')"}});
  g.push_back({"latin1_in_comment",
               [](const fs::path& d) { write_text(d / "g.yaml", "# caf\xe9\nspillway: 1\nnodes: {}\noutputs: []\n"); },
               validate, "g.yaml:1:6", {"not valid UTF-8: the bytes \\xe9 here are no UTF-8 character", "save the file as UTF-8"}});
  g.push_back({"invalid_bytes_in_type", with_type_line("    type: test.Const\xff\xfe" "ant"), validate, "g.yaml:4:21",
               {"the bytes \\xff\\xfe here are no UTF-8 character", "(in 'type: test.Const\\xff\\xfeant')"}});
  g.push_back({"utf8_cut_off_at_the_end",
               [](const fs::path& d) { write_text(d / "g.yaml", "spillway: 1\nnodes: {}\noutputs: []\n# \xe2\x82"); },
               validate, "g.yaml:4:3", {"the bytes \\xe2\\x82 here are no UTF-8 character"}});
  g.push_back({"overlong_utf8", with_type_line("    type: test.\xc0\xaf"), validate, "g.yaml:4:16", {"\\xc0\\xaf"}});
  g.push_back({"surrogate_half", with_type_line("    type: \"\xed\xa0\x80\""), validate, "g.yaml:4:12", {"\\xed\\xa0\\x80"}});
  g.push_back({"escape_character", with_type_line("    type: test.\x1b[31mConstant"), validate, "g.yaml:4:16",
               {"the graph file holds ESC, \\x1b"}});
  g.push_back({"utf16_without_byte_order_mark",
               [](const fs::path& d) {
                 std::string wide;
                 for (char c : std::string("spillway: 1\n")) wide += std::string(1, c) + '\0';
                 write_text(d / "g.yaml", wide);
               },
               validate, "g.yaml:1:2", {"NUL", "UTF-16"}});
  // Nesting: yaml-cpp's "bad file" becomes what it is, with the limit. A run of brackets is located
  // at its outermost one; block nesting where yaml-cpp's parser stopped (the 500th level).
  g.push_back({"flow_nesting_200k", with_value(repeat("[", 200000) + repeat("]", 200000)), validate, "g.yaml:5:13",
               {"nested too deep here, more than the 500 levels", "opens 200001 inside one another"}});
  g.push_back({"mapping_nesting_200k", with_value(repeat("{a: ", 200000) + "1" + repeat("}", 200000)), validate,
               "g.yaml:5:13", {"nested too deep here, more than the 500 levels"}});
  g.push_back({"dash_nesting_200k",
               [](const fs::path& d) {
                 write_text(d / "g.yaml", std::string(kHead) + "    type: test.Constant\n    params:\n      value:\n"
                                          "        " + repeat("- ", 200000) + "1\noutputs: [a]\n");
               },
               validate, "g.yaml:7:1000", {"nested too deep here, more than the 500 levels"}});
  g.push_back({"block_nesting_3000",
               [](const fs::path& d) {
                 std::string y = std::string(kHead) + "    type: test.Constant\n    params:\n";
                 for (int i = 0; i < 3000; ++i) y += std::string(static_cast<std::size_t>(6 + i), ' ') + "k:\n";
                 write_text(d / "g.yaml", y + "outputs: [a]\n");
               },
               validate, "g.yaml:501:504", {"nested too deep here, more than the 500 levels"}});
  // The graph path: the OS's reason.
  g.push_back({"graph_file_missing", [](const fs::path&) {}, {"validate", "missing.yaml"}, "missing.yaml",
               {"cannot open graph file: No such file or directory", "relative to the current folder"}});
  g.push_back({"graph_path_through_a_file", [](const fs::path& d) { write_text(d / "file", "x"); },
               {"validate", "file/g.yaml"}, "file/g.yaml", {"cannot open graph file: Not a directory"}});
  g.push_back({"graph_path_a_folder", [](const fs::path& d) { fs::create_directory(d / "graphs"); },
               {"validate", "graphs"}, "graphs", {"the graph path is a folder, not a file"}});
  // Input files that are no files: said what they are.
  g.push_back({"input_file_a_fifo", input_file_graph([](const fs::path& d) { mkfifo((d / "input").c_str(), 0600); }),
               validate, "g.yaml:5:20", {"input file 'input' is a named pipe (FIFO), not a regular file"}});
  g.push_back({"input_file_a_folder", input_file_graph([](const fs::path& d) { fs::create_directory(d / "input"); }),
               validate, "g.yaml:5:20", {"input file 'input' is a folder, not a file"}});
  g.push_back({"input_file_a_folder_by_override",
               input_file_graph([](const fs::path& d) {
                 write_text(d / "input", "12345");
                 fs::create_directory(d / "sub");
               }),
               {"validate", "g.yaml", "--set", "size.file=sub"}, "--set size.file=sub", {"input file 'sub' is a folder, not a file"}});
  g.push_back({"input_file_through_a_file", input_file_graph([](const fs::path& d) { write_text(d / "input", "x"); }),
               {"validate", "g.yaml", "--set", "size.file=input/x"}, "--set size.file=input/x", {"'input/x' not found: Not a directory"}});
  return g;
}

class HostileGenerated : public ::testing::TestWithParam<Generated> {};

TEST_P(HostileGenerated, IsRefusedWithItsLocationAndMessageInBoundedMemory) {
  const Generated& c = GetParam();
  TempDir dir;
  c.make(dir.path());
  const auto before = listing(dir.path());
  expect_refused(run_in(c.args, dir.path()), c.location, c.texts, c.name);
  EXPECT_EQ(listing(dir.path()), before) << c.name << " left something behind";
  // `run` refuses it the same way, before a cache folder or an output exists.
  std::vector<std::string> run_args = c.args;
  run_args[0] = "run";
  run_args.insert(run_args.end(), {"--cache-dir", "cache", "--quiet"});
  expect_refused(run_in(run_args, dir.path()), c.location, c.texts, c.name + " (run)");
  EXPECT_EQ(listing(dir.path()), before) << c.name << " (run) left something behind";
}

std::string case_name(const ::testing::TestParamInfo<Generated>& param) { return param.param.name; }

INSTANTIATE_TEST_SUITE_P(Cases, HostileGenerated, ::testing::ValuesIn(generated()), case_name);

// The size of the corpus is stated in docs/graph-format.md; this keeps the two together.
TEST(HostileCorpus, TheDocsStateItsSize) {
  const std::size_t total = corpus().size() + generated().size();
  const std::string docs = read_text(source_dir() / "docs" / "graph-format.md");
  EXPECT_TRUE(contains(docs, "hostile corpus of " + std::to_string(total) + " cases"))
      << "docs/graph-format.md should say 'hostile corpus of " << total << " cases' (" << corpus().size()
      << " files in tests/graphs/bad, " << generated().size() << " generated by tests/test_hostile_messages.cpp)";
}

}  // namespace
