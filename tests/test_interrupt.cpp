// A second Ctrl-C (issue 15): the first SIGINT or SIGTERM stops a run cleanly, at the next check;
// the second must exit at once, with a message and 128 + the signal, and leave no half-written
// output. The run is the real program, caught in the middle of writing frames too large to
// finish between the two signals, so that the temporaries being written are there to be left.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "process_util.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::testing::Child;
using spillway::testing::contains;
using spillway::testing::ended;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::temporaries;
using spillway::testing::write_text;
using Clock = std::chrono::steady_clock;

/// The last `n` bytes of `file`.
std::string tail(const fs::path& file, std::size_t n) {
  std::ifstream in(file, std::ios::binary);
  in.seekg(-static_cast<std::streamoff>(n), std::ios::end);
  std::string text(n, '\0');
  in.read(text.data(), static_cast<std::streamsize>(n));
  return in ? text : std::string();
}

/// Waits until a temporary appears in `dir`: then a Writer of process `pid` is in the middle
/// of a file. False if the process ended first or the time ran out.
bool wait_for_temporary(pid_t pid, const fs::path& dir, std::chrono::seconds timeout) {
  const auto t0 = Clock::now();
  while (Clock::now() - t0 < timeout && !ended(pid)) {
    if (!temporaries(dir).empty()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

// Four million particles to a .vtp per frame: about 200 MB and a second or two of writing each,
// with nothing between the bytes of one file that could honour the first signal.
constexpr const char* kGraph = R"(spillway: 1
frames: 0:5
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [2, 2, 1]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params: {domain_lower: [-0.1, -0.1, -0.1], domain_upper: [2.1, 2.1, 1.1], duration: 0, particle_radius: 0.005}
  replay:
    type: Replay
    inputs: {frames: sim.frames}
    params: {wrap: hold}
  write:
    type: Writer
    inputs: {value: replay.particles}
    params: {path: "out/p.{frame:04d}.vtp"}
outputs: [write]
)";

class SecondSignal : public ::testing::TestWithParam<int> {};

TEST_P(SecondSignal, ExitsAtOnceAndLeavesNoTemporaryBehind) {
  const int sig = GetParam();
  TempDir dir;
  write_text(dir / "g.yaml", kGraph);
  // The particles first, cached, so that the interrupted run goes straight to the writing.
  const auto prepared = run_spillway({"run", "g.yaml", "--target", "sim", "--cache-dir", "cache"}, dir.path());
  ASSERT_EQ(prepared.exit_code, 0) << prepared.err;

  Child child({"run", "g.yaml", "--cache-dir", "cache", "--threads", "2", "--report", "report.json"}, dir.path());
  if (!wait_for_temporary(child.pid(), dir / "out", std::chrono::seconds(120))) {
    FAIL() << "no Writer ever started: " << child.wait().err;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(kill(child.pid(), sig), 0);
  // Apart, so that the kernel does not merge the two into one pending signal.
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(kill(child.pid(), sig), 0);
  const auto second_at = Clock::now();
  const auto r = child.wait();
  const double seconds = std::chrono::duration<double>(Clock::now() - second_at).count();

  EXPECT_EQ(r.exit_code, 128 + sig) << r.err;
  EXPECT_LT(seconds, 1.0) << "the second signal did not end the run at once: " << r.err;
  EXPECT_TRUE(contains(r.err, "interrupted, stopping cleanly (press Ctrl-C again to exit at once)")) << r.err;
  EXPECT_TRUE(contains(r.err, "interrupted again, exiting at once")) << r.err;
  // The frames being written were mid-file: neither they nor their temporaries are left, and no
  // report was half-written (none is written at all: the program did not stay to write it).
  EXPECT_TRUE(temporaries(dir.path()).empty()) << temporaries(dir.path()).front();
  // A frame finished before the second signal is whole (a fast disk may finish one in between).
  for (const auto& entry : fs::directory_iterator(dir / "out")) {
    EXPECT_TRUE(tail(entry.path(), 11) == "</VTKFile>\n") << entry.path() << " is cut short";
  }
  EXPECT_FALSE(fs::exists(dir / "report.json"));
}

INSTANTIATE_TEST_SUITE_P(IntAndTerm, SecondSignal, ::testing::Values(SIGINT, SIGTERM),
                         [](const auto& point) { return point.param == SIGINT ? "SIGINT" : "SIGTERM"; });

}  // namespace
