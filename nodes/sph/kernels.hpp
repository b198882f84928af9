// SPH smoothing kernels in 3-D, header-only, in double precision.
//
// Every kernel here is written with its SUPPORT RADIUS h: W(r) = 0 for r >= h
// (some papers call the support 2h, with h the smoothing length: the constants
// below are converted to the support-radius form). Each kernel object holds
// its constants, precomputed for one h, and offers
//   W(r)            the kernel, r = |x_i - x_j|
//   W0()            W(0), for a particle's own contribution
//   grad_factor(r)  (dW/dr)/r, so that gradW(x_ij) = grad_factor(|x_ij|) * x_ij
//                   (one multiply per pair once r is known; 0 for r = 0 and r >= h)
//   gradW(x_ij)     the gradient with respect to x_i, x_ij = x_i - x_j
// gradW is odd (gradW(-x) = -gradW(x)) and every W integrates to 1 over R^3.
//
// Which one to use: CubicSpline for the solver (DFSPH, WCSPH, as in
// SPlisHSPlasH); WendlandC2 where pairing instability matters (large
// neighbour counts); Poly6 / Spiky for surface reconstruction and where a
// code follows Müller et al. 2003.
#pragma once

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include <Eigen/Core>

namespace spillway::sph {

namespace detail {
inline void check_support(double h) {
  if (!(h > 0.0) || !std::isfinite(h))
    throw std::invalid_argument("SPH kernel support radius must be positive and finite");
}
}  // namespace detail

/// Cubic B-spline (M4) kernel: Monaghan and Lattanzio 1985, Monaghan 1992
/// ("Smoothed particle hydrodynamics", Annu. Rev. Astron. Astrophys. 30),
/// in the support-radius form used by SPlisHSPlasH (Bender et al., CubicKernel):
///   q = r/h,  k = 8/(pi h^3)
///   W = k (6q^3 - 6q^2 + 1)   for 0 <= q <= 1/2
///   W = k 2(1 - q)^3          for 1/2 < q <= 1
///   W = 0                     for q > 1
/// dW/dr = (6k/h) q(3q - 2) on [0,1/2] and -(6k/h)(1 - q)^2 on (1/2,1].
class CubicSpline {
 public:
  explicit CubicSpline(double h)
      : h_((detail::check_support(h), h)),
        inv_h_(1.0 / h),
        k_(8.0 / (std::numbers::pi * h * h * h)),
        l_(48.0 / (std::numbers::pi * h * h * h)) {}

  double support() const { return h_; }
  double W0() const { return k_; }

  double W(double r) const {
    const double q = r * inv_h_;
    if (q <= 0.5) return k_ * (6.0 * q * q * (q - 1.0) + 1.0);
    if (q < 1.0) {
      const double f = 1.0 - q;
      return 2.0 * k_ * f * f * f;
    }
    return 0.0;
  }

  double grad_factor(double r) const {
    const double q = r * inv_h_;
    if (r <= 0.0 || q >= 1.0) return 0.0;
    // dW/dr = (l/h) q (3q - 2) or -(l/h)(1-q)^2; divided by r = q h.
    const double s = l_ * inv_h_ * inv_h_;
    if (q <= 0.5) return s * (3.0 * q - 2.0);
    const double f = 1.0 - q;
    return -s * f * f / q;
  }

  Eigen::Vector3d gradW(const Eigen::Vector3d& x_ij) const { return grad_factor(x_ij.norm()) * x_ij; }

  /// W(r) and grad_factor(r) at once, bit for bit the same values. Both pieces are computed and one
  /// is selected, without a branch: the solver's density loop evaluates both for every pair, and
  /// whether a pair is nearer than half the support is as good as random.
  void W_and_grad_factor(double r, double& w, double& g) const {
    const double q = r * inv_h_;
    const double s = l_ * inv_h_ * inv_h_;
    const double f = 1.0 - q;
    const double w_inner = k_ * (6.0 * q * q * (q - 1.0) + 1.0);
    const double g_inner = s * (3.0 * q - 2.0);
    const double w_outer = 2.0 * k_ * f * f * f;
    const double g_outer = -s * f * f / q;
    const bool inner = q <= 0.5;
    const bool inside = q < 1.0;
    w = inner ? w_inner : (inside ? w_outer : 0.0);
    // grad_factor: 0 at r <= 0 and q >= 1; a NaN r falls through to the outer piece (NaN), as there.
    g = inner ? (r <= 0.0 ? 0.0 : g_inner) : (q >= 1.0 ? 0.0 : g_outer);
  }

  /// The constants W_and_grad_factor computes with (q = r inv_h; k and s = l/h^2 as there), for a
  /// vectorised copy of it that must give its bits (pair_loops.cpp).
  struct Terms {
    double inv_h, k, s;
  };
  Terms terms() const { return {inv_h_, k_, l_ * inv_h_ * inv_h_}; }

 private:
  double h_, inv_h_, k_, l_;
};

/// Wendland C2 kernel in 3-D: Wendland 1995 ("Piecewise polynomial, positive
/// definite and compactly supported radial functions of minimal degree",
/// Adv. Comput. Math. 4), normalised as in Dehnen and Aly 2012 (MNRAS 425):
///   q = r/h,  W = 21/(2 pi h^3) (1 - q)^4 (1 + 4q)  for q <= 1, else 0
///   dW/dr = -(21/(2 pi h^3)) (20 q/h) (1 - q)^3
class WendlandC2 {
 public:
  explicit WendlandC2(double h)
      : h_((detail::check_support(h), h)), inv_h_(1.0 / h), k_(21.0 / (2.0 * std::numbers::pi * h * h * h)) {}

  double support() const { return h_; }
  double W0() const { return k_; }

  double W(double r) const {
    const double q = r * inv_h_;
    if (q >= 1.0) return 0.0;
    const double f = 1.0 - q;
    const double f2 = f * f;
    return k_ * f2 * f2 * (1.0 + 4.0 * q);
  }

  double grad_factor(double r) const {
    const double q = r * inv_h_;
    if (r <= 0.0 || q >= 1.0) return 0.0;
    // (dW/dr)/r = -k 20 q (1-q)^3 / (h r) = -20 k (1-q)^3 / h^2: finite at r -> 0.
    const double f = 1.0 - q;
    return -20.0 * k_ * f * f * f * inv_h_ * inv_h_;
  }

  Eigen::Vector3d gradW(const Eigen::Vector3d& x_ij) const { return grad_factor(x_ij.norm()) * x_ij; }

 private:
  double h_, inv_h_, k_;
};

/// Poly6 kernel: Müller, Charypar and Gross 2003 ("Particle-based fluid
/// simulation for interactive applications", SCA), eq. 20, support h:
///   W = 315/(64 pi h^9) (h^2 - r^2)^3  for r <= h, else 0
///   gradW = -945/(32 pi h^9) (h^2 - r^2)^2 x_ij
/// Smooth in r^2, so W_r2 takes r^2 and needs no square root: the density and
/// colour-field kernel of surface reconstruction.
class Poly6 {
 public:
  explicit Poly6(double h)
      : h_((detail::check_support(h), h)),
        h2_(h * h),
        k_(315.0 / (64.0 * std::numbers::pi * std::pow(h, 9))),
        g_(-945.0 / (32.0 * std::numbers::pi * std::pow(h, 9))) {}

  double support() const { return h_; }
  double W0() const { return k_ * h2_ * h2_ * h2_; }

  /// W from r^2.
  double W_r2(double r2) const {
    if (r2 >= h2_) return 0.0;
    const double d = h2_ - r2;
    return k_ * d * d * d;
  }
  double W(double r) const { return W_r2(r * r); }

  double grad_factor(double r) const {
    const double r2 = r * r;
    if (r2 >= h2_) return 0.0;
    const double d = h2_ - r2;
    return g_ * d * d;
  }

  Eigen::Vector3d gradW(const Eigen::Vector3d& x_ij) const { return grad_factor(x_ij.norm()) * x_ij; }

 private:
  double h_, h2_, k_, g_;
};

/// Spiky kernel: Müller, Charypar and Gross 2003, eq. 21, support h, whose
/// gradient does not vanish at r -> 0 (pressure forces keep particles apart):
///   W = 15/(pi h^6) (h - r)^3  for r <= h, else 0
///   gradW = -45/(pi h^6) (h - r)^2 x_ij / r   (0 at r = 0, where it is undefined)
class Spiky {
 public:
  explicit Spiky(double h)
      : h_((detail::check_support(h), h)),
        k_(15.0 / (std::numbers::pi * std::pow(h, 6))),
        g_(-45.0 / (std::numbers::pi * std::pow(h, 6))) {}

  double support() const { return h_; }
  double W0() const { return k_ * h_ * h_ * h_; }

  double W(double r) const {
    if (r >= h_) return 0.0;
    const double d = h_ - r;
    return k_ * d * d * d;
  }

  double grad_factor(double r) const {
    if (r <= 0.0 || r >= h_) return 0.0;
    const double d = h_ - r;
    return g_ * d * d / r;
  }

  Eigen::Vector3d gradW(const Eigen::Vector3d& x_ij) const { return grad_factor(x_ij.norm()) * x_ij; }

 private:
  double h_, k_, g_;
};

}  // namespace spillway::sph
