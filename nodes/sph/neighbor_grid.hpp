// Fixed-radius neighbour search on a uniform grid with compact cell storage.
//
// build() sorts the particles by grid cell (cell size = search radius) with a
// parallel, stable LSD radix sort (a counting sort per digit) on a row-major
// cell key, and keeps a copy of the positions in that sorted order. Only
// occupied cells are stored: a sorted list of their keys, and an
// open-addressing hash table (capacity 2-4x the occupied cells) that finds the
// cell of any point. Memory is O(N) whatever the domain size: a cloud at 1e5 m,
// or one spread over kilometres, costs no more than one at the origin.
//
// Rows of three cells along x have consecutive keys, so their particles are
// contiguous in the sorted order: a particle's query scans 9 contiguous slot
// ranges, precomputed per cell at build time (a merge-like walk over the sorted
// cell keys, no hashing), not 27 cells. (Half-radius cells, 125 around a
// particle, test 42% fewer candidates, but building their 25 row ranges per cell
// cost more than that saved: measured slower on SPH lattices, not kept.)
//
// Complexity: build O(N) (radix passes over the key bits: 2 up to ~4M cells in
// the bounding box, 3 up to ~8.6e9) plus O(C) for C occupied cells; a query
// O(k) for the k candidates in the 27 surrounding cells (k ~ 6.4x the
// neighbours for a uniform cloud: 27 h^3 against 4/3 pi h^3).
//
// Performance: queries are bound by memory access. Reordering the particle
// arrays by sorted_order() every step (or every few) keeps the scans in cache:
// for 1M particles that made queries ~3-4x faster than a random order. The SPH
// solver keeps its particles in that order and takes its lists from
// find_all_by_slot (sorted as found: no per-list sort, no scattered writes), and
// its fluid-boundary lists from find_all_of_points on a prepared boundary grid. The lists' scans
// store every candidate and move the cursor on a hit (no branch on the distance test, which about
// one candidate in six passes: on a flowing cloud that branch was mispredicted often enough to cost
// more than the arithmetic), into block buffers a caller keeps across steps (ListScratch).
//
// Determinism: the sorted order, the cells and every neighbour list depend only
// on the positions and the radius, never on the thread count or scheduling.
// for_each_neighbor visits neighbours in grid order (by cell, then particle
// index); find_all returns each list sorted by particle index.
//
// Coordinates: positions are taken as doubles, or as float offsets from a
// common origin (the Particles storage); distances are computed in double from
// the given coordinates, so a cloud 1e5 m from the origin is searched as
// precisely as one at the origin. Cell coordinates are taken relative to the
// cloud's bounding box, with a cell a few ulps wider than the radius so that
// rounding can never put a pair closer than the radius two cells apart.
// An Eigen::Vector3d array passes as std::span<const double>(v.data()->data(), 3 * v.size()).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <type_traits>
#include <vector>

namespace spillway::sph {

class NeighborGrid {
 public:
  /// Index of a particle (the position in the arrays given to build()).
  using Index = std::uint32_t;
  static constexpr Index kNone = std::numeric_limits<Index>::max();
  /// The row ranges around a cell: 9 rows x [begin, end) of slots.
  using Ranges = std::array<Index, 18>;
  /// The buffers find_all_by_slot and find_all_of_points gather their lists in, for a caller that
  /// queries at every time step to keep (one per concurrent query): fresh ones cost a page fault per
  /// 4 KiB each time. Without one, a query allocates its own.
  struct ListScratch {
    struct Block {
      std::unique_ptr<Index[]> data;
      std::size_t size = 0, capacity = 0;
    };
    std::vector<Block> blocks;
  };

  /// Builds from N*3 interleaved xyz doubles. Throws std::invalid_argument on a
  /// radius that is not positive and finite, a non-finite coordinate (naming the
  /// particle), more than 2^32-2 particles, or a cloud so large against the radius
  /// (> 2^63 cells in its bounding box) that cells cannot be keyed.
  void build(std::span<const double> xyz, double radius);
  /// Builds from N*3 interleaved float offsets from any common origin (e.g. Particles::positions()).
  void build(std::span<const float> xyz, double radius);

  std::size_t size() const { return n_; }
  double radius() const { return radius_; }
  /// Occupied cells.
  std::size_t cell_count() const { return cell_keys_.size(); }

  /// The particles in grid order (sorted by cell, then index): reordering particle
  /// arrays by it makes neighbours neighbours in memory as well.
  std::span<const Index> sorted_order() const { return sorted_index_; }

  /// Calls f(j, r2) — or f(j) — for every particle j != i with |x_i - x_j|^2 < radius^2,
  /// r2 = |x_i - x_j|^2 in double. Coincident particles (r2 = 0) are neighbours.
  /// Pairs at exactly the radius are left out: every compact kernel is 0 there.
  /// Thread-safe (const): call it from a parallel loop over i.
  template <class F>
  void for_each_neighbor(std::size_t i, F&& f) const {
    for_each_neighbor_of_slot(slot_of_[i], f);
  }

  /// As for_each_neighbor, around any point in the coordinates given to build()
  /// (for float input: the same offsets); every particle within the radius counts.
  template <class F>
  void for_each_neighbor_of_point(const std::array<double, 3>& point, F&& f) const {
    if (n_ == 0) return;
    Ranges ranges;
    point_ranges(point, ranges);
    scan(ranges.data(), point[0], point[1], point[2], kNoSlot, f);
  }

  /// All neighbour lists at once (in parallel): the neighbours of i are
  /// indices[offsets[i] .. offsets[i+1]), sorted by index; offsets has N+1 entries.
  /// Throws std::length_error past 2^32-1 neighbour pairs in all.
  void find_all(std::vector<Index>& offsets, std::vector<Index>& indices) const;

  /// As find_all, in grid order: the neighbours of the particle at slot s (sorted_order()[s]) are
  /// the slots slots[offsets[s] .. offsets[s+1]), ascending. For a caller that keeps its particle
  /// arrays in sorted_order(), slots are indices: the lists come out sorted, with no sort and no
  /// scattered writes (a cloud given in grid order gets find_all's lists, faster).
  void find_all_by_slot(std::vector<Index>& offsets, std::vector<Index>& slots, ListScratch* scratch = nullptr) const;

  /// The neighbours in this grid of each of M query points (M*3 xyz in this grid's coordinates):
  /// those of point q are indices[offsets[q] .. offsets[q+1]), in grid order, as
  /// for_each_neighbor_of_point gives them. In parallel over fixed blocks of points; after
  /// prepare_point_queries, one hash lookup a point. Throws std::length_error past 2^32-1 pairs.
  void find_all_of_points(std::span<const double> xyz, std::vector<Index>& offsets, std::vector<Index>& indices,
                          ListScratch* scratch = nullptr) const;

  /// For a grid built once and queried many times (static walls): precomputes the row ranges of
  /// every cell within one cell of an occupied one, empty cells included, so that find_all_of_points
  /// finds a point's ranges with one hash lookup instead of 27 (a point in no such cell has no
  /// neighbours). Same lists, same order. Undone by the next build().
  void prepare_point_queries();
  /// Tests: the batched scans' scalar form even where the CPU has AVX2 (both give the same lists; on
  /// a CPU without AVX2 the scalar form runs anyway). Process-wide; off by default.
  static void force_scalar_scan(bool on);

 private:
  static constexpr std::size_t kNoSlot = std::numeric_limits<std::size_t>::max();

  template <class Coord>
  void build_impl(std::span<const Coord> xyz, double radius);
  // The steps of build_impl, in order.
  /// The empty grid (no particles).
  void clear_cells();
  /// Cell size, corner and cells per axis for the box [lo, hi]; returns the cells in the box.
  double size_cells(const std::array<double, 3>& lo, const std::array<double, 3>& hi, double radius);
  /// Keys every particle by its cell and radix-sorts them: sorted_index_, sorted_pos_, slot_of_.
  template <class Coord>
  void sort_by_cell(std::span<const Coord> xyz, double total_cells);
  /// The runs of equal keys: cell_keys_, cell_start_, slot_cell_.
  void find_occupied_cells();
  /// The hash table from cell key to occupied cell.
  void build_cell_table();
  /// cell_ranges_ of every occupied cell (in parallel blocks of cells).
  void build_cell_ranges();
  /// cell_ranges_ of the occupied cells [begin, end).
  void cell_ranges_of(std::size_t begin, std::size_t end);
  void point_ranges(const std::array<double, 3>& point, Ranges& ranges) const;
  /// The 9 rows x [begin, end) of slots around integer cell coordinates c (given as doubles).
  void cell_ranges_around(const std::array<double, 3>& c, Ranges& ranges) const;
  /// [begin, end) of the sorted slots of a cell key; begin == end when empty.
  void cell_range(std::uint64_t key, Index& begin, Index& end) const;
  /// After prepare_point_queries: the 9 row ranges around cell c, or kNoRanges when no occupied cell
  /// is within one cell of it; nullptr when c lies outside the box (or the grid is not prepared).
  const Index* prepared_ranges(const std::array<double, 3>& c) const;
  static const Ranges kNoRanges;

  /// for_each_neighbor for the particle at a slot of the grid order.
  template <class F>
  void for_each_neighbor_of_slot(std::size_t s, F&& f) const {
    const double* p = &sorted_pos_[3 * s];
    scan(cell_ranges_.data() + 18 * static_cast<std::size_t>(slot_cell_[s]), p[0], p[1], p[2], s, f);
  }

  template <class F>
  void scan(const Index* ranges, double px, double py, double pz, std::size_t self, F& f) const {
    scan_slots(ranges, px, py, pz, self, [&](Index t, double r2) {
      if constexpr (std::is_invocable_v<F&, Index, double>) {
        f(sorted_index_[t], r2);
      } else {
        f(sorted_index_[t]);
      }
    });
  }

  /// Calls f(t, r2) for every slot t != self within the radius in the 9 row ranges, in slot order.
  template <class F>
  void scan_slots(const Index* ranges, double px, double py, double pz, std::size_t self, const F& f) const {
    for (int row = 0; row < 9; ++row) {
      const Index begin = ranges[2 * row];
      const Index end = ranges[2 * row + 1];
      for (Index t = begin; t < end; ++t) {
        if (t == self) continue;
        const double* q = &sorted_pos_[3 * static_cast<std::size_t>(t)];
        const double dx = q[0] - px;
        const double dy = q[1] - py;
        const double dz = q[2] - pz;
        const double r2 = dx * dx + dy * dy + dz * dz;
        if (r2 < radius2_) f(t, r2);
      }
    }
  }

  /// The candidates in the 9 row ranges: with kScanSlack, room enough for scan_slots_into's output.
  static std::size_t candidates(const Index* ranges) {
    std::size_t count = 0;
    for (int row = 0; row < 9; ++row) count += ranges[2 * row + 1] - ranges[2 * row];
    return count;
  }

  /// As scan_slots, writing the slots to out (room for candidates(ranges) + kScanSlack) and returning
  /// the end of what it wrote. No branch per candidate: a store at every one, and the cursor moves on a
  /// hit. About one candidate in six is a hit, so the branch of the test was mispredicted often enough
  /// to cost more than the test itself. Where the CPU has AVX2, four candidates at a time over all nine
  /// rows (the same distances, the same test: the same slots, in the same order).
  Index* scan_slots_into(const Index* ranges, double px, double py, double pz, std::size_t self, Index* out) const;

  /// Room a list needs past its candidates: scan_slots_into stores four slots at a time.
  static constexpr std::size_t kScanSlack = 4;

  std::size_t n_ = 0;
  double radius_ = 0.0;
  double radius2_ = 0.0;
  double inv_cell_ = 0.0;
  std::array<double, 3> lower_{0.0, 0.0, 0.0};  ///< bounding-box corner: cell (0,0,0) starts here
  std::array<std::int64_t, 3> dims_{0, 0, 0};   ///< cells per axis in the bounding box

  std::vector<double> sorted_pos_;         ///< xyz in grid order, then a few zeros (a scan reads past the last)
  std::vector<Index> sorted_index_;        ///< slot -> particle
  std::vector<Index> slot_of_;             ///< particle -> slot
  std::vector<Index> slot_cell_;           ///< slot -> occupied cell
  std::vector<std::uint64_t> cell_keys_;   ///< occupied cells, ascending
  std::vector<Index> cell_start_;          ///< cell -> first slot; C+1 entries
  std::vector<Index> cell_ranges_;         ///< cell -> 9 rows x [begin, end) of slots
  std::vector<std::uint64_t> table_keys_;  ///< hash table: cell key or kEmptyKey
  std::vector<Index> table_cells_;         ///< hash table: occupied cell index
  std::uint64_t table_mask_ = 0;
  // prepare_point_queries: a hash table from cell key to its 9 row ranges, for cells near occupied ones.
  std::vector<std::uint64_t> near_keys_;   ///< cell key or kEmptyKey
  std::vector<Index> near_cells_;          ///< table slot -> its cell's place in near_ranges_
  std::vector<Index> near_ranges_;         ///< 18 per cell, dense
  std::uint64_t near_mask_ = 0;
  std::vector<Index> near_dense_;          ///< when the box's cells are few: cell key -> place in near_ranges_ or kNone
  bool near_ready_ = false;

  // Build scratch, kept so that a rebuild every time step reuses its memory.
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint64_t> key_scratch_;
  std::vector<Index> index_scratch_;
};

}  // namespace spillway::sph
