// The database stage: assembling endless frames (1,000 consecutive frames of
// about 20,000 particles, and frame 1,000,000 on its own) and the full
// similarity matrix of a 20-group database. A synthetic database shaped like the
// river's (20 groups of 1,000 particles, trajectories of 75 frames, capture in
// the middle, an emission every 3 frames: about 25 emissions and 20,000
// particles in a frame). docs/performance.md holds the figures.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "database/assembly.hpp"
#include "database/assignment.hpp"
#include "database/group_db.hpp"
#include "database/sequence.hpp"

namespace {

using namespace spillway::database;
using spillway::ParticleFields;

std::shared_ptr<GroupDB> synthetic_db(std::size_t groups, std::size_t n, std::size_t frames) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  std::vector<Group> out(groups);
  for (std::size_t g = 0; g < groups; ++g) {
    Group& grp = out[g];
    grp.first_frame = static_cast<std::int64_t>(3 * g);
    grp.capture_frame = grp.first_frame + static_cast<std::int64_t>(frames / 2);
    for (std::size_t i = 0; i < n; ++i) grp.ids.push_back(g * n + i);
    grp.trajectory.resize(frames * n * 3);
    grp.alive.assign(frames * n, 1);
    grp.velocity_at_capture.assign(3 * n, 0.0f);
    for (std::size_t i = 0; i < n; ++i) {
      const float y = u(rng), z = u(rng), x0 = u(rng);
      for (std::size_t r = 0; r < frames; ++r) {
        float* p = &grp.trajectory[3 * (r * n + i)];
        p[0] = x0 + 0.04f * (static_cast<float>(r) - static_cast<float>(frames / 2));  // 1.2 m/s at 30 fps
        p[1] = y;
        p[2] = z;
      }
    }
  }
  return std::make_shared<GroupDB>(std::array<double, 3>{1.5, 0.2, 0.1}, std::array<double, 3>{1.4, 0.0, 0.0},
                                   std::array<double, 3>{1.6, 0.4, 0.2}, 30.0, "synthetic", std::move(out));
}

std::shared_ptr<Sequence> uniform_sequence(std::size_t groups, double interval) {
  std::vector<double> p(groups * groups, 1.0 / static_cast<double>(groups));
  return std::make_shared<Sequence>(groups, std::move(p), "bench", interval, 7, 0);
}

void BM_Assemble1000Frames(benchmark::State& state) {
  const auto db = synthetic_db(20, 1000, 75);
  const auto seq = uniform_sequence(20, 3.0);
  double particles = 0.0;
  for (auto _ : state) {
    std::vector<std::int64_t> chain;
    particles = 0.0;
    for (std::int64_t f = 0; f < 1000; ++f) {
      ParticleFields fields = assemble_frame(*db, *seq, f, 3.0, chain);
      particles += static_cast<double>(fields.ids.size());
      benchmark::DoNotOptimize(fields.positions.data());
    }
  }
  state.counters["particles_per_frame"] = particles / 1000.0;
}
BENCHMARK(BM_Assemble1000Frames)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_AssembleFrameOneMillion(benchmark::State& state) {
  const auto db = synthetic_db(20, 1000, 75);
  const auto seq = uniform_sequence(20, 3.0);
  for (auto _ : state) {
    std::vector<std::int64_t> chain;  // cold: the schedule from emission 0
    ParticleFields fields = assemble_frame(*db, *seq, 1000000, 3.0, chain);
    benchmark::DoNotOptimize(fields.positions.data());
  }
}
BENCHMARK(BM_AssembleFrameOneMillion)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SimilarityMatrix20Groups(benchmark::State& state) {
  // All 190 pairs of a 20-group database of `n` particles per group (serial here; the node runs pairs in parallel).
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  std::vector<std::vector<double>> pts(20, std::vector<double>(3 * n));
  for (auto& p : pts)
    for (double& x : p) x = u(rng);
  for (auto _ : state) {
    double total = 0.0;
    for (std::size_t i = 0; i < 20; ++i)
      for (std::size_t j = i + 1; j < 20; ++j) total += solve_assignment(squared_distance_costs(pts[i], pts[j]), n, n).cost;
    benchmark::DoNotOptimize(total);
  }
}
BENCHMARK(BM_SimilarityMatrix20Groups)->Arg(700)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
