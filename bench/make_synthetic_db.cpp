// Writes a synthetic particle database (a GroupDB, HDF5, the layout of
// docs/formats.md) for the distributed and large-database benchmarks
// (bench/run_mpi_bench.sh, bench/run_large_db_bench.sh).
//
//   make_synthetic_db G N SEED OUT [FRAMES=8] [VARIATION=1]
//
// G groups of N particles. Each group's capture positions are deterministic random
// points (std::mt19937_64 seeded from SEED and the group index, so group g is the same
// whatever G is) uniform in a block inside the capture box (0.2 x 0.4 x 0.2 m, centred):
// the block's half extents are 0.08 x 0.16 x 0.06 m, each stretched by up to
// +-10% x VARIATION and shifted by up to +-0.01 m x VARIATION per group, so that the
// groups differ as a river's do (the depth and the spread of the water vary a little) and
// the similarity matrix has structure to get right. VARIATION 0: every group from the same
// distribution. Trajectories are short straight lines at 1.2 m/s along +x (FRAMES rows, the
// capture in the middle), every particle alive throughout; group g is first seen at 3 g.
#include <array>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "spillway/database/group_db.hpp"
#include "spillway/h5.hpp"

namespace {

using spillway::database::Group;
using spillway::database::GroupDB;

bool parse_double(const char* text, double& out) {
  const std::string s(text);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size();
}

bool parse(const char* text, std::uint64_t& out) {
  const std::string s(text);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size();
}

Group make_group(std::size_t g, std::size_t n, std::size_t frames, std::uint64_t seed, double variation) {
  // One generator per group, seeded from (seed, g): a group does not depend on G.
  std::seed_seq seq{seed, static_cast<std::uint64_t>(g)};
  std::mt19937_64 rng(seq);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double v = variation;
  const double sx = 0.08 * (1.0 + 0.1 * v * u(rng)), sy = 0.16 * (1.0 + 0.1 * v * u(rng)),
               sz = 0.06 * (1.0 + 0.1 * v * u(rng));
  const double cx = 0.01 * v * u(rng), cy = 0.01 * v * u(rng), cz = 0.01 * v * u(rng);
  Group grp;
  grp.first_frame = static_cast<std::int64_t>(3 * g);
  grp.capture_frame = grp.first_frame + static_cast<std::int64_t>(frames / 2);
  grp.ids.resize(n);
  grp.trajectory.resize(frames * n * 3);
  grp.alive.assign(frames * n, 1);
  grp.velocity_at_capture.resize(3 * n);
  constexpr float step = 0.04f;  // 1.2 m/s at 30 fps
  for (std::size_t i = 0; i < n; ++i) {
    grp.ids[i] = static_cast<std::uint64_t>(g) * n + i;
    const float x = static_cast<float>(cx + sx * u(rng)), y = static_cast<float>(cy + sy * u(rng)),
                z = static_cast<float>(cz + sz * u(rng));
    for (std::size_t r = 0; r < frames; ++r) {
      float* p = &grp.trajectory[3 * (r * n + i)];
      p[0] = x + step * (static_cast<float>(r) - static_cast<float>(frames / 2));
      p[1] = y;
      p[2] = z;
    }
    grp.velocity_at_capture[3 * i] = 1.2f;
    grp.velocity_at_capture[3 * i + 1] = 0.0f;
    grp.velocity_at_capture[3 * i + 2] = 0.0f;
  }
  return grp;
}

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t groups = 0, n = 0, seed = 0, frames = 8;
  double variation = 1.0;
  if (argc < 5 || argc > 7 || !parse(argv[1], groups) || !parse(argv[2], n) || !parse(argv[3], seed) ||
      (argc >= 6 && !parse(argv[5], frames)) || (argc == 7 && !parse_double(argv[6], variation)) || groups < 1 ||
      n < 1 || frames < 1 || !(variation >= 0.0 && variation <= 5.0)) {
    std::fprintf(stderr, "usage: make_synthetic_db GROUPS PARTICLES SEED OUT.h5 [FRAMES=8] [VARIATION=1, 0..5]\n");
    return 2;
  }
  try {
    std::vector<Group> out;
    out.reserve(groups);
    for (std::size_t g = 0; g < groups; ++g) out.push_back(make_group(g, n, frames, seed, variation));
    const std::array<double, 3> origin{1.5, 0.2, 0.2};
    const GroupDB db(origin, {origin[0] - 0.1, origin[1] - 0.2, origin[2] - 0.1},
                     {origin[0] + 0.1, origin[1] + 0.2, origin[2] + 0.1}, 30.0,
                     "synthetic " + std::to_string(groups) + "x" + std::to_string(n) + " seed " + std::to_string(seed) +
                         " variation " + std::to_string(variation),
                     std::move(out));
    const std::filesystem::path path(argv[4]);
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
    auto file = spillway::h5::File::create(path);
    db.save(file);
    file.close();
    std::printf("%s: %llu groups x %llu particles, %llu frames, %zu bytes in memory\n", argv[4],
                static_cast<unsigned long long>(groups), static_cast<unsigned long long>(n),
                static_cast<unsigned long long>(frames), db.bytes());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_synthetic_db: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
