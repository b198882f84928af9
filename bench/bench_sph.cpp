// SPH building blocks, per particle. So far the neighbour search: building the grid
// and all neighbour lists for a block of water on a lattice (spacing 0.02 m, search
// radius two spacings, as the solver uses). Solver steps per particle follow when the
// solver is stable at these sizes (see the SPH issue's notes).
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "sph/boundary.hpp"
#include "sph/neighbor_grid.hpp"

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

}  // namespace

BENCHMARK_MAIN();
