// The solver's two arithmetic-bound loops over a particle's neighbour list — the density pass (a
// square root and a division a pair) and the viscosity (a division a pair) — in a scalar form and an
// AVX2 form, chosen at run time. The AVX2 form computes four pairs' terms at once, each lane with the
// scalar form's operations in the scalar form's order (no FMA: the build's baseline has none), then
// adds them to the sums one pair after the other, as the scalar form does: the same bits. A list's last
// 1-3 pairs are a group of four whose missing lanes repeat the last pair and are never used. What
// bounded the scalar form is the divider (square root and division share it), not the sums' chains.
// (The DFSPH solves' loops stay scalar in solver.cpp: they stream an index and a gradient a pair and
// are bound by that; AVX2 forms of them were no faster.)
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels.hpp"

namespace spillway::sph::pair_loops {

using Index = std::uint32_t;

/// Floats a list of gradients needs past its last pair: the AVX2 viscosity reads each pair's
/// gradient as four floats (the fourth unused).
constexpr std::size_t kGradPadding = 1;

/// Which form the loops below take: automatic is the AVX2 one where the CPU has AVX2, else the scalar
/// one; tests force either to compare them (avx2 where the CPU lacks it runs the scalar form).
enum class Form { automatic, scalar, avx2 };
/// Whether the AVX2 form runs here (the CPU has it and it was built).
bool avx2_available();

/// What the density pass sums over one list.
struct DensitySums {
  double rho = 0.0;                 ///< starts at the caller's value; += m_j W(|x_ij|)
  double grad[3] = {0.0, 0.0, 0.0}; ///< += the stored gradients (as read back from float)
  double grad_sq = 0.0;             ///< += their squared norms (when asked for)
};

/// The density pass over the pairs k in [begin, end) of particle xi, neighbour j = idx[k] at
/// others[3j..3j+2], weight m_j = mass (weights null) or weights[j]: rho += m_j W, stores
/// grad[3k..3k+2] = float((m_j grad_factor) x_ij), and adds the stored values (and, with squares,
/// their squared norms) to the sums.
void density_list(const CubicSpline& kernel, const double* xi, const double* others, const Index* idx,
                  std::size_t begin, std::size_t end, double mass, const double* weights, float* grad, bool squares,
                  DensitySums& sums, Form form = Form::automatic);

/// The fluid viscosity over the pairs k in [begin, end) of particle i (at xi, velocity vi):
/// acc += (nu_ij (v_ij.x_ij) / (rho_j (|x_ij|^2 + eps))) grad[k], nu_ij = nu_approach where
/// v_ij.x_ij < 0, else nu. grad needs kGradPadding floats past its last pair.
void viscosity_list(const double* xi, const double* vi, const double* x, const double* v, const double* rho,
                    const Index* idx, std::size_t begin, std::size_t end, const float* grad, double nu,
                    double nu_approach, double eps, double acc[3], Form form = Form::automatic);

/// The wall viscosity over the pairs k in [begin, end) (static walls at xb, particle i of density
/// rho_i): acc += (c (v_i.x_ib) / (rho_i (|x_ib|^2 + eps))) grad[k], c = friction nu.
void wall_viscosity_list(const double* xi, const double* vi, double rho_i, const double* xb, const Index* idx,
                         std::size_t begin, std::size_t end, const float* grad, double c, double eps, double acc[3],
                         Form form = Form::automatic);

}  // namespace spillway::sph::pair_loops
