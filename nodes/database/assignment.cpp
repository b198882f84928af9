// Linear assignment: Jonker-Volgenant initialisation + shortest augmenting paths.
// See assignment.hpp for the method; this file follows its numbered steps.
// -DSPILLWAY_LAP_NO_SIMD builds the scalar row kernels only (they give the same results).
#include "assignment.hpp"

#include <algorithm>
#include <functional>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(SPILLWAY_LAP_NO_SIMD)
#include <immintrin.h>
#define SPILLWAY_LAP_AVX2 1
#endif

namespace spillway::database {

namespace {

using Idx = std::int32_t;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr Idx kFree = -1;
constexpr std::size_t kCandidateMinRows = 768;  // below it the dense method is as fast or faster (bench_assignment)
constexpr std::size_t kFirstK = 16;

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

/// min_j (c_j - v_j).
double row_min(const double* c, const double* v, std::size_t n) {
  double m[4] = {kInf, kInf, kInf, kInf};
  std::size_t j = 0;
  for (; j + 4 <= n; j += 4)
    for (std::size_t k = 0; k < 4; ++k) {
      const double h = c[j + k] - v[j + k];
      m[k] = h < m[k] ? h : m[k];
    }
  for (; j < n; ++j) m[0] = std::min(m[0], c[j] - v[j]);
  return std::min(std::min(m[0], m[1]), std::min(m[2], m[3]));
}

class Solver {
 public:
  Solver(const double* c, std::size_t rows, std::size_t cols, bool use_candidates, std::size_t first_k)
      : c_(c), nr_(rows), nc_(cols), v_(cols, 0.0), x_(rows, kFree), y_(cols, kFree),
        use_candidates_(use_candidates && rows == cols), first_k_(first_k) {}

  void run() {
    std::vector<Idx> free_rows;
    if (nr_ == nc_) {
      column_reduction(free_rows);
    } else {
      free_rows.resize(nr_);
      for (std::size_t i = 0; i < nr_; ++i) free_rows[i] = static_cast<Idx>(i);
    }
    d_.assign(nc_, kInf);
    pred_.assign(nc_, 0);
    if (use_candidates_) {
      candidate_rounds(std::move(free_rows));
      return;
    }
    const auto dense_min2 = [this](Idx i) { return two_smallest(row(static_cast<std::size_t>(i)), v_.data(), nc_); };
    augmenting_row_reduction(free_rows, dense_min2);
    augmenting_row_reduction(free_rows, dense_min2);
    dense_augment_all(free_rows);
  }

  /// Step 2 on whole rows for `free_rows` (every matched row's column is its least reduced cost).
  void dense_augment_all(const std::vector<Idx>& free_rows) {
    w_ = v_;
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
  /// replaced by the rows still free after it; `min2(i)` gives row i's two least
  /// reduced costs (over the whole row, or over its candidates).
  template <class TwoSmallest>
  void augmenting_row_reduction(std::vector<Idx>& free_rows, TwoSmallest min2) {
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
      TwoMin m = min2(i);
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
      if (!dirty_.empty()) dirty_[static_cast<std::size_t>(i)] = 1;  // proven on its list only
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
    flip(sink_, f);
  }

  // ---- Step 3: candidate rounds (square matrices).

  /// Rounds of steps 1 and 2 on candidate lists, each checked on the whole matrix. The first round gives
  /// every row first_k_ columns; a row set free by a round (unproven, or its search stuck) gets four times
  /// as many for the next. Rows' lists only grow and a row with the whole row as its list is never set
  /// free again, so the rounds end; once the lists would pass an eighth of the matrix (costs with no
  /// locality), the rows left free are searched densely, which the check's proof of the others allows.
  void candidate_rounds(std::vector<Idx> free_rows) {
    final_.assign(nc_, 0);
    dirty_.assign(nr_, 0);  // the column reduction's matches are proven on whole rows
    cand_begin_.assign(nr_, 0);
    cand_end_.assign(nr_, 0);
    cand_col_.clear();
    cand_cost_.clear();
    for (std::size_t i = 0; i < nr_; ++i) build_candidates(static_cast<Idx>(i), std::min(first_k_, nc_));
    const auto list_min2 = [this](Idx i) { return candidate_two_smallest(i); };
    for (;;) {
      augmenting_row_reduction(free_rows, list_min2);
      augmenting_row_reduction(free_rows, list_min2);
      std::vector<Idx> still_free;
      for (Idx f : free_rows)
        if (!candidate_augment(f)) still_free.push_back(f);
      free_unproven_rows(still_free);
      if (still_free.empty()) return;
      std::sort(still_free.begin(), still_free.end());
      std::size_t grown = cand_col_.size();
      for (Idx i : still_free) grown += std::min(4 * (cand_end_[i] - cand_begin_[i]), nc_);
      if (grown > nr_ * nc_ / 8) {
        dense_augment_all(still_free);
        return;
      }
      for (Idx i : still_free) build_candidates(i, std::min(4 * (cand_end_[i] - cand_begin_[i]), nc_));
      free_rows = std::move(still_free);
    }
  }

  /// Row i's k columns of least reduced cost c_ij - v_j (ties by index), its own column always among them,
  /// appended to the lists in column order with their costs (a rebuilt row's old list is left unused).
  void build_candidates(Idx i, std::size_t k) {
    const double* r = row(static_cast<std::size_t>(i));
    best_.clear();
    for (std::size_t j = 0; j < k; ++j) best_.emplace_back(r[j] - v_[j], static_cast<Idx>(j));
    std::make_heap(best_.begin(), best_.end());
    // Columns come in index order, so one equal to the heap's largest never displaces it: comparing the
    // values alone keeps the ties by index. Blocks of 8 are tested at once (vectorised), most have none.
    double top = best_.front().first;
    const auto offer = [&](std::size_t j) {
      const double h = r[j] - v_[j];
      if (!(h < top)) return;
      std::pop_heap(best_.begin(), best_.end());
      best_.back() = {h, static_cast<Idx>(j)};
      std::push_heap(best_.begin(), best_.end());
      top = best_.front().first;
    };
    std::size_t j = k;
    for (; j + 8 <= nc_; j += 8) {
      bool any = false;
      for (std::size_t b = 0; b < 8; ++b) any |= (r[j + b] - v_[j + b]) < top;
      if (any)
        for (std::size_t b = 0; b < 8; ++b) offer(j + b);
    }
    for (; j < nc_; ++j) offer(j);
    const Idx own = x_[i];
    if (own != kFree && std::none_of(best_.begin(), best_.end(), [own](const auto& e) { return e.second == own; }))
      best_.front() = {r[own] - v_[own], own};  // only on ties at the minimum: the heap's top is the largest
    std::sort(best_.begin(), best_.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
    cand_begin_[i] = cand_col_.size();
    for (const auto& e : best_) {
      cand_col_.push_back(e.second);
      cand_cost_.push_back(r[e.second]);
    }
    cand_end_[i] = cand_col_.size();
  }

  TwoMin candidate_two_smallest(Idx i) const {
    TwoMin r{kInf, kInf, kFree, kFree};
    for (std::size_t e = cand_begin_[i]; e < cand_end_[i]; ++e) {
      const Idx j = cand_col_[e];
      const double h = cand_cost_[e] - v_[j];
      if (h < r.first) {
        r.second = r.first;
        r.j2 = r.j1;
        r.first = h;
        r.j1 = j;
      } else if (h < r.second) {
        r.second = h;
        r.j2 = j;
      }
    }
    return r;
  }

  /// Step 2 on the candidate lists: Dijkstra with a binary heap (free columns first among equal
  /// distances, then the lowest index). Returns false, changing nothing, when no free column is reachable.
  bool candidate_augment(Idx f) {
    heap_.clear();
    touched_.clear();
    finals_.clear();
    relax(f, 0.0);
    Idx sink = kFree;
    double mu = 0.0;
    while (!heap_.empty() && sink == kFree) {
      std::pop_heap(heap_.begin(), heap_.end(), std::greater<>{});
      const auto [dist, matched, j] = heap_.back();
      heap_.pop_back();
      if (final_[j] || dist > d_[j]) continue;  // settled already, or a stale entry
      final_[j] = 1;
      finals_.push_back(j);
      mu = dist;
      const Idx i = y_[j];
      if (i == kFree) {
        sink = j;
      } else {
        relax(i, mu - (row(static_cast<std::size_t>(i))[j] - v_[j]));
      }
    }
    if (sink != kFree) {
      for (Idx j : finals_) v_[j] += d_[j] - mu;
      flip(sink, f);
      for (Idx j : finals_) dirty_[static_cast<std::size_t>(y_[j])] = 1;  // their own columns' potentials fell
    }
    for (Idx j : touched_) {
      d_[j] = kInf;
      final_[j] = 0;
    }
    return sink != kFree;
  }

  /// Offers row i's candidates at distance base + (c_ij - v_j).
  void relax(Idx i, double base) {
    for (std::size_t e = cand_begin_[i]; e < cand_end_[i]; ++e) {
      const Idx j = cand_col_[e];
      if (final_[j]) continue;
      const double t = base + (cand_cost_[e] - v_[j]);
      if (t < d_[j]) {
        if (d_[j] == kInf) touched_.push_back(j);
        d_[j] = t;
        pred_[j] = i;
        heap_.push_back({t, y_[j] != kFree, j});
        std::push_heap(heap_.begin(), heap_.end(), std::greater<>{});
      }
    }
  }

  /// The check on the whole matrix: a matched row whose column's reduced cost exceeds the row's least
  /// (beyond rounding) is set free and appended to `free_rows`. Only rows matched or whose column's
  /// potential fell since their last check can fail it (lower potentials elsewhere only raise the others).
  void free_unproven_rows(std::vector<Idx>& free_rows) {
    for (std::size_t i = 0; i < nr_; ++i) {
      const Idx j = x_[i];
      if (!dirty_[i] || j == kFree) continue;
      dirty_[i] = 0;
      if (cand_end_[i] - cand_begin_[i] == nc_) continue;  // a whole-row list proves itself
      const double* r = row(i);
      const double own = r[j] - v_[j];
      const double tol = 1e-12 * (std::abs(r[j]) + std::abs(v_[j]));
      if (row_min(r, v_.data(), nc_) < own - tol) {
        x_[i] = kFree;
        y_[j] = kFree;
        free_rows.push_back(static_cast<Idx>(i));
      }
    }
  }

  /// Flips the augmenting path ending at `sink` (predecessors in pred_) back to row f.
  void flip(Idx sink, Idx f) {
    Idx j = sink;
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
  // Candidate rounds.
  bool use_candidates_;
  std::size_t first_k_;
  std::vector<std::size_t> cand_begin_, cand_end_;  // row i's list: [begin, end) of cand_col_ / cand_cost_
  std::vector<Idx> cand_col_;
  std::vector<double> cand_cost_;
  std::vector<std::tuple<double, bool, Idx>> heap_;
  std::vector<std::pair<double, Idx>> best_;
  std::vector<Idx> touched_, finals_;
  std::vector<char> final_;
  std::vector<char> dirty_;  // rows to check on the whole matrix (empty: the dense method)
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

Assignment solve_assignment(std::span<const double> cost, std::size_t rows, std::size_t cols,
                            const AssignmentOptions& options) {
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
  using Method = AssignmentOptions::Method;
  const bool candidates = options.method == Method::candidates ||
                          (options.method == Method::automatic && rows >= kCandidateMinRows);
  Solver s(cost.data(), rows, cols, candidates, options.first_candidates > 0 ? options.first_candidates : kFirstK);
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
