// Uniform-grid neighbour search (see neighbor_grid.hpp for the design).
#include "neighbor_grid.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

// -DSPILLWAY_SPH_NO_SIMD builds the scalar scan only (it gives the same lists).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(SPILLWAY_SPH_NO_SIMD)
#include <immintrin.h>
#define SPILLWAY_GRID_AVX2 1
#endif

namespace spillway::sph {

namespace {

using Index = NeighborGrid::Index;

/// The scans' reference form (see scan_slots_into) over one row's slots [begin, end): a store at
/// every candidate, the cursor moved on a hit.
Index* scan_run_scalar(const double* pos, Index begin, Index end, double px, double py, double pz, double radius2,
                       Index* out) {
  for (Index t = begin; t < end; ++t) {
    const double* q = &pos[3 * static_cast<std::size_t>(t)];
    const double dx = q[0] - px;
    const double dy = q[1] - py;
    const double dz = q[2] - pz;
    const double r2 = dx * dx + dy * dy + dz * dz;
    *out = t;
    out += r2 < radius2 ? 1 : 0;
  }
  return out;
}

Index* scan_rows_scalar(const double* pos, const Index* ranges, double px, double py, double pz, std::size_t self,
                        double radius2, Index* out) {
  for (int row = 0; row < 9; ++row) {
    const Index begin = ranges[2 * row];
    const Index end = ranges[2 * row + 1];
    if (self >= begin && self < end) {  // the row of self's cell: around it (no test in the loop)
      out = scan_run_scalar(pos, begin, static_cast<Index>(self), px, py, pz, radius2, out);
      out = scan_run_scalar(pos, static_cast<Index>(self + 1), end, px, py, pz, radius2, out);
    } else {
      out = scan_run_scalar(pos, begin, end, px, py, pz, radius2, out);
    }
  }
  return out;
}

#ifdef SPILLWAY_GRID_AVX2
/// For each mask of four candidates' hits, the lanes that hit, in order: a hit's slot is its group's
/// first slot plus its lane. The rest are 0 (stored past the cursor: overwritten, or in the slack).
struct HitLanes {
  alignas(16) std::int32_t lanes[16][4];
  constexpr HitLanes() : lanes{} {
    for (int m = 0; m < 16; ++m) {
      int c = 0;
      for (int l = 0; l < 4; ++l) {
        if ((m >> l) & 1) lanes[m][c++] = l;
      }
    }
  }
};
constexpr HitLanes kHitLanes;

/// scan_rows_scalar four candidates at a time: their 12 coordinates are contiguous (consecutive
/// slots), so three loads and five shuffles give x, y and z; the distances are the scalar form's
/// operations in its order and the test the same; the four slots are stored at once, hits first. A
/// row's last group and self's lane are masked rather than scanned apart (no short loops, whose exits
/// mispredict): the group reads up to three slots past the row, hence the positions' padding.
__attribute__((target("avx2,popcnt"))) Index* scan_rows_avx2(const double* pos, const Index* ranges, double px,
                                                              double py, double pz, std::size_t self, double radius2,
                                                              Index* out) {
  const __m256d vx = _mm256_set1_pd(px), vy = _mm256_set1_pd(py), vz = _mm256_set1_pd(pz);
  const __m256d vr2 = _mm256_set1_pd(radius2);
  for (int row = 0; row < 9; ++row) {
    const Index end = ranges[2 * row + 1];
    for (Index t = ranges[2 * row]; t < end; t += 4) {
      const double* q = &pos[3 * static_cast<std::size_t>(t)];
      const __m256d a = _mm256_loadu_pd(q);                   // x0 y0 z0 x1
      const __m256d b = _mm256_loadu_pd(q + 4);               // y1 z1 x2 y2
      const __m256d c = _mm256_loadu_pd(q + 8);               // z2 x3 y3 z3
      const __m256d m1 = _mm256_blend_pd(a, b, 0b1100);       // x0 y0 x2 y2
      const __m256d m2 = _mm256_permute2f128_pd(a, c, 0x21);  // z0 x1 z2 x3
      const __m256d m3 = _mm256_blend_pd(b, c, 0b1100);       // y1 z1 y3 z3
      const __m256d dx = _mm256_sub_pd(_mm256_shuffle_pd(m1, m2, 0b1010), vx);
      const __m256d dy = _mm256_sub_pd(_mm256_shuffle_pd(m1, m3, 0b0101), vy);
      const __m256d dz = _mm256_sub_pd(_mm256_shuffle_pd(m2, m3, 0b1010), vz);
      const __m256d r2 =
          _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)), _mm256_mul_pd(dz, dz));
      const std::size_t left = end - t, from_self = self - t;  // self - t wraps when self < t: no lane
      const unsigned valid = (left >= 4 ? 0xFu : (1u << left) - 1u) & ~(from_self < 4 ? 1u << from_self : 0u);
      const unsigned hits = static_cast<unsigned>(_mm256_movemask_pd(_mm256_cmp_pd(r2, vr2, _CMP_LT_OQ))) & valid;
      const __m128i lanes = _mm_load_si128(reinterpret_cast<const __m128i*>(kHitLanes.lanes[hits]));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm_add_epi32(_mm_set1_epi32(static_cast<int>(t)), lanes));
      out += __builtin_popcount(hits);
    }
  }
  _mm256_zeroupper();  // the code after it is SSE, which dirty upper halves slow down
  return out;
}

bool have_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("popcnt");
  return yes;
}
#endif

std::atomic<bool> scalar_scan_forced{false};

/// Positions past the last, read (and ignored) by a scan's last group of four.
constexpr std::size_t kPositionPadding = 12;

constexpr std::uint64_t kEmptyKey = std::numeric_limits<std::uint64_t>::max();
/// Work is split into fixed chunks (never by thread count), so every result is
/// the same whatever the number of threads; below one chunk everything is serial.
constexpr std::size_t kChunk = 16384;
constexpr int kMaxDigitBits = 11;

std::size_t chunks_of(std::size_t n) {
  return (n + kChunk - 1) / kChunk;
}

template <class Body>
void for_chunks(std::size_t n, const Body& body) {
  const std::size_t chunks = chunks_of(n);
  if (chunks <= 1) {
    if (n != 0) body(std::size_t{0}, std::size_t{0}, n);
    return;
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) body(c, c * kChunk, std::min(n, (c + 1) * kChunk));
  });
}

/// SplitMix64's finaliser: consecutive cell keys land far apart in the table.
std::uint64_t mix(std::uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}

/// Stable LSD radix sort of (keys, values) by key; keys <= max_key. A stable
/// sort has one result, so it is the same for any thread count. The scratch
/// buffers are kept by the caller so that rebuilding every step reuses memory.
void radix_sort(std::vector<std::uint64_t>& keys, std::vector<NeighborGrid::Index>& values, std::uint64_t max_key,
                std::vector<std::uint64_t>& keys_out, std::vector<NeighborGrid::Index>& values_out) {
  const std::size_t n = keys.size();
  const int bits = static_cast<int>(std::bit_width(max_key));
  if (bits == 0 || n < 2) return;
  const int passes = (bits + kMaxDigitBits - 1) / kMaxDigitBits;
  const int digit_bits = (bits + passes - 1) / passes;
  const std::size_t buckets = std::size_t{1} << digit_bits;
  const std::uint64_t digit_mask = buckets - 1;
  const std::size_t chunks = std::max<std::size_t>(1, chunks_of(n));

  keys_out.resize(n);
  values_out.resize(n);
  std::vector<std::size_t> histogram(chunks * buckets);
  for (int pass = 0; pass < passes; ++pass) {
    const int shift = pass * digit_bits;
    std::fill(histogram.begin(), histogram.end(), 0);
    for_chunks(n, [&](std::size_t c, std::size_t begin, std::size_t end) {
      std::size_t* h = &histogram[c * buckets];
      for (std::size_t i = begin; i < end; ++i) ++h[(keys[i] >> shift) & digit_mask];
    });
    // Exclusive prefix in (digit, chunk) order: chunk c's items of digit d go
    // after every smaller digit and after earlier chunks' items of digit d.
    std::size_t running = 0;
    for (std::size_t d = 0; d < buckets; ++d) {
      for (std::size_t c = 0; c < chunks; ++c) {
        const std::size_t count = histogram[c * buckets + d];
        histogram[c * buckets + d] = running;
        running += count;
      }
    }
    for_chunks(n, [&](std::size_t c, std::size_t begin, std::size_t end) {
      std::size_t* next = &histogram[c * buckets];
      for (std::size_t i = begin; i < end; ++i) {
        const std::size_t to = next[(keys[i] >> shift) & digit_mask]++;
        keys_out[to] = keys[i];
        values_out[to] = values[i];
      }
    });
    keys.swap(keys_out);
    values.swap(values_out);
  }
}

struct Bounds {
  std::array<double, 3> lo{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                           std::numeric_limits<double>::infinity()};
  std::array<double, 3> hi{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()};
  bool finite = true;
  void join(const Bounds& o) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], o.lo[k]);
      hi[k] = std::max(hi[k], o.hi[k]);
    }
    finite = finite && o.finite;
  }
};

template <class Coord>
Bounds bounds_of(std::span<const Coord> xyz, std::size_t begin, std::size_t end) {
  Bounds b;
  for (std::size_t i = begin; i < end; ++i) {
    for (int k = 0; k < 3; ++k) {
      const double v = static_cast<double>(xyz[3 * i + k]);
      if (!std::isfinite(v)) b.finite = false;
      b.lo[k] = std::min(b.lo[k], v);
      b.hi[k] = std::max(b.hi[k], v);
    }
  }
  return b;
}

/// The checked number of particles in N*3 coordinates for a search of `radius`.
template <class Coord>
std::size_t checked_count(std::span<const Coord> xyz, double radius) {
  if (!(radius > 0.0) || !std::isfinite(radius)) {
    throw std::invalid_argument("neighbour search radius must be positive and finite, got " + std::to_string(radius));
  }
  if (xyz.size() % 3 != 0) {
    throw std::invalid_argument("neighbour search: " + std::to_string(xyz.size()) +
                                " coordinates is not a whole number of xyz triples");
  }
  const std::size_t n = xyz.size() / 3;
  if (n >= NeighborGrid::kNone) {
    throw std::invalid_argument("neighbour search: " + std::to_string(n) + " particles, at most " +
                                std::to_string(NeighborGrid::kNone - 1) + " supported");
  }
  return n;
}

/// The bounding box of n particles; throws naming the first non-finite coordinate.
template <class Coord>
Bounds checked_bounds(std::span<const Coord> xyz, std::size_t n) {
  // Min and max are exact and order-independent, so any split gives the same box.
  Bounds box = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, n, kChunk), Bounds{},
      [&](const tbb::blocked_range<std::size_t>& r, Bounds b) {
        b.join(bounds_of(xyz, r.begin(), r.end()));
        return b;
      },
      [](Bounds a, const Bounds& b) {
        a.join(b);
        return a;
      });
  if (!box.finite) {
    for (std::size_t i = 0; i < 3 * n; ++i) {
      if (!std::isfinite(static_cast<double>(xyz[i]))) {
        throw std::invalid_argument("neighbour search: particle " + std::to_string(i / 3) + " has a non-finite " +
                                    "xyz"[i % 3] + " coordinate");
      }
    }
  }
  return box;
}

using ListBlock = NeighborGrid::ListScratch::Block;

/// Makes room for `size` entries in a list block (a scan writes past its hits): grows by doubling,
/// keeping what it holds; uninitialised (zeroing it cost as much as the scan's stores). Returns its data.
[[gnu::noinline]] void grow(ListBlock& out, std::size_t size, std::size_t at_least) {
  const std::size_t capacity = std::max({size, 2 * out.capacity, at_least});
  std::unique_ptr<NeighborGrid::Index[]> data(new NeighborGrid::Index[capacity]);
  std::copy(out.data.get(), out.data.get() + out.size, data.get());
  out.data = std::move(data);
  out.capacity = capacity;
}
inline NeighborGrid::Index* make_room(ListBlock& out, std::size_t size, std::size_t at_least) {
  if (size > out.capacity) grow(out, size, at_least);  // rare: the buffers are kept
  return out.data.get();
}

/// Lists of the items [0, n) gathered in fixed blocks of `block` items (in parallel), then laid out
/// in item order: body(begin, end, out, counts) appends the lists of items [begin, end) to out (its
/// size is how much it holds) and stores each one's length at counts[item + 1]. Fills offsets (n + 1
/// entries) and indices. The blocks' buffers are the caller's scratch when given (kept across calls:
/// fresh ones are fresh pages, a fault each 4 KiB, at every query).
template <class Body>
void gather_lists(std::size_t n, std::size_t block, const Body& body, std::vector<NeighborGrid::Index>& offsets,
                  std::vector<NeighborGrid::Index>& indices, NeighborGrid::ListScratch* scratch) {
  using Index = NeighborGrid::Index;
  offsets.assign(n + 1, 0);
  indices.clear();
  if (n == 0) return;
  const std::size_t blocks = (n + block - 1) / block;
  NeighborGrid::ListScratch own;
  std::vector<ListBlock>& local = (scratch ? *scratch : own).blocks;
  if (local.size() < blocks) local.resize(blocks);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      local[b].size = 0;
      body(b * block, std::min(n, (b + 1) * block), local[b], offsets.data());
    }
  });
  std::uint64_t total = 0;
  for (std::size_t i = 1; i <= n; ++i) {
    total += offsets[i];
    if (total > NeighborGrid::kNone) {
      throw std::length_error("neighbour search: more than " + std::to_string(NeighborGrid::kNone) +
                              " neighbour pairs; use for_each_neighbor instead of a list of all");
    }
    offsets[i] = static_cast<Index>(total);
  }
  indices.resize(static_cast<std::size_t>(total));
  // Each block's lists are those of consecutive items: one contiguous copy per block.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      std::copy(local[b].data.get(), local[b].data.get() + local[b].size, indices.begin() + offsets[b * block]);
    }
  });
}

}  // namespace

const NeighborGrid::Ranges NeighborGrid::kNoRanges{};

template <class Coord>
void NeighborGrid::build_impl(std::span<const Coord> xyz, double radius) {
  near_ready_ = false;
  near_keys_.clear();
  near_cells_.clear();
  near_ranges_.clear();
  near_dense_.clear();
  const std::size_t n = checked_count(xyz, radius);
  const Bounds box = checked_bounds(xyz, n);
  n_ = n;
  radius_ = radius;
  radius2_ = radius * radius;
  if (n == 0) {
    clear_cells();
    return;
  }
  const double total_cells = size_cells(box.lo, box.hi, radius);
  sort_by_cell(xyz, total_cells);
  find_occupied_cells();
  build_cell_table();
  build_cell_ranges();
}

void NeighborGrid::clear_cells() {
  sorted_pos_.clear();
  sorted_index_.clear();
  slot_of_.clear();
  slot_cell_.clear();
  cell_keys_.clear();
  cell_start_.assign(1, 0);
  cell_ranges_.clear();
  table_keys_.assign(1, kEmptyKey);
  table_cells_.assign(1, kNone);
  table_mask_ = 0;
  dims_ = {0, 0, 0};
}

double NeighborGrid::size_cells(const std::array<double, 3>& lo, const std::array<double, 3>& hi, double radius) {
  // A cell a hair wider than the radius: (x - lower) * inv_cell carries a rounding
  // error of a few ulps of the box's extent in cells, and this margin keeps any pair
  // closer than the radius in adjacent cells despite it.
  double extent = 0.0;
  for (int k = 0; k < 3; ++k) extent = std::max(extent, hi[k] - lo[k]);
  const double eps = std::numeric_limits<double>::epsilon();
  const double cell = radius * (1.0 + 8.0 * eps * (2.0 + extent / radius));
  inv_cell_ = 1.0 / cell;
  lower_ = lo;
  double total_cells = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double cells = std::floor((hi[k] - lo[k]) * inv_cell_) + 1.0;
    total_cells *= cells;
    dims_[k] = static_cast<std::int64_t>(std::min(cells, 9.0e18));
  }
  if (total_cells >= 9.0e18) {
    throw std::invalid_argument("neighbour search: the particles' bounding box spans " + std::to_string(total_cells) +
                                " cells of the search radius " + std::to_string(radius) +
                                ", more than can be keyed (2^63); the cloud is too spread out for this radius");
  }
  return total_cells;
}

template <class Coord>
void NeighborGrid::sort_by_cell(std::span<const Coord> xyz, double total_cells) {
  const std::size_t n = n_;
  const std::uint64_t nx = static_cast<std::uint64_t>(dims_[0]);
  const std::uint64_t nxy = nx * static_cast<std::uint64_t>(dims_[1]);
  // Cell key of every particle (row-major: x fastest).
  std::vector<std::uint64_t>& keys = keys_;
  std::vector<Index>& order = sorted_index_;
  keys.resize(n);
  order.resize(n);
  for_chunks(n, [&](std::size_t, std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      std::uint64_t c[3];
      for (int k = 0; k < 3; ++k) {
        const double t = std::floor((static_cast<double>(xyz[3 * i + k]) - lower_[k]) * inv_cell_);
        c[k] = static_cast<std::uint64_t>(std::clamp<double>(t, 0.0, static_cast<double>(dims_[k] - 1)));
      }
      keys[i] = c[0] + nx * c[1] + nxy * c[2];
      order[i] = static_cast<Index>(i);
    }
  });
  radix_sort(keys, order, static_cast<std::uint64_t>(total_cells) - 1, key_scratch_, index_scratch_);

  // Positions in grid order, and the inverse permutation.
  sorted_pos_.resize(3 * n + kPositionPadding);  // the padding's values are never used
  slot_of_.resize(n);
  for_chunks(n, [&](std::size_t, std::size_t begin, std::size_t end) {
    for (std::size_t s = begin; s < end; ++s) {
      const std::size_t i = sorted_index_[s];
      for (int k = 0; k < 3; ++k) sorted_pos_[3 * s + k] = static_cast<double>(xyz[3 * i + k]);
      slot_of_[i] = static_cast<Index>(s);
    }
  });
}

void NeighborGrid::find_occupied_cells() {
  // Occupied cells: runs of equal keys.
  const std::size_t n = n_;
  const std::vector<std::uint64_t>& keys = keys_;
  cell_keys_.clear();
  cell_start_.clear();
  slot_cell_.resize(n);
  for (std::size_t s = 0; s < n; ++s) {
    if (s == 0 || keys[s] != keys[s - 1]) {
      cell_keys_.push_back(keys[s]);
      cell_start_.push_back(static_cast<Index>(s));
    }
    slot_cell_[s] = static_cast<Index>(cell_keys_.size() - 1);
  }
  cell_start_.push_back(static_cast<Index>(n));
}

void NeighborGrid::build_cell_table() {
  // Hash table of occupied cells, load factor <= 1/2, linear probing.
  const std::size_t cells = cell_keys_.size();
  const std::size_t capacity = std::bit_ceil(std::max<std::size_t>(2 * cells, 16));
  table_mask_ = capacity - 1;
  table_keys_.assign(capacity, kEmptyKey);
  table_cells_.assign(capacity, kNone);
  for (std::size_t c = 0; c < cells; ++c) {
    std::uint64_t b = mix(cell_keys_[c]) & table_mask_;
    while (table_keys_[b] != kEmptyKey) b = (b + 1) & table_mask_;
    table_keys_[b] = cell_keys_[c];
    table_cells_[b] = static_cast<Index>(c);
  }
}

void NeighborGrid::build_cell_ranges() {
  const std::size_t cells = cell_keys_.size();
  cell_ranges_.resize(18 * cells);
  constexpr std::size_t kCellChunk = 2048;
  if (cells <= kCellChunk) {
    cell_ranges_of(0, cells);
  } else {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, (cells + kCellChunk - 1) / kCellChunk, 1),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t b = r.begin(); b != r.end(); ++b) {
                          cell_ranges_of(b * kCellChunk, std::min(cells, (b + 1) * kCellChunk));
                        }
                      });
  }
}

void NeighborGrid::cell_ranges_of(std::size_t begin, std::size_t end) {
  // For each cell, its 9 rows of (up to) 3 cells along x as slot ranges. Cells
  // are visited in key order, so for each of the 9 row offsets the wanted keys
  // only grow: one forward-moving cursor per offset finds them, no hashing.
  const std::size_t cells = cell_keys_.size();
  const std::int64_t sx = dims_[0];
  const std::int64_t sxy = dims_[0] * dims_[1];
  std::array<std::size_t, 9> cursor;
  for (int row = 0; row < 9; ++row) {
    const std::int64_t offset = (row % 3 - 1) * sx + (row / 3 - 1) * sxy;
    const std::int64_t first = static_cast<std::int64_t>(cell_keys_[begin]) + offset - 1;
    cursor[row] =
        static_cast<std::size_t>(std::lower_bound(cell_keys_.begin(), cell_keys_.end(),
                                                  static_cast<std::uint64_t>(std::max<std::int64_t>(first, 0))) -
                                 cell_keys_.begin());
  }
  for (std::size_t c = begin; c < end; ++c) {
    const std::int64_t key = static_cast<std::int64_t>(cell_keys_[c]);
    const std::int64_t x = key % sx;
    const std::int64_t y = (key / sx) % dims_[1];
    const std::int64_t z = key / sxy;
    Index* out = &cell_ranges_[18 * c];
    for (int row = 0; row < 9; ++row) {
      const int dy = row % 3 - 1;
      const int dz = row / 3 - 1;
      out[2 * row] = out[2 * row + 1] = 0;
      if (y + dy < 0 || y + dy >= dims_[1] || z + dz < 0 || z + dz >= dims_[2]) continue;
      const std::int64_t middle = key + dy * sx + dz * sxy;
      const auto lo = static_cast<std::uint64_t>(middle - (x > 0 ? 1 : 0));
      const auto hi = static_cast<std::uint64_t>(middle + (x + 1 < sx ? 1 : 0));
      std::size_t& p = cursor[row];
      while (p < cells && cell_keys_[p] < lo) ++p;
      std::size_t q = p;
      while (q < cells && cell_keys_[q] <= hi) ++q;
      if (q > p) {
        // Cells of one row are consecutive keys, hence consecutive slots.
        out[2 * row] = cell_start_[p];
        out[2 * row + 1] = cell_start_[q];
      }
    }
  }
}

NeighborGrid::Index* NeighborGrid::scan_slots_into(const Index* ranges, double px, double py, double pz,
                                                    std::size_t self, Index* out) const {
#ifdef SPILLWAY_GRID_AVX2
  if (have_avx2() && !scalar_scan_forced.load(std::memory_order_relaxed)) return scan_rows_avx2(sorted_pos_.data(), ranges, px, py, pz, self, radius2_, out);
#endif
  return scan_rows_scalar(sorted_pos_.data(), ranges, px, py, pz, self, radius2_, out);
}

void NeighborGrid::force_scalar_scan([[maybe_unused]] bool on) {
#ifdef SPILLWAY_GRID_AVX2
  scalar_scan_forced.store(on, std::memory_order_relaxed);
#endif
}

void NeighborGrid::build(std::span<const double> xyz, double radius) {
  build_impl(xyz, radius);
}
void NeighborGrid::build(std::span<const float> xyz, double radius) {
  build_impl(xyz, radius);
}

void NeighborGrid::cell_range(std::uint64_t key, Index& begin, Index& end) const {
  std::uint64_t b = mix(key) & table_mask_;
  while (true) {
    const std::uint64_t k = table_keys_[b];
    if (k == key) {
      const Index c = table_cells_[b];
      begin = cell_start_[c];
      end = cell_start_[c + 1];
      return;
    }
    if (k == kEmptyKey) {
      begin = end = 0;
      return;
    }
    b = (b + 1) & table_mask_;
  }
}

void NeighborGrid::point_ranges(const std::array<double, 3>& point, Ranges& ranges) const {
  // Cell coordinates in double: a point far outside the box must not overflow an integer.
  std::array<double, 3> c;
  for (int k = 0; k < 3; ++k) c[k] = std::floor((point[k] - lower_[k]) * inv_cell_);
  cell_ranges_around(c, ranges);
}

void NeighborGrid::cell_ranges_around(const std::array<double, 3>& c, Ranges& ranges) const {
  ranges.fill(0);
  const auto inside = [&](double v, int k) { return v >= 0.0 && v < static_cast<double>(dims_[k]); };
  const std::uint64_t nx = static_cast<std::uint64_t>(dims_[0]);
  const std::uint64_t nxy = nx * static_cast<std::uint64_t>(dims_[1]);
  int row = 0;
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy, ++row) {
      const double y = c[1] + dy;
      const double z = c[2] + dz;
      if (!inside(y, 1) || !inside(z, 2)) continue;
      const std::uint64_t base = nx * static_cast<std::uint64_t>(y) + nxy * static_cast<std::uint64_t>(z);
      Index first = 0, last = 0;
      bool found = false;
      for (int dx = -1; dx <= 1; ++dx) {
        const double x = c[0] + dx;
        if (!inside(x, 0)) continue;
        Index b = 0, e = 0;
        cell_range(base + static_cast<std::uint64_t>(x), b, e);
        if (b == e) continue;
        // Cells of one row are consecutive keys, hence consecutive in the sorted order.
        if (!found) first = b;
        last = e;
        found = true;
      }
      if (found) {
        ranges[2 * row] = first;
        ranges[2 * row + 1] = last;
      }
    }
  }
}

void NeighborGrid::find_all(std::vector<Index>& offsets, std::vector<Index>& indices) const {
  offsets.assign(n_ + 1, 0);
  indices.clear();
  if (n_ == 0) return;
  // Queried in grid order (fixed blocks of slots, each gathering its lists
  // locally), which keeps the scans in cache even when the particle order is
  // random; then each list is moved to its particle's place.
  constexpr std::size_t kBlock = 2048;
  const std::size_t blocks = (n_ + kBlock - 1) / kBlock;
  std::vector<std::vector<Index>> local(blocks);
  std::vector<Index> local_start(n_ + blocks);  // per block: its slots' starts, then its end
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      std::vector<Index>& out = local[b];
      const std::size_t begin = b * kBlock;
      const std::size_t end = std::min(n_, begin + kBlock);
      Index* starts = &local_start[begin + b];
      for (std::size_t s = begin; s < end; ++s) {
        const std::size_t start = out.size();
        starts[s - begin] = static_cast<Index>(start);
        for_each_neighbor_of_slot(s, [&](Index j) { out.push_back(j); });
        std::sort(out.begin() + static_cast<std::ptrdiff_t>(start), out.end());
        offsets[sorted_index_[s] + 1] = static_cast<Index>(out.size() - start);
      }
      starts[end - begin] = static_cast<Index>(out.size());
    }
  });
  std::uint64_t total = 0;
  for (std::size_t i = 1; i <= n_; ++i) {
    total += offsets[i];
    if (total > kNone) {
      throw std::length_error("neighbour search: more than " + std::to_string(kNone) +
                              " neighbour pairs; use for_each_neighbor instead of find_all");
    }
    offsets[i] = static_cast<Index>(total);
  }
  indices.resize(static_cast<std::size_t>(total));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t b = r.begin(); b != r.end(); ++b) {
      const std::size_t begin = b * kBlock;
      const std::size_t end = std::min(n_, begin + kBlock);
      const Index* starts = &local_start[begin + b];
      for (std::size_t s = begin; s < end; ++s) {
        const auto from = local[b].begin() + starts[s - begin];
        const auto to = local[b].begin() + starts[s - begin + 1];
        std::copy(from, to, indices.begin() + offsets[sorted_index_[s]]);
      }
    }
  });
}

void NeighborGrid::find_all_by_slot(std::vector<Index>& offsets, std::vector<Index>& slots,
                                    ListScratch* scratch) const {
  // The row ranges ascend and a scan visits each in slot order, so every list comes out sorted.
  constexpr std::size_t kBlock = 2048;
  gather_lists(
      n_, kBlock,
      [&](std::size_t begin, std::size_t end, ListBlock& out, Index* counts) {
        for (std::size_t s = begin; s < end; ++s) {
          const Index* ranges = cell_ranges_.data() + 18 * static_cast<std::size_t>(slot_cell_[s]);
          // Room for SPH's ~30-60 neighbours a particle up front: growing copies the block.
          Index* const data = make_room(out, out.size + candidates(ranges) + kScanSlack, 64 * kBlock);
          const double* p = &sorted_pos_[3 * s];
          const std::size_t after = scan_slots_into(ranges, p[0], p[1], p[2], s, data + out.size) - data;
          counts[s + 1] = static_cast<Index>(after - out.size);
          out.size = after;
        }
      },
      offsets, slots, scratch);
}

void NeighborGrid::find_all_of_points(std::span<const double> xyz, std::vector<Index>& offsets,
                                      std::vector<Index>& indices, ListScratch* scratch) const {
  const std::size_t m = xyz.size() / 3;
  if (n_ == 0) {
    offsets.assign(m + 1, 0);
    indices.clear();
    return;
  }
  constexpr std::size_t kBlock = 1024;
  gather_lists(
      m, kBlock,
      [&](std::size_t begin, std::size_t end, ListBlock& out, Index* counts) {
        Ranges around;
        // Points in cell order (the solver's particles) come in runs of one cell: its ranges are
        // looked up once a run.
        std::array<double, 3> last_c{std::nan(""), 0.0, 0.0};
        const Index* ranges = nullptr;
        for (std::size_t q = begin; q < end; ++q) {
          const double* p = &xyz[3 * q];
          std::array<double, 3> c;  // as point_ranges computes it
          for (int k = 0; k < 3; ++k) c[k] = std::floor((p[k] - lower_[k]) * inv_cell_);
          if (c != last_c) {
            last_c = c;
            ranges = prepared_ranges(c);
            if (ranges == nullptr) {
              cell_ranges_around(c, around);  // 27 lookups: not prepared, or outside the box
              ranges = around.data();
            }
          }
          if (ranges == kNoRanges.data()) continue;  // no neighbours: counts[q + 1] stays 0
          Index* const first = make_room(out, out.size + candidates(ranges) + kScanSlack, 64 * kBlock) + out.size;
          Index* const last = scan_slots_into(ranges, p[0], p[1], p[2], kNoSlot, first);
          for (Index* t = first; t != last; ++t) *t = sorted_index_[*t];
          counts[q + 1] = static_cast<Index>(last - first);
          out.size += static_cast<std::size_t>(last - first);
        }
      },
      offsets, indices, scratch);
}

void NeighborGrid::prepare_point_queries() {
  near_ready_ = false;
  if (n_ == 0) return;
  // Every in-box cell within one cell of an occupied one, sorted and unique (a grid's cells are few
  // against its particles, and this runs once).
  const std::int64_t sx = dims_[0], sy = dims_[1], sz = dims_[2];
  std::vector<std::uint64_t> keys;
  keys.reserve(27 * cell_keys_.size());
  for (const std::uint64_t key : cell_keys_) {
    const std::int64_t k = static_cast<std::int64_t>(key);
    const std::int64_t x = k % sx, y = (k / sx) % sy, z = k / (sx * sy);
    for (std::int64_t dz = -1; dz <= 1; ++dz)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dx = -1; dx <= 1; ++dx) {
          if (x + dx < 0 || x + dx >= sx || y + dy < 0 || y + dy >= sy || z + dz < 0 || z + dz >= sz) continue;
          keys.push_back(static_cast<std::uint64_t>(k + dx + sx * (dy + sy * dz)));
        }
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  // The table holds an index into the dense ranges, so that its slack costs 12 bytes a slot, not 80.
  const std::size_t capacity = std::bit_ceil(std::max<std::size_t>(2 * keys.size(), 16));
  near_mask_ = capacity - 1;
  near_keys_.assign(capacity, kEmptyKey);
  near_cells_.assign(capacity, kNone);
  for (std::size_t c = 0; c < keys.size(); ++c) {
    std::uint64_t b = mix(keys[c]) & near_mask_;
    while (near_keys_[b] != kEmptyKey) b = (b + 1) & near_mask_;
    near_keys_[b] = keys[c];
    near_cells_[b] = static_cast<Index>(c);
  }
  // Where the box has few cells against these (static walls: a box around a shell), a dense table
  // from every cell key to its place as well: a point's lookup is one read of a small array, not a
  // probe of the larger hash table (which missed the cache for most points).
  const std::uint64_t box_cells = static_cast<std::uint64_t>(sx) * static_cast<std::uint64_t>(sy) *
                                  static_cast<std::uint64_t>(sz);
  near_dense_.clear();
  if (box_cells <= 4 * static_cast<std::uint64_t>(keys.size()) + 65536) {
    near_dense_.assign(static_cast<std::size_t>(box_cells), kNone);
    for (std::size_t c = 0; c < keys.size(); ++c) near_dense_[keys[c]] = static_cast<Index>(c);
  }
  // The ranges of each cell, as a point query computes them (in parallel: each cell is its own).
  near_ranges_.assign(18 * keys.size(), 0);
  const std::uint64_t ux = static_cast<std::uint64_t>(sx), uy = static_cast<std::uint64_t>(sy);
  const tbb::blocked_range<std::size_t> all(0, keys.size(), 1024);
  tbb::parallel_for(all, [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t c = r.begin(); c != r.end(); ++c) {
      const std::uint64_t key = keys[c];
      const std::array<double, 3> cell{static_cast<double>(key % ux), static_cast<double>((key / ux) % uy),
                                       static_cast<double>(key / (ux * uy))};
      Ranges ranges;
      cell_ranges_around(cell, ranges);
      std::copy(ranges.begin(), ranges.end(), near_ranges_.begin() + static_cast<std::ptrdiff_t>(18 * c));
    }
  });
  near_ready_ = true;
}

const NeighborGrid::Index* NeighborGrid::prepared_ranges(const std::array<double, 3>& c) const {
  if (!near_ready_) return nullptr;
  for (int k = 0; k < 3; ++k) {
    if (!(c[k] >= 0.0 && c[k] < static_cast<double>(dims_[k]))) return nullptr;
  }
  const std::uint64_t nx = static_cast<std::uint64_t>(dims_[0]);
  const std::uint64_t key = static_cast<std::uint64_t>(c[0]) +
                            nx * (static_cast<std::uint64_t>(c[1]) + static_cast<std::uint64_t>(dims_[1]) *
                                                                         static_cast<std::uint64_t>(c[2]));
  if (!near_dense_.empty()) {
    const Index place = near_dense_[key];
    return place == kNone ? kNoRanges.data() : &near_ranges_[18 * static_cast<std::size_t>(place)];
  }
  for (std::uint64_t b = mix(key) & near_mask_;; b = (b + 1) & near_mask_) {
    if (near_keys_[b] == key) return &near_ranges_[18 * static_cast<std::size_t>(near_cells_[b])];
    if (near_keys_[b] == kEmptyKey) return kNoRanges.data();
  }
}

}  // namespace spillway::sph
