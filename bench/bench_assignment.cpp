// The exact linear-assignment solver (nodes/database/assignment.hpp) on squared-distance
// costs between two point clouds, the Similarity node's problem (paper Eq. 1):
// uniform random clouds in a unit cube at n = 566 (the paper's blend), 1000, 1500, 2000, 3000, 5000,
// and lattice-like clouds (a cubic lattice against the same lattice shifted by half a
// spacing along every axis, both jittered by 1e-3 spacing: every point has eight nearly
// equidistant partners, the degenerate case) at 566, 1000, 2000 and 5000.
//
// Each case runs twice: the default method (candidate lists for square matrices from 768 rows) and
// `Method::dense` (BM_AssignmentDense), the method before candidate lists.
//
// bench/run_assignment_bench.sh runs this and SciPy's linear_sum_assignment on the same
// matrix files, and prints the comparison. By hand:
//   bench_assignment --generate=DIR          writes DIR/<case>.bin (fixed seeds) and exits
//   bench_assignment --matrices=DIR [Google Benchmark flags]
//                                            times the solver on every DIR/<case>.bin and
//                                            writes its optimal cost to DIR/<case>.ours
// File format (tests/scipy_assignment.py reads the same): "SPWLAP1\0", uint64 rows,
// uint64 cols, rows*cols float64, all little-endian, row-major.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/database/assignment.hpp"

namespace {

using spillway::database::solve_assignment;
using spillway::database::squared_distance_costs;

struct Case {
  const char* name;
  bool lattice;
  std::size_t n;
};
constexpr Case kCases[] = {{"random_566", false, 566},     {"random_1000", false, 1000}, {"random_1500", false, 1500},
                           {"random_2000", false, 2000},   {"random_3000", false, 3000}, {"random_5000", false, 5000},
                           {"lattice_566", true, 566},     {"lattice_1000", true, 1000}, {"lattice_2000", true, 2000},
                           {"lattice_5000", true, 5000}};

/// Uniform in [0, 1) from 53 random bits: the same numbers on every platform.
double uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::vector<double> random_cloud(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<double> p(3 * n);
  for (double& x : p) x = uniform(rng);
  return p;
}

/// The first n points of a k^3 cubic lattice filling the unit cube (spacing 1/k), moved by
/// `shift` spacings and jittered by up to `jitter` spacings per axis.
std::vector<double> lattice_cloud(std::size_t n, double shift, double jitter, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::size_t k = 1;
  while (k * k * k < n) ++k;
  const double h = 1.0 / static_cast<double>(k);
  std::vector<double> p;
  p.reserve(3 * n);
  for (std::size_t z = 0; z < k && p.size() < 3 * n; ++z)
    for (std::size_t y = 0; y < k && p.size() < 3 * n; ++y)
      for (std::size_t x = 0; x < k && p.size() < 3 * n; ++x)
        for (std::size_t a : {x, y, z})
          p.push_back((static_cast<double>(a) + shift + jitter * (2 * uniform(rng) - 1)) * h);
  return p;
}

std::vector<double> case_matrix(const Case& c) {
  if (c.lattice) return squared_distance_costs(lattice_cloud(c.n, 0.0, 1e-3, 11), lattice_cloud(c.n, 0.5, 1e-3, 12));
  return squared_distance_costs(random_cloud(c.n, 1000 + c.n), random_cloud(c.n, 2000 + c.n));
}

void write_matrix(const std::filesystem::path& file, const std::vector<double>& m, std::uint64_t rows,
                  std::uint64_t cols) {
  std::ofstream out(file, std::ios::binary);
  out.write("SPWLAP1", 8);  // with its terminating NUL
  out.write(reinterpret_cast<const char*>(&rows), 8);
  out.write(reinterpret_cast<const char*>(&cols), 8);
  out.write(reinterpret_cast<const char*>(m.data()), static_cast<std::streamsize>(m.size() * sizeof(double)));
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

struct Matrix {
  std::uint64_t rows = 0, cols = 0;
  std::vector<double> data;
};

Matrix read_matrix(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  char magic[8];
  Matrix m;
  in.read(magic, 8);
  in.read(reinterpret_cast<char*>(&m.rows), 8);
  in.read(reinterpret_cast<char*>(&m.cols), 8);
  if (!in || std::memcmp(magic, "SPWLAP1", 8) != 0) throw std::runtime_error(file.string() + ": not a matrix file");
  m.data.resize(m.rows * m.cols);
  in.read(reinterpret_cast<char*>(m.data.data()), static_cast<std::streamsize>(m.data.size() * sizeof(double)));
  if (!in) throw std::runtime_error(file.string() + ": truncated");
  return m;
}

void BM_Assignment(benchmark::State& state, std::shared_ptr<Matrix> m, std::filesystem::path ours,
                   spillway::database::AssignmentOptions options) {
  double cost = 0.0;
  for (auto _ : state) {
    const auto a = solve_assignment(m->data, m->rows, m->cols, options);
    cost = a.cost;
    benchmark::DoNotOptimize(a.row_to_col.data());
  }
  state.counters["n"] = static_cast<double>(m->rows);
  std::FILE* f = std::fopen(ours.c_str(), "w");
  if (f) {
    std::fprintf(f, "%.17g\n", cost);
    std::fclose(f);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string generate, matrices;
  std::vector<char*> rest;
  for (int k = 0; k < argc; ++k) {
    const std::string a = argv[k];
    if (a.rfind("--generate=", 0) == 0)
      generate = a.substr(11);
    else if (a.rfind("--matrices=", 0) == 0)
      matrices = a.substr(11);
    else
      rest.push_back(argv[k]);
  }
  if (!generate.empty()) {
    std::filesystem::create_directories(generate);
    for (const Case& c : kCases) {
      write_matrix(std::filesystem::path(generate) / (std::string(c.name) + ".bin"), case_matrix(c), c.n, c.n);
      std::cout << "wrote " << c.name << "\n";
    }
    return 0;
  }
  for (const Case& c : kCases) {
    std::shared_ptr<Matrix> m;
    std::filesystem::path ours;
    if (!matrices.empty()) {
      const auto file = std::filesystem::path(matrices) / (std::string(c.name) + ".bin");
      if (!std::filesystem::exists(file)) continue;
      m = std::make_shared<Matrix>(read_matrix(file));
      ours = std::filesystem::path(matrices) / (std::string(c.name) + ".ours");
    } else {  // no files: the same matrices, generated in memory
      m = std::make_shared<Matrix>(Matrix{c.n, c.n, case_matrix(c)});
      ours = "/dev/null";
    }
    // The default method, and the dense one (every search over whole rows) as our own baseline.
    using Method = spillway::database::AssignmentOptions::Method;
    benchmark::RegisterBenchmark((std::string("BM_Assignment/") + c.name).c_str(), BM_Assignment, m, ours,
                                 spillway::database::AssignmentOptions{})
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
    benchmark::RegisterBenchmark((std::string("BM_AssignmentDense/") + c.name).c_str(), BM_Assignment, m,
                                 std::filesystem::path("/dev/null"),
                                 spillway::database::AssignmentOptions{Method::dense, 0})
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  if (benchmark::ReportUnrecognizedArguments(n, rest.data())) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
