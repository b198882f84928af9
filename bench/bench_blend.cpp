// Blending two particle databases (nodes/database/blend.hpp): one group of 566
// particles in each (the paper's Fig. 7 figure: 664.6 s for blending two groups of
// 566 particles; the aim here is under 50 ms), trajectories of 100 frames captured
// in the middle, A moving along -x and B along -x with a sideways drift, B's box
// elsewhere (translated). Reports the blend (exact matching + trajectories) in ms.
#include <benchmark/benchmark.h>

#include <random>

#include "spillway/database/blend.hpp"
#include "spillway/database/group_db.hpp"

namespace {

using namespace spillway::database;

std::shared_ptr<GroupDB> one_group_db(std::uint64_t seed, std::array<double, 3> centre, float vx, float vy) {
  constexpr std::size_t n = 566, frames = 100;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f), v(-0.1f, 0.1f);
  Group g;
  g.first_frame = 10;
  g.capture_frame = 60;
  for (std::size_t i = 0; i < n; ++i) g.ids.push_back(seed * 100000 + i);
  g.trajectory.resize(frames * n * 3);
  g.alive.assign(frames * n, 1);
  g.velocity_at_capture.assign(3 * n, 0.0f);
  for (std::size_t i = 0; i < n; ++i) {
    const float x0 = u(rng), y0 = v(rng), z0 = v(rng);
    for (std::size_t r = 0; r < frames; ++r) {
      const float t = static_cast<float>(r) - 50.0f;
      float* p = &g.trajectory[3 * (r * n + i)];
      p[0] = x0 + vx * t;
      p[1] = y0 + vy * t;
      p[2] = z0 - 0.0005f * t;
    }
  }
  std::vector<Group> groups;
  groups.push_back(std::move(g));
  return std::make_shared<GroupDB>(centre, std::array<double, 3>{centre[0] - 0.05, centre[1] - 0.1, centre[2] - 0.1},
                                   std::array<double, 3>{centre[0] + 0.05, centre[1] + 0.1, centre[2] + 0.1}, 30.0,
                                   "bench", std::move(groups));
}

void BM_Blend566(benchmark::State& state) {
  const auto a = one_group_db(1, {0.07, 0.5, 0.0}, -0.05f, 0.0f);
  const auto b = one_group_db(2, {0.95, 0.0, 0.0}, -0.05f, 0.002f);
  BlendOptions o;
  o.window = 10;
  o.weight = state.range(0) ? BlendWeight::Smooth : BlendWeight::Linear;
  BlendStats stats;
  for (auto _ : state) {
    auto out = blend_databases(*a, *b, o, &stats);
    benchmark::DoNotOptimize(out);
  }
  state.counters["cost_m2"] = stats.cost.empty() ? 0.0 : stats.cost[0];
}
BENCHMARK(BM_Blend566)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
