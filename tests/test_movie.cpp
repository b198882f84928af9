// The Movie node, end to end: particle frames in PLY files -> ParticleReader -> Replay -> Preview ->
// Movie, run by the real program; the film is read back by FFmpeg's own ffprobe (the `ffmpeg`
// package), which decodes every frame. Skipped where the Movie node was not built (no FFmpeg
// libraries) or ffprobe is not installed.
#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "process_util.hpp"
#include "spillway/registry.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace spillway::testing;

namespace {

bool have_ffprobe() { return std::system("ffprobe -version > /dev/null 2>&1") == 0; }

// ffprobe's view of a film: its video stream (every frame decoded and counted) and its container.
json probe(const fs::path& film) {
  const std::string cmd = "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                          "stream=codec_name,width,height,pix_fmt,r_frame_rate,nb_read_frames:format=duration,"
                          "format_name -of json '" + film.string() + "' 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string text;
  char buffer[4096];
  while (std::size_t n = std::fread(buffer, 1, sizeof buffer, pipe)) text.append(buffer, n);
  const int status = pclose(pipe);
  EXPECT_EQ(status, 0) << text;
  return json::parse(text);
}

// `frames` frames of a 5 x 5 x 3 block of particles that drifts along x, as ASCII PLY (x y z id).
void write_frames(const fs::path& dir, int frames) {
  fs::create_directories(dir / "in");
  for (int f = 0; f < frames; ++f) {
    std::string ply = "ply\nformat ascii 1.0\nelement vertex 75\nproperty float x\nproperty float y\n"
                      "property float z\nproperty int id\nend_header\n";
    int id = 0;
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j)
        for (int k = 0; k < 3; ++k) {
          char row[128];
          std::snprintf(row, sizeof row, "%g %g %g %d\n", 0.02 * i + 0.004 * f, 0.02 * j,
                        0.02 * k + 0.01 * std::sin(f / 4.0), id++);
          ply += row;
        }
    char name[64];
    std::snprintf(name, sizeof name, "in/p.%04d.ply", f);
    write_text(dir / name, ply);
  }
}

std::string graph(int frames) {
  const std::string last = std::to_string(frames - 1);
  return "spillway: 1\nframes: 0:" + last + "\nnodes:\n"
         "  read:\n    type: ParticleReader\n"
         "    params: {path: \"in/p.{frame:04d}.ply\", first: 0, last: " + last + ", fps: 24, velocity: zero}\n"
         "  replay:\n    type: Replay\n    inputs: {frames: read.frames}\n"
         "  look:\n    type: Preview\n    inputs: {particles: replay.particles}\n"
         "    params: {width: 160, height: 90, particle_radius: 0.008}\n"
         "  film:\n    type: Movie\n    inputs: {image: look.image}\n"
         "    params: {path: out/film.mp4, fps: 24}\n"
         "outputs: [film]\n";
}

class Movie : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!spillway::Registry::instance().find("Movie")) GTEST_SKIP() << "built without FFmpeg's libraries";
    if (!have_ffprobe()) GTEST_SKIP() << "ffprobe (Debian package ffmpeg) is not installed";
    write_frames(dir_.path(), 24);
    write_text(dir_ / "graph.yaml", graph(24));
  }

  json run(std::vector<std::string> extra) {
    std::vector<std::string> args = {"run", "graph.yaml", "--report", "report.json", "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    fs::remove(dir_ / "report.json");
    const ProcessResult r = run_spillway(args, dir_.path(), false);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return json::parse(read_text(dir_ / "report.json"));
  }

  static const json& node(const json& report, const std::string& name) {
    for (const auto& n : report.at("nodes"))
      if (n.at("name") == name) return n;
    throw std::runtime_error("no node " + name + " in report");
  }

  std::vector<fs::path> temporaries() {
    std::vector<fs::path> out;
    for (const auto& e : fs::directory_iterator(dir_ / "out"))
      if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path());
    return out;
  }

  TempDir dir_;
};

TEST_F(Movie, FilmOfThePreviewReadsBackWithEveryFrameAtItsRate) {
  const json report = run({});
  ASSERT_TRUE(fs::exists(dir_ / "out/film.mp4"));
  const json p = probe(dir_ / "out/film.mp4");
  const json& v = p.at("streams").at(0);
  // Debian's libavcodec (the ffmpeg program's too) has libx264; another build may fall back to MPEG-4.
  const bool x264 = std::system("ffmpeg -hide_banner -encoders 2>/dev/null | grep -q libx264") == 0;
  EXPECT_EQ(v.at("codec_name"), x264 ? "h264" : "mpeg4");
  EXPECT_EQ(v.at("pix_fmt"), "yuv420p");
  EXPECT_EQ(v.at("width"), 160);
  EXPECT_EQ(v.at("height"), 90);
  EXPECT_EQ(v.at("r_frame_rate"), "24/1");
  EXPECT_EQ(v.at("nb_read_frames"), "24");
  EXPECT_NEAR(std::stod(p.at("format").at("duration").get<std::string>()), 1.0, 1e-6);
  EXPECT_NE(p.at("format").at("format_name").get<std::string>().find("mp4"), std::string::npos);
  EXPECT_EQ(node(report, "look").at("ran"), 24);
  EXPECT_EQ(node(report, "film").at("ran"), 1);
  // The run report lists the film among the files written.
  bool listed = false;
  for (const auto& f : report.at("files"))
    listed = listed || (f.at("node") == "film" && f.at("bytes") == fs::file_size(dir_ / "out/film.mp4"));
  EXPECT_TRUE(listed) << report.at("files").dump();
  EXPECT_TRUE(temporaries().empty());
}

TEST_F(Movie, OddSizesAndOtherRatesAndTheMpeg4Codec) {
  run({"--set", "look.width=161", "--set", "film.fps=12.5", "--set", "film.codec=mpeg4"});
  const json p = probe(dir_ / "out/film.mp4");
  const json& v = p.at("streams").at(0);
  EXPECT_EQ(v.at("codec_name"), "mpeg4");
  EXPECT_EQ(v.at("width"), 162);  // 4:2:0 needs even sizes
  EXPECT_EQ(v.at("r_frame_rate"), "25/2");
  EXPECT_EQ(v.at("nb_read_frames"), "24");
  EXPECT_NEAR(std::stod(p.at("format").at("duration").get<std::string>()), 24 / 12.5, 1e-3);
}

TEST_F(Movie, RerunIsACacheHitAndADeletedFilmIsMadeAgain) {
  run({});
  const std::string first = read_text(dir_ / "out/film.mp4");
  const json again = run({});
  EXPECT_EQ(node(again, "film").at("ran"), 0);
  EXPECT_EQ(node(again, "film").at("disk_hits"), 1);
  EXPECT_EQ(node(again, "look").at("ran"), 0);
  fs::remove(dir_ / "out/film.mp4");
  const json remade = run({});
  EXPECT_EQ(node(remade, "film").at("ran"), 1);
  EXPECT_EQ(node(remade, "look").at("ran"), 0);  // its frames come from the cache
  EXPECT_EQ(probe(dir_ / "out/film.mp4").at("streams").at(0).at("nb_read_frames"), "24");
  // Targeting the pictures alone leaves the film out.
  const json pictures = run({"--target", "look", "--set", "look.height=80"});
  EXPECT_EQ(node(pictures, "look").at("ran"), 24);
  EXPECT_FALSE(node(pictures, "film").at("needed").get<bool>());
  EXPECT_EQ(probe(dir_ / "out/film.mp4").at("streams").at(0).at("height"), 90);
}

TEST_F(Movie, AnInterruptedOrKilledRunLeavesTheOldFilmWhole) {
  run({});
  const std::string before = read_text(dir_ / "out/film.mp4");
  // The frames are cached, so this run only encodes (lossless, slower), then is interrupted mid-film.
  Child child({"run", "graph.yaml", "--quiet", "--set", "film.crf=0", "--set", "film.fps=12"}, dir_.path(), false);
  const auto t0 = std::chrono::steady_clock::now();
  while (temporaries().empty() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  ASSERT_FALSE(temporaries().empty()) << "the film's temporary never appeared";
  ASSERT_EQ(kill(child.pid(), SIGINT), 0);
  const ProcessResult r = child.wait();
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("interrupted"), std::string::npos) << r.err;
  EXPECT_EQ(read_text(dir_ / "out/film.mp4"), before);
  EXPECT_TRUE(temporaries().empty());

  // Killed outright, mid-film: the film is still the old one (the temporary is all that is left).
  Child killed({"run", "graph.yaml", "--quiet", "--set", "film.crf=0", "--set", "film.fps=10"}, dir_.path(), false);
  const auto t1 = std::chrono::steady_clock::now();
  while (temporaries().empty() && std::chrono::steady_clock::now() - t1 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  ASSERT_FALSE(temporaries().empty()) << "the film's temporary never appeared";
  ASSERT_EQ(kill(killed.pid(), SIGKILL), 0);
  EXPECT_EQ(killed.wait().exit_code, -SIGKILL);
  EXPECT_EQ(read_text(dir_ / "out/film.mp4"), before);
  EXPECT_EQ(probe(dir_ / "out/film.mp4").at("streams").at(0).at("nb_read_frames"), "24");
}

TEST_F(Movie, ASecondSignalRemovesTheFilmsTemporaryOnItsWayOut) {
  // The second signal exits from the handler, which removes only the temporaries registered with it
  // (spillway/exit_cleanup.hpp): the film's was not, and stayed. The run is stopped mid-film and sent
  // both signals while stopped, so that it gets them together on waking, before the first could stop
  // it cleanly (which removes the temporary the ordinary way).
  run({});
  const std::string before = read_text(dir_ / "out/film.mp4");
  bool caught = false;
  for (int attempt = 0; attempt < 5 && !caught; ++attempt) {
    // Another rate each time, so that the film is made again rather than found in the cache.
    const std::string fps = "film.fps=" + std::to_string(5 + attempt);
    Child child({"run", "graph.yaml", "--quiet", "--set", "film.crf=0", "--set", fps}, dir_.path(), false);
    const auto t0 = std::chrono::steady_clock::now();
    while (temporaries().empty() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    ASSERT_EQ(kill(child.pid(), SIGSTOP), 0);
    while (process_state(child.pid()) != 'T' && process_state(child.pid()) != 'Z' && process_state(child.pid()) != 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    caught = process_state(child.pid()) == 'T' && !temporaries().empty();
    if (caught) {
      ASSERT_EQ(kill(child.pid(), SIGINT), 0);
      ASSERT_EQ(kill(child.pid(), SIGTERM), 0);
    }
    ASSERT_EQ(kill(child.pid(), SIGCONT), 0);
    const ProcessResult r = child.wait();
    if (!caught) continue;  // the film was done before the stop: again
    EXPECT_TRUE(r.exit_code == 128 + SIGINT || r.exit_code == 128 + SIGTERM) << r.exit_code << ": " << r.err;
    EXPECT_NE(r.err.find("interrupted again, exiting at once"), std::string::npos) << r.err;
    EXPECT_TRUE(temporaries().empty()) << temporaries().front();
    EXPECT_EQ(read_text(dir_ / "out/film.mp4"), before);
  }
  ASSERT_TRUE(caught) << "no run was caught with the film's temporary open";
}

TEST_F(Movie, APathThatIsNotMp4IsAGraphErrorNamingNodeAndParameter) {
  write_text(dir_ / "bad.yaml", graph(24).replace(graph(24).find("out/film.mp4"), 12, "out/film.avi"));
  const ProcessResult r = run_spillway({"validate", "bad.yaml"}, dir_.path(), false);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("bad.yaml:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'path'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("film"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("must end in .mp4"), std::string::npos) << r.err;
}

}  // namespace

namespace {

std::string command_output(const std::string& command) {
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run " + command);
  std::string text;
  char buffer[4096];
  while (std::size_t n = std::fread(buffer, 1, sizeof buffer, pipe)) text.append(buffer, n);
  pclose(pipe);
  return text;
}

}  // namespace

// FFmpeg's libraries (some hundred shared libraries with their dependencies) are the encoder
// module's alone: neither the program nor the preview family needs them, so a start that writes no
// film does not load them; the film tests above show that the module is found when one is written.
TEST(MovieModule, FfmpegIsLoadedOnlyByTheEncoderModule) {
  const fs::path lib = fs::path(spillway_bin()).parent_path().parent_path() / "lib";
  ASSERT_TRUE(fs::exists(lib / "libspillway_movie.so")) << lib;
  const auto needed = [](const fs::path& file) {
    return command_output("readelf -d '" + file.string() + "' 2>&1 | grep NEEDED");
  };
  EXPECT_EQ(needed(spillway_bin()).find("libav"), std::string::npos) << needed(spillway_bin());
  EXPECT_EQ(needed(lib / "libspillway_preview.so").find("libav"), std::string::npos);
  EXPECT_NE(needed(lib / "libspillway_movie.so").find("libavcodec"), std::string::npos);
  // What the dynamic loader actually opens at a start (every family registers its nodes).
  const std::string loaded = command_output("LD_DEBUG=libs '" + spillway_bin() + "' nodes 2>&1 >/dev/null");
  EXPECT_NE(loaded.find("libspillway_preview.so"), std::string::npos) << "LD_DEBUG shows no loading at all";
  EXPECT_EQ(loaded.find("libavcodec"), std::string::npos);
}
