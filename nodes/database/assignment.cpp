// Linear assignment: Jonker-Volgenant initialisation + shortest augmenting paths.
// See assignment.hpp for the method; this file follows its numbered steps.
// -DSPILLWAY_LAP_NO_SIMD builds the scalar row kernels only (they give the same results).
#include "assignment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(SPILLWAY_LAP_NO_SIMD)
#include <immintrin.h>
#define SPILLWAY_LAP_AVX2 1
#endif

namespace spillway::database {

namespace {

using Idx = std::int32_t;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr Idx kFree = -1;

// ---------------------------------------------------------------------------
// Row kernels. scan_row: for every column j, t = (c_j - w_j) - h; where t < d_j,
// d_j = t and pred_j = i; returns min_j d_j (after the update). Done columns have
// w_j = -inf and d_j = +inf, so they are never updated and never the minimum.

double scan_row_scalar(const double* c, const double* w, double* d, Idx* pred, std::size_t n, double h, Idx i) {
  double m = kInf;
  for (std::size_t j = 0; j < n; ++j) {
    const double t = (c[j] - w[j]) - h;
    const bool lt = t < d[j];
    const double dj = lt ? t : d[j];
    d[j] = dj;
    pred[j] = lt ? i : pred[j];
    m = dj < m ? dj : m;
  }
  return m;
}

#ifdef SPILLWAY_LAP_AVX2
__attribute__((target("avx2"))) double scan_row_avx2(const double* c, const double* w, double* d, Idx* pred,
                                                      std::size_t n, double h, Idx i) {
  const __m256d vh = _mm256_set1_pd(h);
  const __m128i vi = _mm_set1_epi32(i);
  const __m256i lanes = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
  __m256d vm0 = _mm256_set1_pd(kInf), vm1 = vm0;
  std::size_t j = 0;
  for (; j + 8 <= n; j += 8) {
    const __m256d t0 = _mm256_sub_pd(_mm256_sub_pd(_mm256_loadu_pd(c + j), _mm256_loadu_pd(w + j)), vh);
    const __m256d t1 = _mm256_sub_pd(_mm256_sub_pd(_mm256_loadu_pd(c + j + 4), _mm256_loadu_pd(w + j + 4)), vh);
    const __m256d d0 = _mm256_loadu_pd(d + j);
    const __m256d d1 = _mm256_loadu_pd(d + j + 4);
    const __m256d lt0 = _mm256_cmp_pd(t0, d0, _CMP_LT_OQ);
    const __m256d lt1 = _mm256_cmp_pd(t1, d1, _CMP_LT_OQ);
    const __m256d n0 = _mm256_min_pd(t0, d0);  // t < d ? t : d, as the scalar path
    const __m256d n1 = _mm256_min_pd(t1, d1);
    vm0 = _mm256_min_pd(vm0, n0);
    vm1 = _mm256_min_pd(vm1, n1);
    _mm256_storeu_pd(d + j, n0);
    _mm256_storeu_pd(d + j + 4, n1);
    // The 64-bit lane masks, narrowed to 32-bit lanes, select the new predecessors (branch-free:
    // on random costs a branch on "any improvement" mispredicts more than the stores cost).
    const __m128i k0 = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(lt0), lanes));
    const __m128i k1 = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(lt1), lanes));
    __m128i* p0 = reinterpret_cast<__m128i*>(pred + j);
    __m128i* p1 = reinterpret_cast<__m128i*>(pred + j + 4);
    _mm_storeu_si128(p0, _mm_blendv_epi8(_mm_loadu_si128(p0), vi, k0));
    _mm_storeu_si128(p1, _mm_blendv_epi8(_mm_loadu_si128(p1), vi, k1));
  }
  const __m256d vm = _mm256_min_pd(vm0, vm1);
  const __m128d m2 = _mm_min_pd(_mm256_castpd256_pd128(vm), _mm256_extractf128_pd(vm, 1));
  double m = _mm_cvtsd_f64(_mm_min_sd(m2, _mm_unpackhi_pd(m2, m2)));
  const double tail = scan_row_scalar(c + j, w + j, d + j, pred + j, n - j, h, i);
  return tail < m ? tail : m;
}

bool have_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes;
}
#endif

double scan_row(const double* c, const double* w, double* d, Idx* pred, std::size_t n, double h, Idx i) {
#ifdef SPILLWAY_LAP_AVX2
  if (have_avx2()) return scan_row_avx2(c, w, d, pred, n, h, i);
#endif
  return scan_row_scalar(c, w, d, pred, n, h, i);
}

#ifdef SPILLWAY_LAP_AVX2
__attribute__((target("avx2"))) std::size_t skip_above_avx2(const double* d, std::size_t j, std::size_t n,
                                                             double mu) {
  const __m256d vmu = _mm256_set1_pd(mu);
  for (; j + 8 <= n; j += 8) {
    const __m256d a = _mm256_cmp_pd(_mm256_loadu_pd(d + j), vmu, _CMP_LE_OQ);
    const __m256d b = _mm256_cmp_pd(_mm256_loadu_pd(d + j + 4), vmu, _CMP_LE_OQ);
    if (_mm256_movemask_pd(_mm256_or_pd(a, b)) != 0) break;
  }
  return j;
}
#endif

/// Index of the first j >= from with d_j <= mu, or n.
std::size_t find_at_most(const double* d, std::size_t from, std::size_t n, double mu) {
  std::size_t j = from;
#ifdef SPILLWAY_LAP_AVX2
  if (have_avx2()) j = skip_above_avx2(d, j, n, mu);
#endif
  for (; j < n; ++j)
    if (d[j] <= mu) return j;
  return n;
}

/// min_j of c_j - v_j and its first index, and the second smallest (a tie gives second == first value)
/// with its index (-1 when n == 1). Scans in index order with strict comparisons.
struct TwoMin {
  double first, second;
  Idx j1, j2;
};
TwoMin two_smallest(const double* c, const double* v, std::size_t n) {
  TwoMin r{c[0] - v[0], kInf, 0, kFree};
  for (std::size_t j = 1; j < n; ++j) {
    const double h = c[j] - v[j];
    if (h < r.second) {
      if (h >= r.first) {
        r.second = h;
        r.j2 = static_cast<Idx>(j);
      } else {
        r.second = r.first;
        r.j2 = r.j1;
        r.first = h;
        r.j1 = static_cast<Idx>(j);
      }
    }
  }
  return r;
}

class Solver {
 public:
  Solver(const double* c, std::size_t rows, std::size_t cols)
      : c_(c), nr_(rows), nc_(cols), v_(cols, 0.0), x_(rows, kFree), y_(cols, kFree) {}

  void run() {
    std::vector<Idx> free_rows;
    if (nr_ == nc_) {
      column_reduction(free_rows);
    } else {
      free_rows.resize(nr_);
      for (std::size_t i = 0; i < nr_; ++i) free_rows[i] = static_cast<Idx>(i);
    }
    augmenting_row_reduction(free_rows);
    augmenting_row_reduction(free_rows);
    d_.assign(nc_, kInf);
    w_ = v_;
    pred_.assign(nc_, 0);
    done_.resize(nc_);
    done_dist_.resize(nc_);
    for (Idx f : free_rows) augment(f);
  }

  const std::vector<Idx>& row_to_col() const { return x_; }

 private:
  const double* row(std::size_t i) const { return c_ + i * nc_; }

  /// Step 1 (square): column reduction in row-major order, then reduction transfer.
  void column_reduction(std::vector<Idx>& free_rows) {
    std::vector<Idx> argmin(nc_, 0);
    const double* r0 = row(0);
    std::copy(r0, r0 + nc_, v_.begin());
    for (std::size_t i = 1; i < nr_; ++i) {
      const double* r = row(i);
      const Idx ii = static_cast<Idx>(i);
      for (std::size_t j = 0; j < nc_; ++j) {
        const bool lt = r[j] < v_[j];
        v_[j] = lt ? r[j] : v_[j];
        argmin[j] = lt ? ii : argmin[j];
      }
    }
    // Columns in reverse order, as Jonker and Volgenant do: a row that is the
    // minimum of several columns keeps the one of smallest minimum.
    std::vector<Idx> matches(nr_, 0);
    for (std::size_t jj = nc_; jj-- > 0;) {
      const Idx j = static_cast<Idx>(jj);
      const Idx i = argmin[jj];
      if (++matches[i] == 1) {
        x_[i] = j;
        y_[jj] = i;
      } else if (v_[jj] < v_[x_[i]]) {
        y_[x_[i]] = kFree;
        x_[i] = j;
        y_[jj] = i;
      }
    }
    // Reduction transfer: a row matched once moves its slack to its column's potential.
    for (std::size_t i = 0; i < nr_; ++i) {
      if (matches[i] == 0) {
        free_rows.push_back(static_cast<Idx>(i));
      } else if (matches[i] == 1) {
        const Idx j1 = x_[i];
        const double* r = row(i);
        double m = kInf;
        for (std::size_t j = 0; j < nc_; ++j) {
          const double h = static_cast<Idx>(j) == j1 ? kInf : r[j] - v_[j];
          m = h < m ? h : m;
        }
        if (m < kInf) v_[j1] -= m;
      }
    }
    // Rows matched more than once keep one column; the others are already free.
  }

  /// Step 1: one round of augmenting row reduction over `free_rows`, which is
  /// replaced by the rows still free after it.
  void augmenting_row_reduction(std::vector<Idx>& free_rows) {
    if (free_rows.empty()) return;
    // A cap on the rows scanned: near-equal costs can otherwise keep two rows
    // bidding for one column by tiny decrements for a very long time.
    std::size_t budget = 4 * nc_ + 16;
    std::vector<Idx> next;
    std::size_t k = 0;
    const std::size_t count = free_rows.size();
    while (k < count) {
      const Idx i = free_rows[k];
      if (budget == 0) {
        next.push_back(i);
        ++k;
        continue;
      }
      --budget;
      TwoMin m = two_smallest(row(static_cast<std::size_t>(i)), v_.data(), nc_);
      Idx j1 = m.j1;
      Idx i0 = y_[j1];
      const bool strict = m.first < m.second;
      if (strict) {
        if (m.second < kInf) v_[j1] -= m.second - m.first;
      } else if (i0 != kFree && m.j2 != kFree) {
        j1 = m.j2;
        i0 = y_[j1];
      }
      if (i0 != kFree) x_[i0] = kFree;
      x_[i] = j1;
      y_[j1] = i;
      if (i0 != kFree) {
        if (strict) {
          free_rows[k] = i0;  // continue the augmenting path with the displaced row
          continue;
        }
        next.push_back(i0);
      }
      ++k;
    }
    free_rows.swap(next);
  }

  /// Takes every column not yet done with d_j <= mu into the done list (at distance mu);
  /// notes the first free one as the sink.
  void collect(double mu) {
    std::size_t j = find_at_most(d_.data(), 0, nc_, mu);
    while (j < nc_) {
      done_[ndone_] = static_cast<Idx>(j);
      done_dist_[ndone_++] = mu;
      d_[j] = kInf;
      w_[j] = -kInf;
      if (y_[j] == kFree && sink_ == kFree) sink_ = static_cast<Idx>(j);
      j = find_at_most(d_.data(), j + 1, nc_, mu);
    }
  }

  double min_d() const {
    double m = kInf;
    for (std::size_t j = 0; j < nc_; ++j) m = d_[j] < m ? d_[j] : m;
    return m;
  }

  /// Step 2: shortest augmenting path from free row f, potential update, path flip.
  void augment(Idx f) {
    ndone_ = 0;
    sink_ = kFree;
    std::size_t scanned = 0;
    std::fill(d_.begin(), d_.end(), kInf);
    double next_mu = scan_row(row(static_cast<std::size_t>(f)), w_.data(), d_.data(), pred_.data(), nc_, 0.0, f);
    double mu = next_mu;
    bool next_valid = true;
    for (;;) {
      // All done columns scanned: advance the distance to the next minimum.
      mu = next_valid ? next_mu : min_d();
      collect(mu);
      if (sink_ != kFree) break;
      next_valid = false;
      while (scanned < ndone_ && sink_ == kFree) {
        const Idx j1 = done_[scanned++];
        const Idx i = y_[j1];
        const double* r = row(static_cast<std::size_t>(i));
        const double h = (r[j1] - v_[j1]) - mu;
        next_mu = scan_row(r, w_.data(), d_.data(), pred_.data(), nc_, h, i);
        next_valid = true;
        if (next_mu <= mu) {  // new columns at the current distance (ties)
          collect(mu);
          next_valid = false;
        }
      }
      if (sink_ != kFree) break;
    }
    // Potentials of the done columns; the rest keep theirs.
    for (std::size_t k = 0; k < ndone_; ++k) {
      const Idx j = done_[k];
      v_[j] += done_dist_[k] - mu;
      w_[j] = v_[j];
    }
    // Flip the path.
    Idx j = sink_;
    for (;;) {
      const Idx i = pred_[j];
      y_[j] = i;
      const Idx prev = x_[i];
      x_[i] = j;
      if (i == f) break;
      j = prev;
    }
  }

  const double* c_;
  std::size_t nr_, nc_;
  std::vector<double> v_;   // column potentials
  std::vector<Idx> x_, y_;  // row -> column, column -> row
  std::vector<double> d_, w_, done_dist_;
  std::vector<Idx> pred_, done_;
  std::size_t ndone_ = 0;
  Idx sink_ = kFree;
};

void check_finite(const double* c, std::size_t rows, std::size_t cols) {
  for (std::size_t i = 0; i < rows; ++i) {
    const double* r = c + i * cols;
    double acc[4] = {0, 0, 0, 0};
    std::size_t j = 0;
    for (; j + 4 <= cols; j += 4)
      for (int k = 0; k < 4; ++k) acc[k] += r[j + k] - r[j + k];  // NaN for an inf or a NaN
    for (; j < cols; ++j) acc[0] += r[j] - r[j];
    if (acc[0] + acc[1] + acc[2] + acc[3] == 0.0) continue;
    for (j = 0; j < cols; ++j)
      if (!std::isfinite(r[j]))
        throw std::invalid_argument("solve_assignment: cost at row " + std::to_string(i) + ", col " +
                                    std::to_string(j) + " is not finite (" + std::to_string(r[j]) + ")");
  }
}

}  // namespace

Assignment solve_assignment(std::span<const double> cost, std::size_t rows, std::size_t cols) {
  if (rows > cols)
    throw std::invalid_argument("solve_assignment: " + std::to_string(rows) + " rows > " + std::to_string(cols) +
                                " cols; transpose the matrix first");
  if (cols > static_cast<std::size_t>(std::numeric_limits<Idx>::max()))
    throw std::invalid_argument("solve_assignment: more than 2^31 - 1 columns");
  if (rows != 0 && cols > std::numeric_limits<std::size_t>::max() / rows)
    throw std::invalid_argument("solve_assignment: rows * cols overflows");
  if (cost.size() != rows * cols)
    throw std::invalid_argument("solve_assignment: the cost matrix has " + std::to_string(cost.size()) +
                                " entries, expected rows * cols = " + std::to_string(rows) + " * " +
                                std::to_string(cols));
  Assignment out;
  if (rows == 0) return out;
  check_finite(cost.data(), rows, cols);
  Solver s(cost.data(), rows, cols);
  s.run();
  out.row_to_col.resize(rows);
  for (std::size_t i = 0; i < rows; ++i) {
    const Idx j = s.row_to_col()[i];
    out.row_to_col[i] = j;
    out.cost += cost[i * cols + static_cast<std::size_t>(j)];
  }
  return out;
}

std::vector<double> squared_distance_costs(std::span<const double> a, std::span<const double> b,
                                           const std::array<double, 3>& origin) {
  if (a.size() % 3 != 0 || b.size() % 3 != 0)
    throw std::invalid_argument("squared_distance_costs: point arrays must hold N*3 coordinates (got " +
                                std::to_string(a.size()) + " and " + std::to_string(b.size()) + ")");
  const std::size_t na = a.size() / 3, nb = b.size() / 3;
  // b relative to the origin, one array per axis, so that the inner loop vectorises.
  std::vector<double> bx(nb), by(nb), bz(nb);
  for (std::size_t j = 0; j < nb; ++j) {
    bx[j] = b[3 * j] - origin[0];
    by[j] = b[3 * j + 1] - origin[1];
    bz[j] = b[3 * j + 2] - origin[2];
  }
  std::vector<double> out(na * nb);
  for (std::size_t i = 0; i < na; ++i) {
    const double ax = a[3 * i] - origin[0], ay = a[3 * i + 1] - origin[1], az = a[3 * i + 2] - origin[2];
    double* o = out.data() + i * nb;
    for (std::size_t j = 0; j < nb; ++j) {
      const double dx = ax - bx[j], dy = ay - by[j], dz = az - bz[j];
      o[j] = dx * dx + dy * dy + dz * dz;
    }
  }
  return out;
}

}  // namespace spillway::database
