// The uniform-grid neighbour search against brute force, on awkward clouds and thread counts.
#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "spillway/sph/neighbor_grid.hpp"

using spillway::sph::NeighborGrid;
using Index = NeighborGrid::Index;

namespace {

using Lists = std::vector<std::vector<Index>>;

/// Every j != i with |x_j - x_i|^2 < r^2, computed as the grid computes it.
Lists brute_force(const std::vector<double>& xyz, double radius) {
  const std::size_t n = xyz.size() / 3;
  Lists lists(n);
  const double r2 = radius * radius;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const double dx = xyz[3 * j] - xyz[3 * i];
      const double dy = xyz[3 * j + 1] - xyz[3 * i + 1];
      const double dz = xyz[3 * j + 2] - xyz[3 * i + 2];
      if (dx * dx + dy * dy + dz * dz < r2) lists[i].push_back(static_cast<Index>(j));
    }
  }
  return lists;
}

Lists from_find_all(const NeighborGrid& grid) {
  std::vector<Index> offsets;
  std::vector<Index> indices;
  grid.find_all(offsets, indices);
  EXPECT_EQ(offsets.size(), grid.size() + 1);
  Lists lists(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) {
    lists[i].assign(indices.begin() + offsets[i], indices.begin() + offsets[i + 1]);
    EXPECT_TRUE(std::is_sorted(lists[i].begin(), lists[i].end())) << i;
  }
  return lists;
}

Lists from_for_each(const NeighborGrid& grid) {
  Lists lists(grid.size());
  for (std::size_t i = 0; i < grid.size(); ++i) {
    grid.for_each_neighbor(i, [&](Index j, double r2) {
      EXPECT_LT(r2, grid.radius() * grid.radius());
      lists[i].push_back(j);
    });
    std::sort(lists[i].begin(), lists[i].end());
  }
  return lists;
}

std::vector<double> random_cloud(std::size_t n, double size, std::uint64_t seed, double offset = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, size);
  std::vector<double> xyz(3 * n);
  for (double& v : xyz) v = offset + u(rng);
  return xyz;
}

/// Each point's list from for_each_neighbor_of_point, in the order it visits them.
Lists from_point_queries(const NeighborGrid& grid, const std::vector<double>& points) {
  Lists lists(points.size() / 3);
  for (std::size_t q = 0; q < lists.size(); ++q) {
    grid.for_each_neighbor_of_point({points[3 * q], points[3 * q + 1], points[3 * q + 2]},
                                    [&](Index j) { lists[q].push_back(j); });
  }
  return lists;
}

Lists from_offsets(const std::vector<Index>& offsets, const std::vector<Index>& indices) {
  Lists lists(offsets.size() - 1);
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    lists[i].assign(indices.begin() + offsets[i], indices.begin() + offsets[i + 1]);
  }
  return lists;
}

/// The batched queries (the solver's fast paths) against the one-at-a-time ones: find_all_by_slot is
/// find_all in slot space, and find_all_of_points gives for_each_neighbor_of_point's lists in its
/// order, for points in the grid's order, in random order and off the cloud, prepared or not.
void expect_batched_lists_match(NeighborGrid& grid, const std::vector<double>& xyz, const Lists& expected,
                                const std::string& what) {
  const auto order = grid.sorted_order();
  std::vector<Index> slot_of(order.size());
  for (std::size_t s = 0; s < order.size(); ++s) slot_of[order[s]] = static_cast<Index>(s);
  std::vector<Index> offsets, indices;
  grid.find_all_by_slot(offsets, indices);
  const Lists by_slot = from_offsets(offsets, indices);
  ASSERT_EQ(by_slot.size(), expected.size()) << what;
  for (std::size_t s = 0; s < by_slot.size(); ++s) {
    std::vector<Index> want;
    for (const Index j : expected[order[s]]) want.push_back(slot_of[j]);
    std::sort(want.begin(), want.end());
    ASSERT_EQ(by_slot[s], want) << what << ": slot " << s;  // sorted as found, no sort needed
  }
  // Query points: every particle in grid order, then jittered copies of a random subset reaching
  // a radius past the cloud's box.
  std::vector<double> points;
  for (const Index i : order) points.insert(points.end(), {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
  const std::vector<double> jitter = random_cloud(xyz.size() / 3 / 7 + 1, 4.0 * grid.radius(), 9, -2.0 * grid.radius());
  for (std::size_t q = 0; 3 * q < jitter.size(); ++q) {
    const std::size_t i = (q * 7919) % (xyz.size() / 3);
    for (int a = 0; a < 3; ++a) points.push_back(xyz[3 * i + a] + jitter[3 * q + a]);
  }
  const Lists want = from_point_queries(grid, points);
  for (const bool prepared : {false, true}) {
    if (prepared) grid.prepare_point_queries();
    grid.find_all_of_points(points, offsets, indices);
    const Lists found = from_offsets(offsets, indices);
    ASSERT_EQ(found.size(), want.size()) << what;
    for (std::size_t q = 0; q < want.size(); ++q) {
      ASSERT_EQ(found[q], want[q]) << what << ": point " << q << (prepared ? ", prepared" : "");
    }
  }
  // Buffers kept across queries (the solver's, one for both kinds of list): the same lists, whatever
  // the buffers held before.
  NeighborGrid::ListScratch scratch;
  for (int again = 0; again < 2; ++again) {
    grid.find_all_by_slot(offsets, indices, &scratch);
    ASSERT_EQ(from_offsets(offsets, indices), by_slot) << what << ": by slot with kept buffers";
    grid.find_all_of_points(points, offsets, indices, &scratch);
    ASSERT_EQ(from_offsets(offsets, indices), want) << what << ": points with kept buffers";
  }
}

void expect_matches_brute_force(const std::vector<double>& xyz, double radius, const std::string& what) {
  NeighborGrid grid;
  grid.build(xyz, radius);
  const Lists expected = brute_force(xyz, radius);
  const Lists found = from_find_all(grid);
  ASSERT_EQ(found.size(), expected.size()) << what;
  std::size_t pairs = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(found[i], expected[i]) << what << ": particle " << i;
    pairs += expected[i].size();
  }
  EXPECT_EQ(from_for_each(grid), expected) << what;
  // The point query around a particle finds it as well as its neighbours.
  for (std::size_t i = 0; i < expected.size(); i += 97) {
    std::vector<Index> around;
    grid.for_each_neighbor_of_point({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]},
                                    [&](Index j) { around.push_back(j); });
    std::sort(around.begin(), around.end());
    std::vector<Index> with_self = expected[i];
    with_self.insert(std::lower_bound(with_self.begin(), with_self.end(), static_cast<Index>(i)),
                     static_cast<Index>(i));
    ASSERT_EQ(around, with_self) << what << ": point at particle " << i;
  }
  EXPECT_GT(pairs, 0u) << what;
  expect_batched_lists_match(grid, xyz, expected, what);
}

}  // namespace

TEST(NeighborGrid, RandomCloudsMatchBruteForce) {
  const std::vector<double> xyz = random_cloud(10000, 1.0, 1);
  for (double radius : {0.01, 0.04, 0.1, 0.25}) {
    expect_matches_brute_force(xyz, radius, "radius " + std::to_string(radius));
    // The batched scans' scalar form (what a CPU without AVX2 runs) gives the same lists.
    NeighborGrid::force_scalar_scan(true);
    expect_matches_brute_force(xyz, radius, "scalar scan, radius " + std::to_string(radius));
    NeighborGrid::force_scalar_scan(false);
  }
}

TEST(NeighborGrid, FlatAndElongatedClouds) {
  // A sheet (all z equal) and a thin rod: one cell thick in some axes.
  std::vector<double> sheet = random_cloud(5000, 2.0, 2);
  for (std::size_t i = 0; i < 5000; ++i) sheet[3 * i + 2] = 0.5;
  expect_matches_brute_force(sheet, 0.05, "sheet");
  std::vector<double> rod = random_cloud(5000, 0.01, 3);
  for (std::size_t i = 0; i < 5000; ++i) rod[3 * i] *= 1000.0;
  expect_matches_brute_force(rod, 0.03, "rod");
}

TEST(NeighborGrid, ClusteredAndDuplicatePoints) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> xyz;
  // Ten tight clusters with exact duplicates inside them, plus scattered points.
  for (int c = 0; c < 10; ++c) {
    const double cx = u(rng), cy = u(rng), cz = u(rng);
    for (int k = 0; k < 150; ++k) {
      const double jitter = (k % 3 == 0) ? 0.0 : 1e-3 * u(rng);
      xyz.insert(xyz.end(), {cx + jitter, cy, cz - jitter});
    }
  }
  const std::vector<double> scattered = random_cloud(1000, 1.0, 5);
  xyz.insert(xyz.end(), scattered.begin(), scattered.end());
  expect_matches_brute_force(xyz, 0.02, "clusters");

  // Everything in one place: each particle neighbours all the others.
  const std::vector<double> same(3 * 500, 0.25);
  NeighborGrid grid;
  grid.build(same, 0.1);
  EXPECT_EQ(grid.cell_count(), 1u);
  const Lists lists = from_find_all(grid);
  for (std::size_t i = 0; i < lists.size(); ++i) ASSERT_EQ(lists[i].size(), 499u) << i;
}

TEST(NeighborGrid, PairsAtExactlyTheRadiusAreLeftOut) {
  // A lattice of spacing 0.5 (exact in binary): axis neighbours lie exactly at the radius.
  std::vector<double> xyz;
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      for (int k = 0; k < 8; ++k) xyz.insert(xyz.end(), {0.5 * i, 0.5 * j, 0.5 * k});
  NeighborGrid grid;
  grid.build(xyz, 0.5);
  for (const auto& list : from_find_all(grid)) EXPECT_TRUE(list.empty());
  // Just beyond the spacing: the 6 axis neighbours (fewer on the faces).
  grid.build(xyz, std::nextafter(0.5, 1.0));
  const Lists lists = from_find_all(grid);
  EXPECT_EQ(lists[(3 * 8 + 3) * 8 + 3].size(), 6u);
  EXPECT_EQ(lists[0].size(), 3u);
  expect_matches_brute_force(xyz, std::nextafter(0.5, 1.0), "lattice");
}

TEST(NeighborGrid, FarFromTheOrigin) {
  // Metres of water 1e5 m away, in doubles...
  const std::vector<double> far = random_cloud(5000, 2.0, 6, 1.0e5);
  expect_matches_brute_force(far, 0.08, "far doubles");
  std::vector<double> mixed = random_cloud(5000, 2.0, 7);
  for (std::size_t i = 0; i < mixed.size(); i += 3) mixed[i] -= 3.0e5;
  expect_matches_brute_force(mixed, 0.08, "far negative x");

  // ... and as float offsets from a far origin, as Particles stores them.
  std::vector<float> offsets(far.size());
  std::vector<double> as_doubles(far.size());
  for (std::size_t i = 0; i < far.size(); ++i) {
    offsets[i] = static_cast<float>(far[i] - 1.0e5 - 1.0);
    as_doubles[i] = static_cast<double>(offsets[i]);
  }
  NeighborGrid grid;
  grid.build(std::span<const float>(offsets), 0.08);
  EXPECT_EQ(from_find_all(grid), brute_force(as_doubles, 0.08));
}

TEST(NeighborGrid, EmptyAndSingleParticle) {
  NeighborGrid grid;
  grid.build(std::span<const double>(), 0.1);
  EXPECT_EQ(grid.size(), 0u);
  EXPECT_EQ(grid.cell_count(), 0u);
  std::vector<Index> offsets{7, 7};
  std::vector<Index> indices{1};
  grid.find_all(offsets, indices);
  EXPECT_EQ(offsets, std::vector<Index>{0});
  EXPECT_TRUE(indices.empty());
  int calls = 0;
  grid.for_each_neighbor_of_point({0, 0, 0}, [&](Index) { ++calls; });
  EXPECT_EQ(calls, 0);

  const std::vector<double> one{1e5, -1e5, 3.0};
  grid.build(one, 0.1);
  EXPECT_EQ(grid.size(), 1u);
  grid.for_each_neighbor(0, [&](Index) { ++calls; });
  EXPECT_EQ(calls, 0);
  grid.find_all(offsets, indices);
  EXPECT_EQ(offsets, (std::vector<Index>{0, 0}));
  std::vector<Index> around;
  grid.for_each_neighbor_of_point({1e5 + 0.05, -1e5, 3.0}, [&](Index j) { around.push_back(j); });
  EXPECT_EQ(around, std::vector<Index>{0});
  around.clear();
  grid.for_each_neighbor_of_point({1e5 + 0.15, -1e5, 3.0}, [&](Index j) { around.push_back(j); });
  EXPECT_TRUE(around.empty());
  // A query point astronomically far away must not overflow anything.
  grid.for_each_neighbor_of_point({1e300, -1e300, 0.0}, [&](Index j) { around.push_back(j); });
  EXPECT_TRUE(around.empty());
}

TEST(NeighborGrid, PointQueriesOutsideTheCloud) {
  const std::vector<double> xyz = random_cloud(3000, 1.0, 8);
  NeighborGrid grid;
  const double radius = 0.1;
  grid.build(xyz, radius);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-0.3, 1.3);
  for (int q = 0; q < 300; ++q) {
    const std::array<double, 3> p{u(rng), u(rng), u(rng)};
    std::vector<Index> found;
    grid.for_each_neighbor_of_point(p, [&](Index j) { found.push_back(j); });
    std::sort(found.begin(), found.end());
    std::vector<Index> expected;
    for (std::size_t j = 0; j < 3000; ++j) {
      const double dx = xyz[3 * j] - p[0], dy = xyz[3 * j + 1] - p[1], dz = xyz[3 * j + 2] - p[2];
      if (dx * dx + dy * dy + dz * dz < radius * radius) expected.push_back(static_cast<Index>(j));
    }
    ASSERT_EQ(found, expected) << p[0] << " " << p[1] << " " << p[2];
  }
}

TEST(NeighborGrid, SameResultForOneAndTwoThreads) {
  // Larger than the grid's work chunk, so that the parallel paths really split.
  const std::vector<double> xyz = random_cloud(60000, 1.0, 10);
  const auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    NeighborGrid grid;
    grid.build(xyz, 0.03);
    std::vector<Index> offsets;
    std::vector<Index> indices;
    grid.find_all(offsets, indices);
    std::vector<Index> order(grid.sorted_order().begin(), grid.sorted_order().end());
    std::vector<Index> visit_order;
    for (std::size_t i = 0; i < grid.size(); i += 101)
      grid.for_each_neighbor(i, [&](Index j) { visit_order.push_back(j); });
    // The solver's paths: lists by slot, batched point queries.
    std::vector<Index> slot_offsets, slots, point_offsets, points;
    grid.find_all_by_slot(slot_offsets, slots);
    grid.prepare_point_queries();
    grid.find_all_of_points(xyz, point_offsets, points);
    slots.insert(slots.end(), slot_offsets.begin(), slot_offsets.end());
    points.insert(points.end(), point_offsets.begin(), point_offsets.end());
    visit_order.insert(visit_order.end(), slots.begin(), slots.end());
    visit_order.insert(visit_order.end(), points.begin(), points.end());
    return std::make_tuple(offsets, indices, order, visit_order);
  };
  const auto one = run(1);
  const auto two = run(2);
  EXPECT_EQ(std::get<0>(one), std::get<0>(two));
  EXPECT_EQ(std::get<1>(one), std::get<1>(two));
  EXPECT_EQ(std::get<2>(one), std::get<2>(two));
  EXPECT_EQ(std::get<3>(one), std::get<3>(two));
  EXPECT_GT(std::get<1>(one).size(), 60000u * 3);
}

TEST(NeighborGrid, SortedOrderIsAPermutationInCellOrder) {
  const std::vector<double> xyz = random_cloud(20000, 1.0, 11);
  NeighborGrid grid;
  grid.build(xyz, 0.05);
  std::vector<Index> order(grid.sorted_order().begin(), grid.sorted_order().end());
  std::vector<Index> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  std::vector<Index> identity(xyz.size() / 3);
  std::iota(identity.begin(), identity.end(), Index{0});
  EXPECT_EQ(sorted, identity);
  // Consecutive particles in that order are mostly close together.
  std::size_t close = 0;
  for (std::size_t s = 1; s < order.size(); ++s) {
    const double dx = xyz[3 * order[s]] - xyz[3 * order[s - 1]];
    const double dy = xyz[3 * order[s] + 1] - xyz[3 * order[s - 1] + 1];
    const double dz = xyz[3 * order[s] + 2] - xyz[3 * order[s - 1] + 2];
    if (std::sqrt(dx * dx + dy * dy + dz * dz) < 2 * 0.05 * std::sqrt(3.0)) ++close;
  }
  EXPECT_GT(close, order.size() * 9 / 10);
}

TEST(NeighborGrid, BadInputIsRefusedClearly) {
  NeighborGrid grid;
  const std::vector<double> xyz{0, 0, 0, 1, 1, 1};
  EXPECT_THROW(grid.build(xyz, 0.0), std::invalid_argument);
  EXPECT_THROW(grid.build(xyz, -1.0), std::invalid_argument);
  EXPECT_THROW(grid.build(xyz, std::nan("")), std::invalid_argument);
  EXPECT_THROW(grid.build(std::span<const double>(xyz.data(), 5), 0.1), std::invalid_argument);
  std::vector<double> bad = xyz;
  bad[4] = std::numeric_limits<double>::infinity();
  try {
    grid.build(bad, 0.1);
    FAIL() << "a non-finite coordinate was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("particle 1 has a non-finite y coordinate"), std::string::npos) << e.what();
  }
  // Far apart along one axis is fine (memory follows the particles, not the box)...
  const std::vector<double> line{0, 0, 0, 1e7, 0, 0, 1e7 + 1e-4, 0, 0};
  grid.build(line, 1e-3);
  const Lists lists = from_find_all(grid);
  EXPECT_EQ(lists, (Lists{{}, {2}, {1}}));
  // ... but a box of more than 2^63 cells cannot be keyed: a clear error, not a wrong answer.
  const std::vector<double> spread{0, 0, 0, 1e7, 1e7, 1e7};
  try {
    grid.build(spread, 1e-3);
    FAIL() << "an unkeyable box was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("too spread out"), std::string::npos) << e.what();
  }
}
