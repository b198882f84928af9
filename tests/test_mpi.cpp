// Distributed runs with real MPI processes: `mpirun -n 2|3 spillway run` against a
// one-process run of the same graph (the same files byte for byte, the same report totals),
// a rank that fails (the error names the rank, node and frame), a rank killed in the middle
// (the rerun completes from the cache), and the program without its MPI module.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using spillway::testing::Child;
using spillway::testing::ProcessResult;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

// This suite is built only when CMake found MPI; then mpirun must be there too (tools/setup.sh
// installs openmpi-bin with libopenmpi-dev): a missing launcher is a failure, not a skip.
void require_mpirun() {
  ASSERT_EQ(std::system("command -v mpirun >/dev/null 2>&1"), 0)
      << "mpirun not found although MPI was found at configure time: install openmpi-bin (tools/setup.sh does)";
}

std::vector<std::string> mpirun(int ranks) {
  // --oversubscribe: this 2-core machine runs 3 ranks too. Root (CI containers) needs the flags.
  setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  setenv("OMPI_MCA_btl_vader_single_copy_mechanism", "none", 1);  // no CMA inside containers
  return {"mpirun", "-n", std::to_string(ranks), "--oversubscribe"};
}

// The whole chain, small: a simulation, its database, the (collective) similarity, the sequence,
// endless frames and their surfaces, with static and per-frame writers.
const char* kChain = R"(spillway: 1
frames: 0:6
nodes:
  inflow:
    type: Emitter
    params: {kind: inflow, center: [0.04, 0.1, 0.06], width: 0.2, height: 0.1, speed: 1.0}
  channel:
    type: Boundary
    params: {shape: open_channel, a: [0, 0, 0], b: [1.0, 0.2, 0.3]}
  sim:
    type: SPHSolver
    inputs: {emitters: inflow.emitters, boundaries: channel.boundaries}
    params: {domain_lower: [-0.2, -0.1, -0.1], domain_upper: [1.2, 0.3, 0.6], terminal: halfspace,
             terminal_point: [0.9, 0, 0], terminal_normal: [1, 0, 0], duration: 1.2, fps: 30}
  capture:
    type: CaptureBox
    inputs: {frames: sim.frames}
    params: {box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], n_min: 30, groups: 6, start_time: 0.4}
  db:
    type: GroupDB
    inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  surface:
    type: MarchingCubes
    inputs: {particles: endless.particles}
  write_db:
    type: Writer
    inputs: {value: db.db}
    params: {path: out/db.h5}
  write_similarity:
    type: Writer
    inputs: {value: similarity.similarity}
    params: {path: out/similarity.h5}
  write_endless:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/endless.{frame:04d}.h5"}
  write_surface:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/surface.{frame:04d}.ply"}
outputs: [write_db, write_similarity, write_endless, write_surface]
)";

std::map<std::string, std::string> files_under(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = read_text(e.path());
  return out;
}

ProcessResult run_in(const TempDir& dir, const std::vector<std::string>& args, int ranks) {
  std::vector<std::string> a = {"run", "g.yaml", "--quiet", "--report", "r.json"};
  a.insert(a.end(), args.begin(), args.end());
  if (ranks == 0) return run_spillway(a, dir.path());
  return Child(a, dir.path(), true, mpirun(ranks)).wait();
}

json report(const TempDir& dir) { return json::parse(read_text(dir / "r.json")); }

const json& node(const json& r, const std::string& name) {
  for (const auto& n : r.at("nodes"))
    if (n.at("name") == name) return n;
  throw std::runtime_error("no node " + name);
}

TEST(Mpi, TwoAndThreeRanksWriteTheSameFilesAndTotalsAsOneProcess) {
  ASSERT_NO_FATAL_FAILURE(require_mpirun());
  TempDir one;
  write_text(one / "g.yaml", kChain);
  const ProcessResult r1 = run_in(one, {}, 0);
  ASSERT_EQ(r1.exit_code, 0) << r1.err;
  const auto expected = files_under(one / "out");
  ASSERT_EQ(expected.size(), 2u + 7u + 7u);
  const json t1 = report(one).at("totals");
  for (int ranks : {2, 3}) {
    TempDir dist;
    write_text(dist / "g.yaml", kChain);
    const ProcessResult r = run_in(dist, {}, ranks);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(files_under(dist / "out"), expected) << ranks << " ranks";
    const json rep = report(dist);
    EXPECT_EQ(rep.at("ranks"), ranks);
    EXPECT_EQ(rep.at("totals"), t1) << ranks << " ranks";
    // The similarity was computed once, by all ranks together; the simulation by one rank and
    // loaded by the others that needed it.
    EXPECT_EQ(node(rep, "similarity").at("ran"), 1);
    EXPECT_EQ(node(rep, "sim").at("ran"), 1);
    EXPECT_EQ(node(rep, "surface").at("ran"), 7);
    EXPECT_GT(node(rep, "db").at("shared_loads").get<int>(), 0);
    // A static value loaded by several ranks is one value.
    EXPECT_EQ(node(rep, "db").at("bytes"), node(report(one), "db").at("bytes"));
    // A rerun on the shared cache computes nothing.
    const ProcessResult again = run_in(dist, {}, ranks);
    ASSERT_EQ(again.exit_code, 0) << again.err;
    EXPECT_EQ(report(dist).at("totals").at("ran"), 0);
  }
}

// clock (test.Ramp) -> NAME (TYPE with PARAMS) -> row (test.ToTable) -> out/row.NNNN.csv, over FRAMES.
std::string clock_graph(const std::string& frames, const std::string& name, const std::string& type,
                        const std::string& params) {
  return "spillway: 1\nframes: " + frames + "\nnodes:\n  clock: {type: test.Ramp}\n  " + name + ":\n    " + type +
         "\n    inputs: {in: clock.out}\n    params: " + params + "\n  row:\n    type: test.ToTable\n    inputs: {in: " +
         name + ".out}\n  write:\n    type: Writer\n    inputs: {value: row.out}\n"
         "    params: {path: \"out/row.{frame:04d}.csv\"}\noutputs: [write]\n";
}

TEST(Mpi, AFailingRankStopsTheRunNamingTheRankNodeAndFrame) {
  ASSERT_NO_FATAL_FAILURE(require_mpirun());
  TempDir dir;
  // Frames 0:9 over 2 ranks: rank 1 has frames 5..9, and fails at frame 7.
  write_text(dir / "g.yaml", clock_graph("0:9", "boom", "type: test.Explode", "{when: compute, at_frame: 7}"));
  const ProcessResult r = run_in(dir, {}, 2);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("rank 1 of 2: node 'boom' at frame 7: test.Explode computed"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out/row.0007.csv"));
  // Without the failure the rerun completes, computing only what is missing.
  const ProcessResult fixed = run_in(dir, {"--set", "boom.at_frame=1000"}, 2);
  ASSERT_EQ(fixed.exit_code, 0) << fixed.err;
  for (int f = 0; f <= 9; ++f) EXPECT_TRUE(fs::exists(dir / ("out/row.000" + std::to_string(f) + ".csv"))) << f;
}

// The pid of the rank `rank` of the job whose processes carry SPILLWAY_TEST_TAG=tag.
pid_t find_rank(const std::string& tag, int rank) {
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(e.path() / "environ", std::ios::binary);
    std::string env((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (env.find("SPILLWAY_TEST_TAG=" + tag + '\0') != std::string::npos &&
        env.find("OMPI_COMM_WORLD_RANK=" + std::to_string(rank) + '\0') != std::string::npos)
      return static_cast<pid_t>(std::stol(name));
  }
  return -1;
}

TEST(Mpi, ARankKilledInTheMiddleLeavesACacheTheRerunCompletesFrom) {
  ASSERT_NO_FATAL_FAILURE(require_mpirun());
  TempDir dir;
  write_text(dir / "g.yaml", clock_graph("0:19", "slow", "type: test.Sleep", "{seconds: 0.15, marker: slow.started}"));
  const std::string tag = dir.path().filename().string();
  setenv("SPILLWAY_TEST_TAG", tag.c_str(), 1);
  Child job({"run", "g.yaml", "--quiet", "--threads", "1"}, dir.path(), true, mpirun(2));
  // Wait until both ranks have finished a few frames, then kill rank 1.
  const auto t0 = std::chrono::steady_clock::now();
  auto done = [&] {
    int n = 0;
    if (fs::exists(dir / "out"))
      for (const auto& e : fs::directory_iterator(dir / "out")) n += e.path().extension() == ".csv";
    return n;
  };
  while (done() < 4 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const pid_t victim = find_rank(tag, 1);
  ASSERT_GT(victim, 0) << "rank 1 not found";
  ASSERT_EQ(kill(victim, SIGKILL), 0);
  const ProcessResult killed = job.wait();
  unsetenv("SPILLWAY_TEST_TAG");
  EXPECT_NE(killed.exit_code, 0) << killed.err;
  const int before = done();
  ASSERT_GE(before, 4);
  ASSERT_LT(before, 20) << "the job finished before the kill";
  // The rerun completes: what was done is reused, the rest computed.
  const ProcessResult rerun = run_in(dir, {"--threads", "1"}, 2);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  const json rep = report(dir);
  EXPECT_EQ(node(rep, "write").at("items"), 20);
  EXPECT_LT(node(rep, "slow").at("ran").get<int>(), 20);
  EXPECT_GT(node(rep, "write").at("disk_hits").get<int>(), 0);
  EXPECT_EQ(done(), 20);
  for (int f = 0; f < 20; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "out/row.%04d.csv", f);
    EXPECT_EQ(read_text(dir / name), "frame,value\n" + std::to_string(f) + "," + std::to_string(f) + "\n") << name;
  }
}

TEST(Mpi, ASweepDealsItsPointsToTheRanksAndTabulatesThemInOrder) {
  ASSERT_NO_FATAL_FAILURE(require_mpirun());
  const char* graph = R"(spillway: 1
nodes:
  base: {type: test.Constant, params: {value: 1}}
  scaled:
    type: test.Scale
    inputs: {in: base.out}
    params: {factor: 2}
  total:
    type: test.Sum
    inputs: {in: noise.out}
  noise: {type: test.Noise, params: {count: 1000, seed: 3}}
outputs: [scaled, total]
)";
  auto sweep = [&](const TempDir& dir, int ranks) {
    write_text(dir / "g.yaml", graph);
    std::vector<std::string> a = {"sweep", "g.yaml", "--vary", "base.value=1,2,3,4,5", "--vary", "scaled.factor=2,3",
                                  "--out", "s", "--quiet"};
    const ProcessResult r = ranks ? Child(a, dir.path(), true, mpirun(ranks)).wait() : run_spillway(a, dir.path());
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return json::parse(read_text(dir / "s.json"));
  };
  TempDir one, two, three;
  const json a = sweep(one, 0), b = sweep(two, 2), c = sweep(three, 3);
  ASSERT_EQ(a.at("rows").size(), 10u);
  for (const json* d : {&b, &c}) {
    ASSERT_EQ(d->at("rows").size(), 10u);
    for (std::size_t k = 0; k < 10; ++k) {
      const auto& x = a.at("rows")[k];
      const auto& y = d->at("rows")[k];
      EXPECT_EQ(y.at("point"), x.at("point"));
      EXPECT_EQ(y.at("params"), x.at("params"));
      EXPECT_EQ(y.at("status"), "ok");
    }
  }
  // The CSV has the same columns, in the same order.
  auto header = [](const fs::path& f) { const auto t = read_text(f); return t.substr(0, t.find('\n')); };
  EXPECT_EQ(header(two / "s.csv"), header(one / "s.csv"));
  EXPECT_EQ(header(three / "s.csv"), header(one / "s.csv"));
}

TEST(Mpi, TheProgramDoesNotNeedMpiAndSaysWhatToDoWithoutItsModule) {
  // The program itself does not link MPI, so it runs where none is installed.
  const std::string cmd = "ldd '" + spillway::testing::spillway_bin() + "' 2>&1";
  std::string libs;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char buf[512];
    while (fgets(buf, sizeof buf, p)) libs += buf;
    pclose(p);
  }
  ASSERT_NE(libs.find("libc.so"), std::string::npos) << libs;
  EXPECT_EQ(libs.find("libmpi"), std::string::npos) << libs;
  TempDir dir;
  write_text(dir / "g.yaml", "spillway: 1\nnodes:\n  c: {type: test.Constant}\noutputs: [c]\n");
  // As if started by a launcher with 2 ranks where the MPI module is missing.
  setenv("OMPI_COMM_WORLD_SIZE", "2", 1);
  setenv("SPILLWAY_MPI_LIB", "/nonexistent/libspillway_mpi.so", 1);
  ProcessResult r = run_spillway({"run", "g.yaml", "--quiet"}, dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("started by an MPI launcher with 2 ranks, but the MPI support (libspillway_mpi.so) could not be loaded"),
            std::string::npos) << r.err;
  EXPECT_NE(r.err.find("run without mpirun/srun for one process"), std::string::npos) << r.err;
  // SPILLWAY_MPI=0: one process, whatever the environment says.
  setenv("SPILLWAY_MPI", "0", 1);
  r = run_spillway({"run", "g.yaml", "--quiet"}, dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  unsetenv("SPILLWAY_MPI");
  unsetenv("OMPI_COMM_WORLD_SIZE");
  unsetenv("SPILLWAY_MPI_LIB");
}

}  // namespace
