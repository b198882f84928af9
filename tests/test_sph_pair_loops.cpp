// The solver's per-pair loops: the AVX2 forms give the scalar forms' bits, on lists of every length
// (the groups of four and the 1-3 pairs of a tail), coincident pairs, pairs at half the support and
// at the support, weighted and unweighted.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "spillway/sph/kernels.hpp"
#include "spillway/sph/pair_loops.hpp"

namespace pl = spillway::sph::pair_loops;
using pl::Index;
using spillway::sph::CubicSpline;

namespace {

constexpr double kH = 0.04;  // the river's support (r = 0.01 m)

/// Particles around the origin's neighbourhood, lists of lengths 0..40 (every tail length), and a
/// few exact distances: 0, h/2 and h along x from the list's particle.
struct Scene {
  std::vector<double> x, v, rho, psi, kr;
  std::vector<Index> offsets{0}, idx;
  std::size_t n = 0;
};

Scene make_scene(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.6 * kH, 0.6 * kH), speed(-1.5, 1.5), dens(950.0, 1050.0);
  Scene s;
  s.n = 400;
  for (std::size_t i = 0; i < s.n; ++i) {
    for (int a = 0; a < 3; ++a) {
      s.x.push_back(1.0 + u(rng));  // off the origin, as a river's coordinates are
      s.v.push_back(speed(rng));
    }
    s.rho.push_back(dens(rng));
    s.psi.push_back(0.05 + 0.01 * speed(rng));
    s.kr.push_back(speed(rng) * 1e-3);
  }
  // Exact distances from particle 0: a copy of it, and neighbours h/2 and h away along x.
  for (const double d : {0.0, 0.5 * kH, kH}) {
    s.x.insert(s.x.end(), {s.x[0] - d, s.x[1], s.x[2]});
    s.v.insert(s.v.end(), {0.1, -0.2, 0.3});
    s.rho.push_back(1000.0);
    s.psi.push_back(0.05);
    s.kr.push_back(2e-4);
    ++s.n;
  }
  std::uniform_int_distribution<Index> pick(0, static_cast<Index>(s.n - 1));
  for (std::size_t i = 0; i < 82; ++i) {
    const std::size_t length = i % 41;
    for (std::size_t k = 0; k < length; ++k) s.idx.push_back(pick(rng));
    if (i % 41 >= 3) {  // the exact distances in lists of particle 0 with room for them
      for (Index e = 0; e < 3; ++e) s.idx[s.idx.size() - 1 - e] = static_cast<Index>(s.n - 1 - e);
    }
    s.offsets.push_back(static_cast<Index>(s.idx.size()));
  }
  return s;
}

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

}  // namespace

TEST(SphPairLoops, Avx2GivesTheScalarBits) {
  // Without AVX2 (or built with SPILLWAY_SPH_NO_SIMD) Form::avx2 runs the scalar form too: the test then
  // holds trivially, and says so in its output.
  RecordProperty("avx2_compared", pl::avx2_available() ? "yes" : "no: the scalar form ran in both");
  const CubicSpline kernel(kH);
  const Scene s = make_scene(11);
  const double mass = 0.0081;
  std::size_t tails_seen[4] = {0, 0, 0, 0};
  for (std::size_t list = 0; list + 1 < s.offsets.size(); ++list) {
    const std::size_t begin = s.offsets[list], end = s.offsets[list + 1];
    ++tails_seen[(end - begin) % 4];
    const std::size_t i = list % 2 == 0 ? 0 : list % s.n;  // particle 0 has the exact distances
    const double* xi = &s.x[3 * i];
    const double* vi = &s.v[3 * i];
    for (const bool weighted : {false, true}) {
      std::vector<float> g_scalar(3 * s.idx.size() + pl::kGradPadding, 0.0f), g_avx2 = g_scalar;
      pl::DensitySums a, b;
      a.rho = b.rho = 12.5;
      const double* weights = weighted ? s.psi.data() : nullptr;
      pl::density_list(kernel, xi, s.x.data(), s.idx.data(), begin, end, mass, weights, g_scalar.data(), true, a,
                       pl::Form::scalar);
      pl::density_list(kernel, xi, s.x.data(), s.idx.data(), begin, end, mass, weights, g_avx2.data(), true, b,
                       pl::Form::avx2);
      EXPECT_TRUE(same_bits(a.rho, b.rho)) << "list " << list << ": rho " << a.rho << " vs " << b.rho;
      EXPECT_TRUE(same_bits(a.grad_sq, b.grad_sq)) << "list " << list;
      for (int c = 0; c < 3; ++c) EXPECT_TRUE(same_bits(a.grad[c], b.grad[c])) << "list " << list << " axis " << c;
      for (std::size_t k = 3 * begin; k < 3 * end; ++k) {
        ASSERT_EQ(std::bit_cast<std::uint32_t>(g_scalar[k]), std::bit_cast<std::uint32_t>(g_avx2[k]))
            << "list " << list << ", gradient entry " << k;
      }
      // The other loops read those gradients.
      double va[3] = {1.0, -2.0, 0.5}, vb[3] = {1.0, -2.0, 0.5};
      pl::viscosity_list(xi, vi, s.x.data(), s.v.data(), s.rho.data(), s.idx.data(), begin, end, g_scalar.data(),
                         1e-6, 3e-3, 1.6e-5, va, pl::Form::scalar);
      pl::viscosity_list(xi, vi, s.x.data(), s.v.data(), s.rho.data(), s.idx.data(), begin, end, g_scalar.data(),
                         1e-6, 3e-3, 1.6e-5, vb, pl::Form::avx2);
      for (int c = 0; c < 3; ++c) EXPECT_TRUE(same_bits(va[c], vb[c])) << "viscosity, list " << list;
      double wa[3] = {0.0, 0.0, 0.0}, wb[3] = {0.0, 0.0, 0.0};
      pl::wall_viscosity_list(xi, vi, s.rho[i], s.x.data(), s.idx.data(), begin, end, g_scalar.data(), 1e-6, 1.6e-5,
                              wa, pl::Form::scalar);
      pl::wall_viscosity_list(xi, vi, s.rho[i], s.x.data(), s.idx.data(), begin, end, g_scalar.data(), 1e-6, 1.6e-5,
                              wb, pl::Form::avx2);
      for (int c = 0; c < 3; ++c) EXPECT_TRUE(same_bits(wa[c], wb[c])) << "wall viscosity, list " << list;
    }
  }
  for (int t = 0; t < 4; ++t) EXPECT_GT(tails_seen[t], 0u) << "no list with " << t << " pairs past its groups of four";
}

TEST(SphPairLoops, TheExactDistancesTakeTheirPieces) {
  // Support 1/16 m, so that h/2 and h are exact offsets: r = 0 gives W(0) and no gradient, r = h/2
  // the inner piece, r = h nothing, r = 0.8 h the outer piece, in either form.
  const double h = 0.0625;
  const CubicSpline kernel(h);
  const double xi[3] = {1.0, 1.0, 1.0};
  const std::vector<double> others{1.0, 1.0, 1.0, 1.0 - 0.5 * h, 1.0, 1.0, 1.0 - h, 1.0, 1.0, 1.0 + 0.8 * h, 1.0, 1.0};
  const std::vector<Index> idx{0, 1, 2, 3};
  double w0, g0, w_half, g_half, w_edge, g_edge, w_out, g_out;
  kernel.W_and_grad_factor(0.0, w0, g0);
  kernel.W_and_grad_factor(0.5 * h, w_half, g_half);
  kernel.W_and_grad_factor(h, w_edge, g_edge);
  const double dx_out = 1.0 - (1.0 + 0.8 * h);
  kernel.W_and_grad_factor(std::sqrt(dx_out * dx_out), w_out, g_out);
  EXPECT_EQ(w0, kernel.W0());
  EXPECT_EQ(g0, 0.0);
  EXPECT_EQ(w_edge, 0.0);
  EXPECT_EQ(g_edge, 0.0);
  EXPECT_GT(w_out, 0.0);
  for (const pl::Form form : {pl::Form::scalar, pl::Form::avx2}) {
    std::vector<float> grad(12 + pl::kGradPadding, -1.0f);
    pl::DensitySums sums;
    pl::density_list(kernel, xi, others.data(), idx.data(), 0, 4, 1.0, nullptr, grad.data(), true, sums, form);
    EXPECT_EQ(sums.rho, ((w0 + w_half) + w_edge) + w_out);
    EXPECT_EQ(grad[0], 0.0f);  // coincident: no direction
    EXPECT_EQ(grad[3], static_cast<float>(g_half * (0.5 * h)));
    EXPECT_EQ(grad[6], 0.0f);  // at the support
    EXPECT_EQ(grad[9], static_cast<float>(g_out * dx_out));
    EXPECT_EQ(grad[12], -1.0f);  // nothing written past the list
  }
}
