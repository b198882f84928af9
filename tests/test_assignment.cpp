// The exact linear-assignment solver against brute force over permutations and injections
// (n <= 8), and against SciPy's linear_sum_assignment (tests/scipy_assignment.py, Debian's
// python3-scipy) on random and lattice-like point clouds up to n = 2000; error cases;
// squared-distance costs far from the origin.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/database/assignment.hpp"
#include "test_util.hpp"

using spillway::database::Assignment;
using spillway::database::AssignmentOptions;
using spillway::database::solve_assignment;
using spillway::database::squared_distance_costs;

namespace {

double uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

/// Checks that `a` is an injection rows -> cols and that its cost is the sum of its entries in row order.
void expect_valid(const Assignment& a, const std::vector<double>& cost, std::size_t rows, std::size_t cols) {
  ASSERT_EQ(a.row_to_col.size(), rows);
  std::vector<char> used(cols, 0);
  double sum = 0.0;
  for (std::size_t i = 0; i < rows; ++i) {
    const std::int64_t j = a.row_to_col[i];
    ASSERT_GE(j, 0) << "row " << i;
    ASSERT_LT(j, static_cast<std::int64_t>(cols)) << "row " << i;
    ASSERT_FALSE(used[static_cast<std::size_t>(j)]) << "column " << j << " used twice";
    used[static_cast<std::size_t>(j)] = 1;
    sum += cost[i * cols + static_cast<std::size_t>(j)];
  }
  EXPECT_EQ(a.cost, sum);
}

/// The least cost over every injection rows -> cols (all permutations when square).
double brute_force(const std::vector<double>& cost, std::size_t rows, std::size_t cols) {
  double best = std::numeric_limits<double>::infinity();
  std::vector<char> used(cols, 0);
  std::function<void(std::size_t, double)> rec = [&](std::size_t i, double sum) {
    if (i == rows) {
      best = std::min(best, sum);
      return;
    }
    for (std::size_t j = 0; j < cols; ++j) {
      if (used[j]) continue;
      used[j] = 1;
      rec(i + 1, sum + cost[i * cols + j]);
      used[j] = 0;
    }
  };
  rec(0, 0.0);
  return best;
}

using Method = AssignmentOptions::Method;

/// Every method: the default, dense, and candidates with lists of 1 and 2 columns to start with (so
/// that the repair rounds run: a row's optimum is rarely its cheapest column on these matrices).
const std::vector<AssignmentOptions> kAllMethods = {
    {}, {Method::dense, 0}, {Method::candidates, 1}, {Method::candidates, 2}, {Method::candidates, 0}};

std::string method_name(const AssignmentOptions& o) {
  const char* m = o.method == Method::automatic ? "automatic" : o.method == Method::dense ? "dense" : "candidates";
  return std::string(m) + " k=" + std::to_string(o.first_candidates);
}

void expect_optimal(const std::vector<double>& cost, std::size_t rows, std::size_t cols, const std::string& what) {
  SCOPED_TRACE(what + " " + std::to_string(rows) + "x" + std::to_string(cols));
  const double best = brute_force(cost, rows, cols);
  for (const AssignmentOptions& o : kAllMethods) {
    SCOPED_TRACE(method_name(o));
    const Assignment a = solve_assignment(cost, rows, cols, o);
    expect_valid(a, cost, rows, cols);
    EXPECT_NEAR(a.cost, best, 1e-12 * std::max(1.0, std::abs(best)));
  }
}

std::vector<double> random_costs(std::size_t count, std::mt19937_64& rng, double lo, double hi) {
  std::vector<double> c(count);
  for (double& x : c) x = lo + (hi - lo) * uniform(rng);
  return c;
}

std::vector<double> integer_costs(std::size_t count, std::mt19937_64& rng, int range) {
  std::vector<double> c(count);
  for (double& x : c) x = static_cast<double>(rng() % static_cast<std::uint64_t>(range));
  return c;
}

std::vector<double> random_cloud(std::size_t n, std::mt19937_64& rng) {
  std::vector<double> p(3 * n);
  for (double& x : p) x = uniform(rng);
  return p;
}

/// The first n points of a k^3 lattice in the unit cube, moved by `shift` spacings, jittered by
/// up to `jitter` spacings per axis.
std::vector<double> lattice_cloud(std::size_t n, double shift, double jitter, std::mt19937_64& rng) {
  std::size_t k = 1;
  while (k * k * k < n) ++k;
  const double h = 1.0 / static_cast<double>(k);
  std::vector<double> p;
  for (std::size_t z = 0; z < k && p.size() < 3 * n; ++z)
    for (std::size_t y = 0; y < k && p.size() < 3 * n; ++y)
      for (std::size_t x = 0; x < k && p.size() < 3 * n; ++x)
        for (std::size_t a : {x, y, z})
          p.push_back((static_cast<double>(a) + shift + jitter * (2 * uniform(rng) - 1)) * h);
  return p;
}

// ---------------------------------------------------------------------------
// SciPy, through tests/scipy_assignment.py on real files.

constexpr const char* kPython = "/usr/bin/python3";

/// Empty when /usr/bin/python3 with SciPy is there, else what is missing and how to get it.
std::string scipy_problem() {
  static const std::string problem = [] {
    if (!std::filesystem::exists(kPython))
      return std::string(kPython) + " is missing: run tools/setup.sh (it installs python3-scipy)";
    const std::string cmd = std::string(kPython) + " -c 'import scipy.optimize' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) != 0)
      return std::string("SciPy is missing for ") + kPython + ": run tools/setup.sh (it installs python3-scipy)";
    return std::string();
  }();
  return problem;
}

struct Reference {
  double cost = 0.0;
  std::vector<std::int64_t> row_to_col;
};

void write_matrix(const std::filesystem::path& file, const std::vector<double>& m, std::uint64_t rows,
                  std::uint64_t cols) {
  std::ofstream out(file, std::ios::binary);
  out.write("SPWLAP1", 8);
  out.write(reinterpret_cast<const char*>(&rows), 8);
  out.write(reinterpret_cast<const char*>(&cols), 8);
  out.write(reinterpret_cast<const char*>(m.data()), static_cast<std::streamsize>(m.size() * sizeof(double)));
  ASSERT_TRUE(out.good()) << "cannot write " << file;
}

void scipy_solve(const std::vector<double>& m, std::size_t rows, std::size_t cols, const std::string& name,
                 Reference& ref) {
  const std::string problem = scipy_problem();
  ASSERT_TRUE(problem.empty()) << problem;
  spillway::testing::TempDir dir;
  const auto in = dir / (name + ".bin"), out = dir / (name + ".res");
  write_matrix(in, m, rows, cols);
  const auto script = spillway::testing::source_dir() / "tests" / "scipy_assignment.py";
  const std::string cmd = std::string(kPython) + " '" + script.string() + "' '" + in.string() + "' '" + out.string() + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream res(out, std::ios::binary);
  char magic[8];
  std::uint64_t n = 0;
  double seconds = 0.0;
  res.read(magic, 8);
  res.read(reinterpret_cast<char*>(&n), 8);
  res.read(reinterpret_cast<char*>(&ref.cost), 8);
  res.read(reinterpret_cast<char*>(&seconds), 8);
  ASSERT_TRUE(res.good() && std::memcmp(magic, "SPWLAR1", 8) == 0 && n == rows) << "bad result file " << out;
  ref.row_to_col.resize(rows);
  res.read(reinterpret_cast<char*>(ref.row_to_col.data()), static_cast<std::streamsize>(8 * rows));
  ASSERT_TRUE(res.good()) << "truncated result file " << out;
}

void expect_same_as_scipy(const std::vector<double>& m, std::size_t rows, std::size_t cols, const std::string& name) {
  SCOPED_TRACE(name);
  Reference ref;
  ASSERT_NO_FATAL_FAILURE(scipy_solve(m, rows, cols, name, ref));
  const Assignment a = solve_assignment(m, rows, cols);
  ASSERT_NO_FATAL_FAILURE(expect_valid(a, m, rows, cols));
  EXPECT_NEAR(a.cost, ref.cost, 1e-9 * std::abs(ref.cost)) << "ours " << a.cost << ", SciPy " << ref.cost;
  // SciPy's own assignment, summed as ours is, costs the same.
  double theirs = 0.0;
  for (std::size_t i = 0; i < rows; ++i) theirs += m[i * cols + static_cast<std::size_t>(ref.row_to_col[i])];
  EXPECT_NEAR(a.cost, theirs, 1e-9 * std::abs(theirs));
}

}  // namespace

// ---------------------------------------------------------------------------

TEST(Assignment, BruteForceRandomCosts) {
  std::mt19937_64 rng(1);
  for (std::size_t n = 1; n <= 8; ++n)
    for (int trial = 0; trial < (n <= 6 ? 30 : 8); ++trial) {
      expect_optimal(random_costs(n * n, rng, 0.0, 1.0), n, n, "uniform [0, 1)");
      expect_optimal(random_costs(n * n, rng, -5.0, 5.0), n, n, "uniform [-5, 5)");
    }
}

TEST(Assignment, BruteForceIntegerCostsWithTies) {
  std::mt19937_64 rng(2);
  for (std::size_t n = 1; n <= 8; ++n)
    for (int trial = 0; trial < (n <= 6 ? 30 : 8); ++trial) {
      expect_optimal(integer_costs(n * n, rng, 3), n, n, "integers 0..2");
      expect_optimal(integer_costs(n * n, rng, 2 * static_cast<int>(n)), n, n, "integers 0..2n-1");
    }
  for (std::size_t n = 1; n <= 8; ++n) expect_optimal(std::vector<double>(n * n, 4.0), n, n, "all equal");
}

TEST(Assignment, BruteForceRectangular) {
  std::mt19937_64 rng(3);
  for (std::size_t cols = 2; cols <= 8; ++cols)
    for (std::size_t rows = 1; rows < cols; ++rows)
      for (int trial = 0; trial < 6; ++trial) {
        expect_optimal(random_costs(rows * cols, rng, 0.0, 1.0), rows, cols, "rectangular uniform");
        expect_optimal(integer_costs(rows * cols, rng, 3), rows, cols, "rectangular integers 0..2");
        expect_optimal(std::vector<double>(rows * cols, 1.0), rows, cols, "rectangular all equal");
      }
}

TEST(Assignment, BruteForcePointClouds) {
  std::mt19937_64 rng(4);
  for (std::size_t n = 1; n <= 8; ++n)
    for (int trial = 0; trial < 10; ++trial) {
      const auto a = random_cloud(n, rng), b = random_cloud(n, rng);
      expect_optimal(squared_distance_costs(a, b), n, n, "squared distances");
      // Duplicate points: both clouds drawn from two locations.
      std::vector<double> da, db;
      for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k) {
          da.push_back(static_cast<double>(rng() % 2));
          db.push_back(static_cast<double>(rng() % 2));
        }
      expect_optimal(squared_distance_costs(da, db), n, n, "duplicate points");
    }
}

TEST(Assignment, SmallAndDegenerate) {
  EXPECT_TRUE(solve_assignment({}, 0, 0).row_to_col.empty());
  EXPECT_EQ(solve_assignment({}, 0, 0).cost, 0.0);
  EXPECT_TRUE(solve_assignment({}, 0, 5).row_to_col.empty());
  const std::vector<double> one = {2.5};
  const auto a1 = solve_assignment(one, 1, 1);
  ASSERT_EQ(a1.row_to_col.size(), 1u);
  EXPECT_EQ(a1.row_to_col[0], 0);
  EXPECT_EQ(a1.cost, 2.5);
  const std::vector<double> row = {3, 1, 2, 1, 5};
  const auto a2 = solve_assignment(row, 1, 5);
  EXPECT_EQ(a2.row_to_col[0], 1);  // the first of the equal minima
  EXPECT_EQ(a2.cost, 1.0);
  // All-equal costs at a size where a quadratic number of steps per row would show.
  const std::size_t n = 1500;
  const std::vector<double> flat(n * n, 0.25);
  const auto a3 = solve_assignment(flat, n, n);
  expect_valid(a3, flat, n, n);
  EXPECT_EQ(a3.cost, 0.25 * static_cast<double>(n));
  // Deterministic: the same matrix gives the same assignment.
  std::mt19937_64 rng(5);
  const auto c = integer_costs(300 * 300, rng, 4);
  EXPECT_EQ(solve_assignment(c, 300, 300).row_to_col, solve_assignment(c, 300, 300).row_to_col);
}

// The candidate method against the dense one where brute force cannot go: costs with no geometry
// (a row's optimum far down its list), integer ties, clouds and lattices, small first lists so that
// several repair rounds run, and sizes on both sides of the automatic switch.
TEST(Assignment, CandidateMethodMatchesDense) {
  std::mt19937_64 rng(11);
  const auto check = [](const std::vector<double>& c, std::size_t n, const std::string& what) {
    SCOPED_TRACE(what + " n=" + std::to_string(n));
    const Assignment dense = solve_assignment(c, n, n, {Method::dense, 0});
    expect_valid(dense, c, n, n);
    for (const AssignmentOptions& o : kAllMethods) {
      SCOPED_TRACE(method_name(o));
      const Assignment a = solve_assignment(c, n, n, o);
      expect_valid(a, c, n, n);
      EXPECT_NEAR(a.cost, dense.cost, 1e-12 * std::max(1.0, std::abs(dense.cost)));
      EXPECT_EQ(solve_assignment(c, n, n, o).row_to_col, a.row_to_col);  // deterministic
    }
  };
  for (std::size_t n : {20, 300, 767, 768}) {
    check(random_costs(n * n, rng, 0.0, 1.0), n, "uniform");
    check(integer_costs(n * n, rng, 4), n, "integers 0..3");
    const auto a = random_cloud(n, rng), b = random_cloud(n, rng);
    check(squared_distance_costs(a, b), n, "clouds");
    const auto la = lattice_cloud(n, 0.0, 0.0, rng), lb = lattice_cloud(n, 0.5, 0.0, rng);
    check(squared_distance_costs(la, lb), n, "lattice ties");
  }
  const std::size_t n = 400;
  check(std::vector<double>(n * n, 0.5), n, "all equal");
  std::vector<double> ramp(n * n);  // c_ij = i * j: the optimum pairs the largest row with the smallest column
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) ramp[i * n + j] = static_cast<double>(i * j);
  check(ramp, n, "anti-sorted ramp");
}

TEST(Assignment, Errors) {
  const std::vector<double> six(6, 1.0);
  EXPECT_THROW(solve_assignment(six, 3, 2), std::invalid_argument);  // rows > cols
  EXPECT_THROW(solve_assignment(six, 2, 2), std::invalid_argument);  // size mismatch
  EXPECT_THROW(solve_assignment(six, 2, 4), std::invalid_argument);
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()}) {
    std::vector<double> c(4 * 5, 1.0);
    c[2 * 5 + 3] = bad;
    try {
      solve_assignment(c, 4, 5);
      ADD_FAILURE() << "no exception for a non-finite cost";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("row 2"), std::string::npos) << what;
      EXPECT_NE(what.find("col 3"), std::string::npos) << what;
    }
  }
  try {
    solve_assignment(six, 3, 2);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("transpose"), std::string::npos) << e.what();
  }
  const std::vector<double> seven(7, 0.0);
  EXPECT_THROW(squared_distance_costs(seven, six), std::invalid_argument);
}

TEST(Assignment, FarFromOrigin) {
  const std::array<double, 3> far = {1e5, 1e5, 1e5};
  std::mt19937_64 rng(6);
  const std::size_t n = 200;
  // Coordinates on a 2^-20 m grid: shifting by 1e5 m is exact, so the costs must be identical.
  std::vector<double> a(3 * n), b(3 * n);
  for (double& x : a) x = static_cast<double>(rng() % (1u << 20)) * 0x1.0p-20;
  for (double& x : b) x = static_cast<double>(rng() % (1u << 20)) * 0x1.0p-20;
  auto shifted = [&](const std::vector<double>& p) {
    std::vector<double> q(p);
    for (std::size_t k = 0; k < q.size(); ++k) q[k] += far[k % 3];
    return q;
  };
  EXPECT_EQ(squared_distance_costs(shifted(a), shifted(b), far), squared_distance_costs(a, b));
  // Arbitrary coordinates: the shift itself rounds (ulp(1e5) = 1.5e-11 m), which bounds the agreement:
  // every cost within 1e-9 relative (or 1e-11 m^2 for the closest pairs), and the optimum within 1e-9.
  const auto pa = random_cloud(n, rng), pb = random_cloud(n, rng);
  const auto near = squared_distance_costs(pa, pb);
  const auto far_costs = squared_distance_costs(shifted(pa), shifted(pb), far);
  ASSERT_EQ(near.size(), far_costs.size());
  for (std::size_t k = 0; k < near.size(); ++k)
    ASSERT_NEAR(far_costs[k], near[k], std::max(1e-9 * near[k], 1e-11)) << "entry " << k;
  const double c_near = solve_assignment(near, n, n).cost, c_far = solve_assignment(far_costs, n, n).cost;
  EXPECT_NEAR(c_far, c_near, 1e-9 * c_near);
}

TEST(Assignment, SciPyRandomClouds) {
  std::mt19937_64 rng(7);
  for (std::size_t n : {10, 100, 500, 2000}) {
    const auto a = random_cloud(n, rng), b = random_cloud(n, rng);
    expect_same_as_scipy(squared_distance_costs(a, b), n, n, "random_" + std::to_string(n));
  }
}

TEST(Assignment, SciPyLatticeClouds) {
  std::mt19937_64 rng(8);
  for (std::size_t n : {10, 100, 500, 2000}) {
    // A jittered lattice against the same lattice shifted by half a spacing: near-ties everywhere.
    const auto a = lattice_cloud(n, 0.0, 1e-3, rng), b = lattice_cloud(n, 0.5, 1e-3, rng);
    expect_same_as_scipy(squared_distance_costs(a, b), n, n, "lattice_" + std::to_string(n));
    // Without jitter against the unshifted lattice with jitter: exact ties on one side.
    const auto c = lattice_cloud(n, 0.0, 0.0, rng), d = lattice_cloud(n, 0.0, 0.2, rng);
    expect_same_as_scipy(squared_distance_costs(c, d), n, n, "lattice_exact_" + std::to_string(n));
  }
  // Exact ties: an unjittered lattice against its half-spacing shift.
  const auto e = lattice_cloud(500, 0.0, 0.0, rng), f = lattice_cloud(500, 0.5, 0.0, rng);
  expect_same_as_scipy(squared_distance_costs(e, f), 500, 500, "lattice_ties_500");
}

TEST(Assignment, SciPyRectangularAndDuplicates) {
  std::mt19937_64 rng(9);
  const auto a = random_cloud(300, rng), b = random_cloud(500, rng);
  expect_same_as_scipy(squared_distance_costs(a, b), 300, 500, "rectangular_300x500");
  const auto ra = random_costs(300 * 500, rng, 0.0, 1.0);
  expect_same_as_scipy(ra, 300, 500, "rectangular_uniform_300x500");
  // Duplicate points: 500 points on each side drawn from 20 locations.
  const auto sites = random_cloud(20, rng);
  std::vector<double> da, db;
  for (int i = 0; i < 500; ++i) {
    const std::size_t s = rng() % 20, t = rng() % 20;
    da.insert(da.end(), sites.begin() + static_cast<std::ptrdiff_t>(3 * s), sites.begin() + static_cast<std::ptrdiff_t>(3 * s + 3));
    db.insert(db.end(), sites.begin() + static_cast<std::ptrdiff_t>(3 * t), sites.begin() + static_cast<std::ptrdiff_t>(3 * t + 3));
  }
  expect_same_as_scipy(squared_distance_costs(da, db), 500, 500, "duplicates_500");
}
