// SPH cost per particle: the neighbour search (building the grid and all neighbour
// lists for a block of water on a lattice, spacing 0.02 m, search radius two
// spacings, as the solver uses), and whole solver steps of a dam break (a column
// twice as high as wide released against a wall of its tank) for DFSPH and WCSPH at
// about 20k and 100k particles. docs/performance.md holds the figures.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "spillway/sph/boundary.hpp"
#include "spillway/sph/neighbor_grid.hpp"
#include "spillway/sph/shapes.hpp"
#include "spillway/sph/solver.hpp"

namespace {

using namespace spillway::sph;

// A block of about `n` particles, twice as high as wide, on the floor of a container.
struct Scene {
  Aabb container, block;
};

Scene scene_for(std::int64_t n, double spacing) {
  const double side = std::cbrt(static_cast<double>(n) / 2.0) * spacing;  // w x w x 2w
  Scene s;
  s.block = Aabb{{0, 0, 0}, {side, side, 2 * side}};
  s.container = Aabb{{0, 0, 0}, {side * 2, side, 2.5 * side}};
  return s;
}

void BM_NeighborGrid_BuildFindAll(benchmark::State& state) {
  const double spacing = 0.02;
  const Scene s = scene_for(state.range(0), spacing);
  const std::vector<double> xyz = sample_box_lattice(s.block, spacing);
  NeighborGrid grid;
  std::vector<NeighborGrid::Index> offsets, indices;
  for (auto _ : state) {
    grid.build(xyz, 2 * spacing);
    grid.find_all(offsets, indices);
    benchmark::DoNotOptimize(indices.data());
  }
  const double n = static_cast<double>(xyz.size() / 3);
  state.counters["particles"] = n;
  state.counters["neighbours_per_particle"] = static_cast<double>(indices.size()) / n;
  state.counters["us_per_particle"] =
      benchmark::Counter(n * 1e-6, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_NeighborGrid_BuildFindAll)->Arg(20000)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The solver's path: a block already in grid order (as the solver keeps its particles), lists by
/// slot (no sort, no scatter).
void BM_NeighborGrid_BuildFindAllBySlot(benchmark::State& state) {
  const double spacing = 0.02;
  const Scene s = scene_for(state.range(0), spacing);
  const std::vector<double> xyz = sample_box_lattice(s.block, spacing);
  NeighborGrid grid;
  grid.build(xyz, 2 * spacing);
  std::vector<double> sorted(xyz.size());
  for (std::size_t k = 0; k < grid.size(); ++k) {
    for (int a = 0; a < 3; ++a) sorted[3 * k + a] = xyz[3 * grid.sorted_order()[k] + a];
  }
  std::vector<NeighborGrid::Index> offsets, indices;
  for (auto _ : state) {
    grid.build(sorted, 2 * spacing);
    grid.find_all_by_slot(offsets, indices);
    benchmark::DoNotOptimize(indices.data());
  }
  const double n = static_cast<double>(sorted.size() / 3);
  state.counters["neighbours_per_particle"] = static_cast<double>(indices.size()) / n;
  state.counters["us_per_particle"] =
      benchmark::Counter(n * 1e-6, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_NeighborGrid_BuildFindAllBySlot)->Arg(20000)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

/// Solver steps of a dam break: 20 warm-up steps untimed, then one timed step per
/// iteration. Counters: µs per particle-step, particle updates per second, the
/// mean step, and the cost per particle per simulated millisecond (what compares
/// the two methods at equal simulated time, since WCSPH takes far smaller steps).
void BM_Solver_DamBreak(benchmark::State& state) {
  const double spacing = 0.02;
  const Scene s = scene_for(state.range(1), spacing);
  SolverParams p;
  p.method = state.range(0) == 0 ? Method::dfsph : Method::wcsph;
  p.particle_radius = 0.5 * spacing;
  p.viscosity = 0.01;
  p.expected_max_speed = std::sqrt(2.0 * 9.81 * (s.block.upper[2] - s.block.lower[2]));
  Solver solver(p);
  LatticeSpec lattice;
  lattice.spacing = spacing;
  solver.add_boundary(sample_box_container_open_top(s.container, lattice));
  solver.add_fluid(sample_box_lattice(s.block, spacing));
  for (int k = 0; k < 20; ++k) solver.step();  // past the first instants of the release
  double simulated = 0.0;
  std::uint64_t steps = 0;
  for (auto _ : state) {
    simulated += solver.step();
    ++steps;
  }
  const double n = static_cast<double>(solver.size());
  state.counters["particles"] = n;
  state.counters["us_per_particle_step"] =
      benchmark::Counter(n * 1e-6, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["particle_updates_per_s"] = benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["dt_mean_ms"] = 1e3 * simulated / static_cast<double>(steps);
  const auto& m = solver.metrics();
  state.counters["density_iterations"] = m.density_iterations_mean;
}
BENCHMARK(BM_Solver_DamBreak)
    ->ArgNames({"wcsph", "n"})
    ->Args({0, 20000})
    ->Args({1, 20000})
    ->Args({0, 100000})
    ->Args({1, 100000})
    ->Iterations(20)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
