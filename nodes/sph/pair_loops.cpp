// The solver's per-pair loops, scalar and AVX2 (see pair_loops.hpp for why both give the same bits).
// -DSPILLWAY_SPH_NO_SIMD builds the scalar loops only.
#include "pair_loops.hpp"

#include <Eigen/Core>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(SPILLWAY_SPH_NO_SIMD)
#include <immintrin.h>
#define SPILLWAY_SPH_AVX2 1
#endif

namespace spillway::sph::pair_loops {

namespace {

Eigen::Vector3d load3(const double* a, std::size_t i) { return {a[3 * i], a[3 * i + 1], a[3 * i + 2]}; }
Eigen::Vector3d loadf3(const float* a, std::size_t k) {
  return {static_cast<double>(a[3 * k]), static_cast<double>(a[3 * k + 1]), static_cast<double>(a[3 * k + 2])};
}
void storef3(float* a, std::size_t k, const Eigen::Vector3d& v) {
  a[3 * k] = static_cast<float>(v.x());
  a[3 * k + 1] = static_cast<float>(v.y());
  a[3 * k + 2] = static_cast<float>(v.z());
}

// The scalar forms: the solver's loops as they were, the reference the AVX2 forms must equal, and what
// runs on a CPU without AVX2.

void density_scalar(const CubicSpline& kernel, const double* xi, const double* others, const Index* idx,
                    std::size_t begin, std::size_t end, double mass, const double* weights, float* grad, bool squares,
                    DensitySums& sums) {
  const Eigen::Vector3d x(xi[0], xi[1], xi[2]);
  Eigen::Vector3d sum(sums.grad[0], sums.grad[1], sums.grad[2]);
  double rho = sums.rho, sq = sums.grad_sq;
  for (std::size_t k = begin; k < end; ++k) {
    const Index j = idx[k];
    const Eigen::Vector3d xij = x - load3(others, j);
    double W, g;
    kernel.W_and_grad_factor(xij.norm(), W, g);
    const double m = weights ? weights[j] : mass;
    rho += m * W;
    storef3(grad, k, (m * g) * xij);
    const Eigen::Vector3d gk = loadf3(grad, k);
    sum += gk;
    if (squares) sq += gk.squaredNorm();
  }
  sums.rho = rho;
  sums.grad_sq = sq;
  for (int a = 0; a < 3; ++a) sums.grad[a] = sum[a];
}

void viscosity_scalar(const double* xi, const double* vi, const double* x, const double* v, const double* rho,
                      const Index* idx, std::size_t begin, std::size_t end, const float* grad, double nu,
                      double nu_approach, double eps, double acc[3]) {
  const Eigen::Vector3d xv(xi[0], xi[1], xi[2]), vv(vi[0], vi[1], vi[2]);
  Eigen::Vector3d visc(acc[0], acc[1], acc[2]);
  for (std::size_t k = begin; k < end; ++k) {
    const Index j = idx[k];
    const Eigen::Vector3d xij = xv - load3(x, j);
    const double vx = (vv - load3(v, j)).dot(xij);
    const double nu_ij = vx < 0.0 ? nu_approach : nu;
    visc += (nu_ij * vx / (rho[j] * (xij.squaredNorm() + eps))) * loadf3(grad, k);
  }
  for (int a = 0; a < 3; ++a) acc[a] = visc[a];
}

void wall_viscosity_scalar(const double* xi, const double* vi, double rho_i, const double* xb, const Index* idx,
                           std::size_t begin, std::size_t end, const float* grad, double c, double eps,
                           double acc[3]) {
  const Eigen::Vector3d xv(xi[0], xi[1], xi[2]), vv(vi[0], vi[1], vi[2]);
  Eigen::Vector3d visc(acc[0], acc[1], acc[2]);
  for (std::size_t k = begin; k < end; ++k) {
    const Eigen::Vector3d xib = xv - load3(xb, idx[k]);
    visc += (c * vv.dot(xib) / (rho_i * (xib.squaredNorm() + eps))) * loadf3(grad, k);
  }
  for (int a = 0; a < 3; ++a) acc[a] = visc[a];
}

#ifdef SPILLWAY_SPH_AVX2

#define SPILLWAY_AVX2 __attribute__((target("avx2"))) inline

/// The xyz of the four items at offsets o[] (3 j each) of an N*3 array, as three vectors.
SPILLWAY_AVX2 void gather3(const double* a, const std::size_t o[4], __m256d& X, __m256d& Y, __m256d& Z) {
  const __m256d a02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(a + o[0])), _mm_loadu_pd(a + o[2]), 1);
  const __m256d a13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(a + o[1])), _mm_loadu_pd(a + o[3]), 1);
  const __m256d b02 =
      _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(a + o[0] + 1)), _mm_loadu_pd(a + o[2] + 1), 1);
  const __m256d b13 =
      _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(a + o[1] + 1)), _mm_loadu_pd(a + o[3] + 1), 1);
  X = _mm256_unpacklo_pd(a02, a13);  // x0 x1 x2 x3
  Y = _mm256_unpackhi_pd(a02, a13);  // y0 y1 y2 y3
  Z = _mm256_unpackhi_pd(b02, b13);  // z0 z1 z2 z3
}

SPILLWAY_AVX2 void offsets3(const Index* idx, std::size_t o[4]) {
  for (int l = 0; l < 4; ++l) o[l] = 3 * static_cast<std::size_t>(idx[l]);
}

/// A list's last `count` (1-3) pairs as a group of four: the missing lanes repeat the last pair (they
/// are computed and never used), so a list's tail costs a group, not a scalar loop a pair.
SPILLWAY_AVX2 void tail_indices(const Index* idx, std::size_t count, Index out[4]) {
  for (std::size_t l = 0; l < 4; ++l) out[l] = idx[l < count ? l : count - 1];
}

/// s + v[0] + v[1] + v[2] + v[3], in that order (the scalar loop's order of the pairs).
SPILLWAY_AVX2 double add_in_order(double s, __m256d v) {
  const __m128d lo = _mm256_castpd256_pd128(v), hi = _mm256_extractf128_pd(v, 1);
  s += _mm_cvtsd_f64(lo);
  s += _mm_cvtsd_f64(_mm_unpackhi_pd(lo, lo));
  s += _mm_cvtsd_f64(hi);
  s += _mm_cvtsd_f64(_mm_unpackhi_pd(hi, hi));
  return s;
}

/// acc += (x_l, y_l, z_l) for l = 0..3 in order, acc's xyz in its lanes 0-2 (lane 3 is not read).
SPILLWAY_AVX2 __m256d add_rows_in_order(__m256d acc, __m256d X, __m256d Y, __m256d Z) {
  const __m256d lo = _mm256_unpacklo_pd(X, Y);  // x0 y0 x2 y2
  const __m256d hi = _mm256_unpackhi_pd(X, Y);  // x1 y1 x3 y3
  const __m256d zs = _mm256_permute_pd(Z, 0b0101);  // z1 z0 z3 z2
  acc = _mm256_add_pd(acc, _mm256_permute2f128_pd(lo, Z, 0x20));   // x0 y0 z0 .
  acc = _mm256_add_pd(acc, _mm256_permute2f128_pd(hi, zs, 0x20));  // x1 y1 z1 .
  acc = _mm256_add_pd(acc, _mm256_permute2f128_pd(lo, Z, 0x31));   // x2 y2 z2 .
  return _mm256_add_pd(acc, _mm256_permute2f128_pd(hi, zs, 0x31));  // x3 y3 z3 .
}

/// Stores four xyz float triples (x, y, z of pairs 0-3 in the lanes) as 12 consecutive floats.
SPILLWAY_AVX2 void store_rows(float* out, __m128 x, __m128 y, __m128 z) {
  const __m128 xy_lo = _mm_unpacklo_ps(x, y);  // x0 y0 x1 y1
  const __m128 xy_hi = _mm_unpackhi_ps(x, y);  // x2 y2 x3 y3
  const __m128 zx_lo = _mm_unpacklo_ps(z, x);  // z0 x0 z1 x1
  const __m128 yz_lo = _mm_unpacklo_ps(y, z);  // y0 z0 y1 z1
  const __m128 zx_hi = _mm_unpackhi_ps(z, x);  // z2 x2 z3 x3
  const __m128 yz_hi = _mm_unpackhi_ps(y, z);  // y2 z2 y3 z3
  _mm_storeu_ps(out, _mm_shuffle_ps(xy_lo, zx_lo, _MM_SHUFFLE(3, 0, 1, 0)));      // x0 y0 z0 x1
  _mm_storeu_ps(out + 4, _mm_shuffle_ps(yz_lo, xy_hi, _MM_SHUFFLE(1, 0, 3, 2)));  // y1 z1 x2 y2
  _mm_storeu_ps(out + 8, _mm_shuffle_ps(zx_hi, yz_hi, _MM_SHUFFLE(3, 2, 3, 0)));  // z2 x3 y3 z3
}

SPILLWAY_AVX2 __m256d squared_norm(__m256d x, __m256d y, __m256d z) {
  return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)), _mm256_mul_pd(z, z));
}

/// CubicSpline::W_and_grad_factor on four distances, lane by lane the same operations.
SPILLWAY_AVX2 void w_and_grad_factor(const CubicSpline::Terms& t, __m256d r, __m256d& w, __m256d& g) {
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd();
  const __m256d q = _mm256_mul_pd(r, _mm256_set1_pd(t.inv_h));
  const __m256d s = _mm256_set1_pd(t.s);
  const __m256d f = _mm256_sub_pd(one, q);
  // k (6 q q (q - 1) + 1), s (3 q - 2), 2 k f f f, -s f f / q: each product left to right, as written there.
  const __m256d six_qq = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(6.0), q), q);
  const __m256d w_inner =
      _mm256_mul_pd(_mm256_set1_pd(t.k), _mm256_add_pd(_mm256_mul_pd(six_qq, _mm256_sub_pd(q, one)), one));
  const __m256d g_inner = _mm256_mul_pd(s, _mm256_sub_pd(_mm256_mul_pd(_mm256_set1_pd(3.0), q), _mm256_set1_pd(2.0)));
  const __m256d w_outer = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(2.0 * t.k), f), f), f);
  const __m256d g_outer = _mm256_div_pd(_mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(-t.s), f), f), q);
  const __m256d inner = _mm256_cmp_pd(q, _mm256_set1_pd(0.5), _CMP_LE_OQ);
  const __m256d inside = _mm256_cmp_pd(q, one, _CMP_LT_OQ);
  const __m256d at_zero = _mm256_cmp_pd(r, zero, _CMP_LE_OQ);
  const __m256d beyond = _mm256_cmp_pd(q, one, _CMP_GE_OQ);
  w = _mm256_blendv_pd(_mm256_and_pd(inside, w_outer), w_inner, inner);
  g = _mm256_blendv_pd(_mm256_andnot_pd(beyond, g_outer), _mm256_andnot_pd(at_zero, g_inner), inner);
}

/// Stores acc's xyz and clears the vector registers' upper halves: the scalar code after it is SSE,
/// which the dirty upper halves would slow down (GCC did not always insert the vzeroupper itself:
/// without it, the density solve after the viscosity ran at a fifth of its speed).
SPILLWAY_AVX2 void store_acc(__m256d v, double acc[3]) {
  alignas(32) double s[4];
  _mm256_store_pd(s, v);
  for (int a = 0; a < 3; ++a) acc[a] = s[a];
  _mm256_zeroupper();
}

/// The density pass's terms of four pairs: m W, and the gradients m grad_factor x_ij as floats.
struct DensityGroup {
  __m256d mw;
  __m128 fx, fy, fz;
};

SPILLWAY_AVX2 DensityGroup density_group(const CubicSpline::Terms& t, __m256d px, __m256d py, __m256d pz,
                                         const double* others, const Index* j, double mass, const double* weights) {
  std::size_t o[4];
  offsets3(j, o);
  __m256d X, Y, Z;
  gather3(others, o, X, Y, Z);
  const __m256d dx = _mm256_sub_pd(px, X), dy = _mm256_sub_pd(py, Y), dz = _mm256_sub_pd(pz, Z);
  __m256d w, g;
  w_and_grad_factor(t, _mm256_sqrt_pd(squared_norm(dx, dy, dz)), w, g);
  const __m256d m = weights ? _mm256_setr_pd(weights[j[0]], weights[j[1]], weights[j[2]], weights[j[3]])
                            : _mm256_set1_pd(mass);
  const __m256d mg = _mm256_mul_pd(m, g);
  return {_mm256_mul_pd(m, w), _mm256_cvtpd_ps(_mm256_mul_pd(mg, dx)), _mm256_cvtpd_ps(_mm256_mul_pd(mg, dy)),
          _mm256_cvtpd_ps(_mm256_mul_pd(mg, dz))};
}

__attribute__((target("avx2"))) void density_avx2(const CubicSpline& kernel, const double* xi, const double* others,
                                                  const Index* idx, std::size_t begin, std::size_t end, double mass,
                                                  const double* weights, float* grad, bool squares,
                                                  DensitySums& sums) {
  const CubicSpline::Terms t = kernel.terms();
  const __m256d px = _mm256_set1_pd(xi[0]), py = _mm256_set1_pd(xi[1]), pz = _mm256_set1_pd(xi[2]);
  __m256d sum = _mm256_setr_pd(sums.grad[0], sums.grad[1], sums.grad[2], 0.0);
  double rho = sums.rho, sq = sums.grad_sq;
  std::size_t k = begin;
  for (; k + 4 <= end; k += 4) {
    const DensityGroup d = density_group(t, px, py, pz, others, idx + k, mass, weights);
    rho = add_in_order(rho, d.mw);
    store_rows(grad + 3 * k, d.fx, d.fy, d.fz);
    // The sums take the gradients as stored (float), as the other loops read them.
    const __m256d gx = _mm256_cvtps_pd(d.fx), gy = _mm256_cvtps_pd(d.fy), gz = _mm256_cvtps_pd(d.fz);
    sum = add_rows_in_order(sum, gx, gy, gz);
    if (squares) sq = add_in_order(sq, squared_norm(gx, gy, gz));
  }
  double s[3];
  if (k < end) {  // the last 1-3 pairs: their lanes only, added and stored one pair after the other
    const std::size_t count = end - k;
    Index j[4];
    tail_indices(idx + k, count, j);
    const DensityGroup d = density_group(t, px, py, pz, others, j, mass, weights);
    alignas(32) double mw[4], gx[4], gy[4], gz[4], g2[4];
    alignas(16) float fx[4], fy[4], fz[4];
    _mm_store_ps(fx, d.fx);
    _mm_store_ps(fy, d.fy);
    _mm_store_ps(fz, d.fz);
    const __m256d vx = _mm256_cvtps_pd(d.fx), vy = _mm256_cvtps_pd(d.fy), vz = _mm256_cvtps_pd(d.fz);
    _mm256_store_pd(mw, d.mw);
    _mm256_store_pd(gx, vx);
    _mm256_store_pd(gy, vy);
    _mm256_store_pd(gz, vz);
    _mm256_store_pd(g2, squared_norm(vx, vy, vz));
    store_acc(sum, s);
    for (std::size_t l = 0; l < count; ++l) {
      rho += mw[l];
      float* out = grad + 3 * (k + l);
      out[0] = fx[l];
      out[1] = fy[l];
      out[2] = fz[l];
      s[0] += gx[l];
      s[1] += gy[l];
      s[2] += gz[l];
      if (squares) sq += g2[l];
    }
  } else {
    store_acc(sum, s);
  }
  sums.rho = rho;
  sums.grad_sq = sq;
  for (int a = 0; a < 3; ++a) sums.grad[a] = s[a];
}

/// acc += f_l * grad[3 (k + l) ..] for l = 0..3 in order (each read as four floats, the fourth unused).
SPILLWAY_AVX2 __m256d add_scaled_rows(__m256d acc, __m256d f, const float* grad) {
  acc = _mm256_add_pd(acc, _mm256_mul_pd(_mm256_permute4x64_pd(f, 0x00), _mm256_cvtps_pd(_mm_loadu_ps(grad))));
  acc = _mm256_add_pd(acc, _mm256_mul_pd(_mm256_permute4x64_pd(f, 0x55), _mm256_cvtps_pd(_mm_loadu_ps(grad + 3))));
  acc = _mm256_add_pd(acc, _mm256_mul_pd(_mm256_permute4x64_pd(f, 0xAA), _mm256_cvtps_pd(_mm_loadu_ps(grad + 6))));
  return _mm256_add_pd(acc, _mm256_mul_pd(_mm256_permute4x64_pd(f, 0xFF), _mm256_cvtps_pd(_mm_loadu_ps(grad + 9))));
}

/// The viscosity's factors nu_ij (v_ij.x_ij) / (rho_j (|x_ij|^2 + eps)) of four pairs.
SPILLWAY_AVX2 __m256d viscosity_group(const double* xi, const double* vi, const double* x, const double* v,
                                      const double* rho, const Index* j, double nu, double nu_approach, double eps) {
  std::size_t o[4];
  offsets3(j, o);
  __m256d X, Y, Z, VX, VY, VZ;
  gather3(x, o, X, Y, Z);
  gather3(v, o, VX, VY, VZ);
  const __m256d r = _mm256_setr_pd(rho[j[0]], rho[j[1]], rho[j[2]], rho[j[3]]);
  const __m256d dx = _mm256_sub_pd(_mm256_set1_pd(xi[0]), X), dy = _mm256_sub_pd(_mm256_set1_pd(xi[1]), Y),
                dz = _mm256_sub_pd(_mm256_set1_pd(xi[2]), Z);
  const __m256d vx = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_sub_pd(_mm256_set1_pd(vi[0]), VX), dx),
                                                 _mm256_mul_pd(_mm256_sub_pd(_mm256_set1_pd(vi[1]), VY), dy)),
                                   _mm256_mul_pd(_mm256_sub_pd(_mm256_set1_pd(vi[2]), VZ), dz));
  const __m256d nu_ij = _mm256_blendv_pd(_mm256_set1_pd(nu), _mm256_set1_pd(nu_approach),
                                         _mm256_cmp_pd(vx, _mm256_setzero_pd(), _CMP_LT_OQ));
  return _mm256_div_pd(_mm256_mul_pd(nu_ij, vx),
                       _mm256_mul_pd(r, _mm256_add_pd(squared_norm(dx, dy, dz), _mm256_set1_pd(eps))));
}

/// The wall viscosity's factors c (v_i.x_ib) / (rho_i (|x_ib|^2 + eps)) of four pairs.
SPILLWAY_AVX2 __m256d wall_viscosity_group(const double* xi, const double* vi, double rho_i, const double* xb,
                                           const Index* j, double c, double eps) {
  std::size_t o[4];
  offsets3(j, o);
  __m256d X, Y, Z;
  gather3(xb, o, X, Y, Z);
  const __m256d dx = _mm256_sub_pd(_mm256_set1_pd(xi[0]), X), dy = _mm256_sub_pd(_mm256_set1_pd(xi[1]), Y),
                dz = _mm256_sub_pd(_mm256_set1_pd(xi[2]), Z);
  const __m256d dot = _mm256_add_pd(
      _mm256_add_pd(_mm256_mul_pd(_mm256_set1_pd(vi[0]), dx), _mm256_mul_pd(_mm256_set1_pd(vi[1]), dy)),
      _mm256_mul_pd(_mm256_set1_pd(vi[2]), dz));
  return _mm256_div_pd(_mm256_mul_pd(_mm256_set1_pd(c), dot),
                       _mm256_mul_pd(_mm256_set1_pd(rho_i), _mm256_add_pd(squared_norm(dx, dy, dz), _mm256_set1_pd(eps))));
}

/// acc += f[l] * grad[3 l ..] for the first count pairs, one after the other (a list's tail), then
/// clears the upper halves (store_acc).
SPILLWAY_AVX2 void add_scaled_tail(__m256d acc, __m256d f, const float* grad, std::size_t count, double out[3]) {
  alignas(32) double fl[4];
  _mm256_store_pd(fl, f);
  store_acc(acc, out);
  for (std::size_t l = 0; l < count; ++l) {
    for (int a = 0; a < 3; ++a) out[a] += fl[l] * static_cast<double>(grad[3 * l + a]);
  }
}

__attribute__((target("avx2"))) void viscosity_avx2(const double* xi, const double* vi, const double* x,
                                                    const double* v, const double* rho, const Index* idx,
                                                    std::size_t begin, std::size_t end, const float* grad, double nu,
                                                    double nu_approach, double eps, double acc[3]) {
  __m256d visc = _mm256_setr_pd(acc[0], acc[1], acc[2], 0.0);
  std::size_t k = begin;
  for (; k + 4 <= end; k += 4) {
    visc = add_scaled_rows(visc, viscosity_group(xi, vi, x, v, rho, idx + k, nu, nu_approach, eps), grad + 3 * k);
  }
  if (k == end) return store_acc(visc, acc);
  Index j[4];
  tail_indices(idx + k, end - k, j);
  add_scaled_tail(visc, viscosity_group(xi, vi, x, v, rho, j, nu, nu_approach, eps), grad + 3 * k, end - k, acc);
}

__attribute__((target("avx2"))) void wall_viscosity_avx2(const double* xi, const double* vi, double rho_i,
                                                         const double* xb, const Index* idx, std::size_t begin,
                                                         std::size_t end, const float* grad, double c, double eps,
                                                         double acc[3]) {
  __m256d visc = _mm256_setr_pd(acc[0], acc[1], acc[2], 0.0);
  std::size_t k = begin;
  for (; k + 4 <= end; k += 4) {
    visc = add_scaled_rows(visc, wall_viscosity_group(xi, vi, rho_i, xb, idx + k, c, eps), grad + 3 * k);
  }
  if (k == end) return store_acc(visc, acc);
  Index j[4];
  tail_indices(idx + k, end - k, j);
  add_scaled_tail(visc, wall_viscosity_group(xi, vi, rho_i, xb, j, c, eps), grad + 3 * k, end - k, acc);
}

bool use_avx2(Form form) {
  return form != Form::scalar && avx2_available();
}

#undef SPILLWAY_AVX2
#endif  // SPILLWAY_SPH_AVX2

}  // namespace

bool avx2_available() {
#ifdef SPILLWAY_SPH_AVX2
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes;
#else
  return false;
#endif
}

void density_list(const CubicSpline& kernel, const double* xi, const double* others, const Index* idx,
                  std::size_t begin, std::size_t end, double mass, const double* weights, float* grad, bool squares,
                  DensitySums& sums, Form form) {
#ifdef SPILLWAY_SPH_AVX2
  if (use_avx2(form)) return density_avx2(kernel, xi, others, idx, begin, end, mass, weights, grad, squares, sums);
#endif
  (void)form;
  density_scalar(kernel, xi, others, idx, begin, end, mass, weights, grad, squares, sums);
}

void viscosity_list(const double* xi, const double* vi, const double* x, const double* v, const double* rho,
                    const Index* idx, std::size_t begin, std::size_t end, const float* grad, double nu,
                    double nu_approach, double eps, double acc[3], Form form) {
#ifdef SPILLWAY_SPH_AVX2
  if (use_avx2(form)) return viscosity_avx2(xi, vi, x, v, rho, idx, begin, end, grad, nu, nu_approach, eps, acc);
#endif
  (void)form;
  viscosity_scalar(xi, vi, x, v, rho, idx, begin, end, grad, nu, nu_approach, eps, acc);
}

void wall_viscosity_list(const double* xi, const double* vi, double rho_i, const double* xb, const Index* idx,
                         std::size_t begin, std::size_t end, const float* grad, double c, double eps, double acc[3],
                         Form form) {
#ifdef SPILLWAY_SPH_AVX2
  if (use_avx2(form)) return wall_viscosity_avx2(xi, vi, rho_i, xb, idx, begin, end, grad, c, eps, acc);
#endif
  (void)form;
  wall_viscosity_scalar(xi, vi, rho_i, xb, idx, begin, end, grad, c, eps, acc);
}

}  // namespace spillway::sph::pair_loops
