// SPH kernels: normalisation, compact support, positivity, gradient symmetry and correctness.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "spillway/sph/kernels.hpp"

using namespace spillway::sph;

namespace {

template <class Kernel>
class KernelTest : public ::testing::Test {};

using Kernels = ::testing::Types<CubicSpline, WendlandC2, Poly6, Spiky>;
TYPED_TEST_SUITE(KernelTest, Kernels);

/// Sum of W(|x - x0|) dx^3 over a cubic lattice of spacing h/steps (a midpoint rule in 3-D).
template <class Kernel>
double lattice_integral(const Kernel& kernel, int steps, const Eigen::Vector3d& shift) {
  const double h = kernel.support();
  const double dx = h / steps;
  double sum = 0.0;
  for (int i = -steps - 1; i <= steps + 1; ++i) {
    for (int j = -steps - 1; j <= steps + 1; ++j) {
      for (int k = -steps - 1; k <= steps + 1; ++k) {
        const Eigen::Vector3d x = (Eigen::Vector3d(i, j, k) + shift) * dx;
        sum += kernel.W(x.norm());
      }
    }
  }
  return sum * dx * dx * dx;
}

Eigen::Vector3d random_direction(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
  return v.normalized();
}

}  // namespace

TYPED_TEST(KernelTest, IntegratesToOne) {
  for (double h : {1.0, 0.025, 3.7}) {
    const TypeParam kernel(h);
    for (const Eigen::Vector3d& shift :
         {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.5, 0.5, 0.5), Eigen::Vector3d(0.31, 0.17, 0.73)}) {
      EXPECT_NEAR(lattice_integral(kernel, 40, shift), 1.0, 1e-3) << "h=" << h << " shift=" << shift.transpose();
    }
  }
}

TYPED_TEST(KernelTest, ZeroAtAndBeyondTheSupport) {
  const double h = 0.1;
  const TypeParam kernel(h);
  EXPECT_EQ(kernel.support(), h);
  for (double r : {h, std::nextafter(h, 1.0), 1.5 * h, 2.0 * h, 1e6 * h}) {
    EXPECT_EQ(kernel.W(r), 0.0) << r;
    EXPECT_EQ(kernel.grad_factor(r), 0.0) << r;
    EXPECT_EQ(kernel.gradW(Eigen::Vector3d(r, 0, 0)), Eigen::Vector3d::Zero()) << r;
  }
  // Just inside, the kernel is tiny but not negative.
  EXPECT_GE(kernel.W(std::nextafter(h, 0.0)), 0.0);
  EXPECT_LT(kernel.W(0.999 * h), 1e-6 * kernel.W0());
}

TYPED_TEST(KernelTest, NonNegativeAndDecreasing) {
  const double h = 0.7;
  const TypeParam kernel(h);
  EXPECT_EQ(kernel.W0(), kernel.W(0.0));
  EXPECT_GT(kernel.W0(), 0.0);
  double previous = kernel.W(0.0);
  for (int i = 1; i <= 12000; ++i) {
    const double r = 1.2 * h * i / 12000.0;
    const double w = kernel.W(r);
    EXPECT_GE(w, 0.0) << r;
    EXPECT_LE(w, previous * (1.0 + 1e-12)) << r;
    EXPECT_LE(kernel.grad_factor(r), 0.0) << r;
    previous = w;
  }
}

TYPED_TEST(KernelTest, GradientIsAntisymmetric) {
  const double h = 0.05;
  const TypeParam kernel(h);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> radius(0.0, 1.1 * h);
  for (int trial = 0; trial < 2000; ++trial) {
    const Eigen::Vector3d x_ij = radius(rng) * random_direction(rng);
    const Eigen::Vector3d g_ij = kernel.gradW(x_ij);
    const Eigen::Vector3d g_ji = kernel.gradW(-x_ij);
    EXPECT_EQ(g_ij, -g_ji) << x_ij.transpose();
    // Points from j towards i's opposite side: W falls as particles separate.
    EXPECT_LE(g_ij.dot(x_ij), 0.0);
  }
  EXPECT_EQ(kernel.gradW(Eigen::Vector3d::Zero()), Eigen::Vector3d::Zero());
}

TYPED_TEST(KernelTest, GradientMatchesFiniteDifferences) {
  const double h = 0.3;
  const TypeParam kernel(h);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> radius(0.02 * h, 0.98 * h);
  const double step = 1e-6 * h;
  // Gradients are of order W0/h; central differences are good to ~step^2 and rounding.
  const double tolerance = 1e-6 * kernel.W0() / h;
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d x = radius(rng) * random_direction(rng);
    const Eigen::Vector3d g = kernel.gradW(x);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d plus = x;
      Eigen::Vector3d minus = x;
      plus[k] += step;
      minus[k] -= step;
      const double fd = (kernel.W(plus.norm()) - kernel.W(minus.norm())) / (2.0 * step);
      EXPECT_NEAR(g[k], fd, tolerance) << "x=" << x.transpose() << " component " << k;
    }
  }
}

TYPED_TEST(KernelTest, RefusesABadSupport) {
  EXPECT_THROW(TypeParam(0.0), std::invalid_argument);
  EXPECT_THROW(TypeParam(-1.0), std::invalid_argument);
  EXPECT_THROW(TypeParam(std::nan("")), std::invalid_argument);
  EXPECT_THROW(TypeParam(std::numeric_limits<double>::infinity()), std::invalid_argument);
}

TEST(CubicSpline, MatchesTheSplishSplashForm) {
  const double h = 0.2;
  const CubicSpline kernel(h);
  const double k = 8.0 / (std::numbers::pi * h * h * h);
  EXPECT_DOUBLE_EQ(kernel.W0(), k);
  // Both branches meet at q = 1/2 with value k/4.
  EXPECT_DOUBLE_EQ(kernel.W(0.5 * h), 0.25 * k);
  EXPECT_NEAR(kernel.W(std::nextafter(0.5 * h, 1.0)), 0.25 * k, 1e-12 * k);
  EXPECT_NEAR(kernel.W(0.75 * h), 2.0 * k * 0.25 * 0.25 * 0.25, 1e-12 * k);
  // dW/dr at q = 1/2 from both sides: (6k/h) q (3q - 2) = -(6k/h)(1-q)^2 = -1.5 k/h.
  const double r = 0.5 * h;
  EXPECT_NEAR(kernel.grad_factor(r) * r, -1.5 * k / h, 1e-9 * k / h);
  EXPECT_NEAR(kernel.grad_factor(std::nextafter(r, 1.0)) * r, -1.5 * k / h, 1e-9 * k / h);
}

TEST(Poly6, SquaredDistanceFormAgrees) {
  const Poly6 kernel(0.4);
  for (double r : {0.0, 0.1, 0.25, 0.39, 0.4, 0.5}) EXPECT_DOUBLE_EQ(kernel.W_r2(r * r), kernel.W(r)) << r;
  EXPECT_DOUBLE_EQ(kernel.W0(), 315.0 / (64.0 * std::numbers::pi * std::pow(0.4, 3)));
}

/// The solver's density loop takes both values from W_and_grad_factor: they must be W's and
/// grad_factor's to the bit (the solver's results would change otherwise), at the branch points too.
TEST(CubicSpline, CombinedValuesAreTheSeparateOnesBitForBit) {
  const CubicSpline k(0.04);
  std::vector<double> radii = {0.0, 0.02, std::nextafter(0.02, 0.0), std::nextafter(0.02, 1.0), 0.04,
                               std::nextafter(0.04, 0.0), 0.05};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> r(0.0, 0.045);
  for (int i = 0; i < 10000; ++i) radii.push_back(r(rng));
  for (const double x : radii) {
    double w = -1.0, g = -1.0;
    k.W_and_grad_factor(x, w, g);
    EXPECT_EQ(w, k.W(x)) << "r = " << x;
    EXPECT_EQ(g, k.grad_factor(x)) << "r = " << x;
  }
  double w = 0.0, g = 0.0;
  k.W_and_grad_factor(std::numeric_limits<double>::quiet_NaN(), w, g);
  EXPECT_EQ(w, 0.0);
  EXPECT_TRUE(std::isnan(g));  // as grad_factor(NaN): a blown-up pair stays visible
}
