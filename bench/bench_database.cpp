// The database stage: assembling endless frames (1,000 consecutive frames of
// about 20,000 particles, and frame 1,000,000 on its own) and the full
// similarity matrix of a 20-group database. A synthetic database shaped like the
// river's (20 groups of 1,000 particles, trajectories of 75 frames, capture in
// the middle, an emission every 3 frames: about 25 emissions and 20,000
// particles in a frame). docs/performance.md holds the figures.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "spillway/database/assembly.hpp"
#include "spillway/database/assignment.hpp"
#include "spillway/database/group_db.hpp"
#include "spillway/database/sequence.hpp"
#include "spillway/database/similarity_methods.hpp"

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

/// A uniform chain with min_gap 9 (just under half the groups); `block` 0: one chain from emission 0, else drawn in
/// blocks (random access).
std::shared_ptr<Sequence> uniform_sequence(std::size_t groups, double interval, std::int64_t block = 64) {
  std::vector<double> p(groups * groups, 1.0 / static_cast<double>(groups));
  return std::make_shared<Sequence>(groups, std::move(p), "bench", interval, 7, 0, 9, std::vector<std::int64_t>{}, block);
}

/// 1,000 consecutive frames from state.range(0) on, one cursor, drawn in blocks (state.range(1) = 1) or as one chain.
void BM_Assemble1000Frames(benchmark::State& state) {
  const auto db = synthetic_db(20, 1000, 75);
  const auto seq = uniform_sequence(20, 3.0, state.range(1) ? 64 : 0);
  double particles = 0.0;
  for (auto _ : state) {
    SequenceCursor cursor(*seq);
    particles = 0.0;
    for (std::int64_t f = state.range(0); f < state.range(0) + 1000; ++f) {
      ParticleFields fields = assemble_frame(*db, *seq, f, 3.0, cursor);
      particles += static_cast<double>(fields.ids.size());
      benchmark::DoNotOptimize(fields.positions.data());
    }
  }
  state.counters["particles_per_frame"] = particles / 1000.0;
}
BENCHMARK(BM_Assemble1000Frames)->Args({0, 1})->Args({1000000, 1})->Args({0, 0})->Unit(benchmark::kMillisecond)->UseRealTime();

/// Frame state.range(0) alone, cold (a fresh cursor), the schedule drawn in blocks (state.range(1) = 1) or as
/// one chain from emission 0 (0): with blocks frame 10^9 costs what frame 10 does.
void BM_AssembleFrameCold(benchmark::State& state) {
  const auto db = synthetic_db(20, 1000, 75);
  const auto seq = uniform_sequence(20, 3.0, state.range(1) ? 64 : 0);
  for (auto _ : state) {
    SequenceCursor cursor(*seq);
    ParticleFields fields = assemble_frame(*db, *seq, state.range(0), 3.0, cursor);
    benchmark::DoNotOptimize(fields.positions.data());
  }
}
BENCHMARK(BM_AssembleFrameCold)->Args({10, 1})->Args({1000000, 1})->Args({1000000000, 1})->Args({10, 0})->Args({1000000, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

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

/// 20 groups of 700 capture positions whose clouds differ (each its own stretch
/// and shift), so that D has structure to get right.
std::vector<std::vector<double>> structured_groups(std::size_t m, std::size_t n) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<std::vector<double>> out(m, std::vector<double>(3 * n));
  for (std::size_t g = 0; g < m; ++g) {
    const double sx = 0.05 + 0.05 * u(rng) * u(rng), sy = 0.1 + 0.05 * u(rng), sz = 0.05 + 0.03 * u(rng);
    const double cx = 0.03 * u(rng), cz = 0.02 * u(rng);
    for (std::size_t k = 0; k < n; ++k) {
      out[g][3 * k] = cx + sx * u(rng);
      out[g][3 * k + 1] = sy * u(rng);
      out[g][3 * k + 2] = cz + sz * u(rng);
    }
  }
  return out;
}

/// Each similarity method on the same database: run time, and its error against
/// the exact D: relative RMS over the pairs, and the share of groups whose most
/// similar other group is the exact one's.
void BM_SimilarityMethod(benchmark::State& state) {
  static const auto groups = structured_groups(20, 700);
  static const auto exact = compute_similarity(groups, SimilarityOptions{});
  SimilarityOptions o;
  const int which = static_cast<int>(state.range(0));
  o.method = which == 0 ? "exact" : which == 1 ? "sliced" : "representatives";
  o.directions = static_cast<int>(state.range(1));
  o.representatives = static_cast<int>(state.range(1));
  SimilarityResult r;
  for (auto _ : state) r = compute_similarity(groups, o);
  const std::size_t m = groups.size();
  double se = 0.0, ref = 0.0;
  std::size_t same_nearest = 0;
  for (std::size_t i = 0; i < m; ++i) {
    std::size_t best_exact = i == 0 ? 1 : 0, best = best_exact;
    for (std::size_t j = 0; j < m; ++j) {
      if (j == i) continue;
      se += (r.d[i * m + j] - exact.d[i * m + j]) * (r.d[i * m + j] - exact.d[i * m + j]);
      ref += exact.d[i * m + j] * exact.d[i * m + j];
      if (exact.d[i * m + j] < exact.d[i * m + best_exact]) best_exact = j;
      if (r.d[i * m + j] < r.d[i * m + best]) best = j;
    }
    same_nearest += best == best_exact ? 1 : 0;
  }
  state.counters["rel_rms_error"] = std::sqrt(se / ref);
  state.counters["same_nearest_share"] = static_cast<double>(same_nearest) / static_cast<double>(m);
}
BENCHMARK(BM_SimilarityMethod)
    ->ArgNames({"method", "k"})
    ->Args({0, 0})
    ->Args({1, 8})
    ->Args({1, 32})
    ->Args({1, 128})
    ->Args({2, 16})
    ->Args({2, 64})
    ->Args({2, 256})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
