// Water against a small solid obstacle: graphs/validation/ball_in_pipe.yaml run by the real program, its
// HDF5 frames read back through the engine's loader, and every particle's depth inside the ball measured.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

#include "spillway/h5.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using namespace spillway;
using spillway::testing::ProcessResult;
using spillway::testing::run_spillway;
using spillway::testing::source_dir;
using spillway::testing::TempDir;

std::shared_ptr<const Particles> load_frame(const fs::path& file) {
  h5::File in = h5::File::open(file);
  auto value = std::dynamic_pointer_cast<const Particles>(load_value(in.attr_string("type"), in));
  if (!value) throw std::runtime_error(file.string() + " does not hold particles");
  return value;
}

// The ball's water at water's viscosity: the recirculation behind it brings water short of its rest density
// back against it, which a ball sampled on the fluid's lattice (29-32 particles with gaps, psi capped) let
// 7-9 mm in. Sampled at half the spacing, no particle in any frame is deeper than r/2 inside it.
TEST(SphObstacle, NoParticleEntersASmallBallInAPipe) {
  TempDir dir;
  fs::copy_file(source_dir() / "graphs" / "validation" / "ball_in_pipe.yaml", dir.path() / "ball_in_pipe.yaml");
  const ProcessResult r = run_spillway({"run", "ball_in_pipe.yaml", "--cache", "off"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The graph's ball and particle radius.
  const double c[3] = {0.36, 0.0, 0.0}, radius = 0.04, particle_radius = 0.01;
  double deepest = -1.0;
  int frames = 0, frames_at_ball = 0;
  for (int k = 0; k <= 60; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "out/ball_in_pipe/frame.%04d.h5", k);
    const auto p = load_frame(dir.path() / name);
    ++frames;
    double nearest = 1e9;
    for (std::size_t i = 0; i < p->size(); ++i) {
      double d2 = 0.0;
      for (int a = 0; a < 3; ++a) {
        const double x = p->origin()[a] + static_cast<double>(p->positions()[3 * i + a]);
        d2 += (x - c[a]) * (x - c[a]);
      }
      nearest = std::min(nearest, std::sqrt(d2));
    }
    deepest = std::max(deepest, radius - nearest);
    // Water touches the ball: a particle within one spacing of its surface.
    if (nearest < radius + 2.0 * particle_radius) ++frames_at_ball;
  }
  std::printf("[ball in pipe] %d frames, %d with water at the ball, deepest particle %.2f mm inside (< 0: outside)\n",
              frames, frames_at_ball, deepest * 1e3);
  EXPECT_EQ(frames, 61);
  EXPECT_GE(frames_at_ball, 45);  // the flow reaches the ball by frame 8 and stays
  EXPECT_LT(deepest, 0.5 * particle_radius);
}

}  // namespace
