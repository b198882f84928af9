// The FileSeries node, end to end: a per-frame Writer writes .vtp files, FileSeries indexes them as
// .series (JSON) and .pvd, and ParaView 5.11's pvpython opens both headless and reports the times it
// plays them at. The index's fps (12) differs from the frames' own (24), so the times ParaView shows
// are the index's. The ParaView part is skipped only where pvpython is not installed.
#include <gtest/gtest.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

constexpr int kFrames = 12;

void write_frames(const fs::path& dir) {
  fs::create_directories(dir / "in");
  for (int f = 0; f < kFrames; ++f) {
    std::string ply = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
                      "property float z\nproperty int id\nend_header\n";
    for (int i = 0; i < 8; ++i) ply += std::to_string(0.1 * i + 0.01 * f) + " 0 0 " + std::to_string(i) + "\n";
    char name[64];
    std::snprintf(name, sizeof name, "in/p.%04d.ply", f);
    write_text(dir / name, ply);
  }
}

const char* kGraph = R"(spillway: 1
frames: 0:11
nodes:
  read:
    type: ParticleReader
    params: {path: "in/p.{frame:04d}.ply", first: 0, last: 11, fps: 24, velocity: zero}
  replay:
    type: Replay
    inputs: {frames: read.frames}
  vtp:
    type: Writer
    inputs: {value: replay.particles}
    params: {path: "out/p.{frame:04d}.vtp"}
  series:
    type: FileSeries
    inputs: {files: vtp.files}
    params: {path: out/p.vtp.series, fps: 12}
  pvd:
    type: FileSeries
    inputs: {files: vtp.files}
    params: {path: out/p.pvd, fps: 12}
outputs: [series, pvd]
)";

class FileSeries : public ::testing::Test {
 protected:
  void SetUp() override {
    write_frames(dir_.path());
    write_text(dir_ / "graph.yaml", kGraph);
  }
  json run() {
    fs::remove(dir_ / "report.json");
    const ProcessResult r = run_spillway({"run", "graph.yaml", "--report", "report.json", "--quiet"}, dir_.path(), false);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return json::parse(read_text(dir_ / "report.json"));
  }
  static const json& node(const json& report, const std::string& name) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == name) return n;
    throw std::runtime_error("no node " + name);
  }
  TempDir dir_;
};

TEST_F(FileSeries, ListsEveryFrameWithItsTimeAndIsCached) {
  const json first = run();
  EXPECT_EQ(node(first, "series").at("ran"), 1);
  const json series = json::parse(read_text(dir_ / "out/p.vtp.series"));
  EXPECT_EQ(series.at("file-series-version"), "1.0");
  ASSERT_EQ(series.at("files").size(), static_cast<std::size_t>(kFrames));
  for (int f = 0; f < kFrames; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "p.%04d.vtp", f);
    EXPECT_EQ(series.at("files").at(f).at("name"), name);  // beside the index
    EXPECT_DOUBLE_EQ(series.at("files").at(f).at("time").get<double>(), f / 12.0);
  }
  const json again = run();
  EXPECT_EQ(node(again, "series").at("ran"), 0);
  EXPECT_EQ(node(again, "series").at("disk_hits"), 1);
  fs::remove(dir_ / "out/p.pvd");  // a deleted index is written again
  const json remade = run();
  EXPECT_EQ(node(remade, "pvd").at("ran"), 1);
  EXPECT_TRUE(fs::exists(dir_ / "out/p.pvd"));
}

TEST_F(FileSeries, ParaViewPlaysBothIndexesAtTheirTimes) {
  if (std::system("command -v pvpython >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "pvpython is not installed (apt-get install paraview python3-paraview)";
  run();
  write_text(dir_ / "read.py", R"(import sys, json
from paraview.simple import OpenDataFile, UpdatePipeline
from paraview import servermanager
out = {}
for name in sys.argv[1:]:
    r = OpenDataFile(name)
    times = list(r.TimestepValues)
    UpdatePipeline(time=times[5], proxy=r)
    out[name] = {"times": times, "points": servermanager.Fetch(r).GetNumberOfPoints()}
print("RESULT " + json.dumps(out))
)");
  const std::string cmd = "cd '" + dir_.path().string() + "' && pvpython read.py out/p.vtp.series out/p.pvd 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string text;
  char buffer[4096];
  while (std::size_t n = std::fread(buffer, 1, sizeof buffer, pipe)) text.append(buffer, n);
  ASSERT_EQ(pclose(pipe), 0) << text;
  const auto at = text.find("RESULT ");
  ASSERT_NE(at, std::string::npos) << text;
  const json result = json::parse(text.substr(at + 7));
  for (const char* name : {"out/p.vtp.series", "out/p.pvd"}) {
    const json& r = result.at(name);
    ASSERT_EQ(r.at("times").size(), static_cast<std::size_t>(kFrames)) << name;
    for (int f = 0; f < kFrames; ++f) EXPECT_NEAR(r.at("times").at(f).get<double>(), f / 12.0, 1e-12) << name;
    EXPECT_EQ(r.at("points"), 8) << name;
  }
}

TEST_F(FileSeries, APathThatIsNoIndexIsAGraphError) {
  std::string g = kGraph;
  g.replace(g.find("out/p.pvd"), 9, "out/p.txt");
  write_text(dir_ / "bad.yaml", g);
  const ProcessResult r = run_spillway({"validate", "bad.yaml"}, dir_.path(), false);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("parameter 'path' of node 'pvd' (FileSeries): must end in .series or .pvd"),
            std::string::npos)
      << r.err;
}

TEST_F(FileSeries, AFileNameThatIsNotUtf8IsRefusedNamingTheFile) {
  // The Writer writes any bytes a path holds (here a raw 0xff from --set); an index cannot list them.
  const ProcessResult r =
      run_spillway({"run", "graph.yaml", "--quiet", "--set", "vtp.path=out/p\xff.{frame:04d}.vtp"}, dir_.path(), false);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("node 'series'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("the file name 'p\\xff.0000.vtp' is not UTF-8 text"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("type_error"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out/p.vtp.series"));
  EXPECT_FALSE(fs::exists(dir_ / "out/p.pvd"));
}

}  // namespace
