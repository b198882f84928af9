// Exact linear assignment (minimum-cost bipartite matching) of a dense cost matrix.
//
// solve_assignment() finds, for a rows x cols matrix with rows <= cols, the
// injection row -> column of least total cost. It is the shortest augmenting
// path method with column potentials of Jonker and Volgenant (LAPJV, 1987), the
// family of SciPy's linear_sum_assignment since 1.4 (Crouse 2016), written here
// from the published descriptions:
//
//  1. Initialisation (square matrices): column reduction (every column's
//     potential is its minimum, the column goes to its minimum row) and
//     reduction transfer, in one row-major pass over the matrix; then, for
//     square and rectangular matrices alike, two rounds of augmenting row
//     reduction (a free row takes its cheapest column and lowers that column's
//     potential to its second-cheapest, displacing the previous owner), with a
//     work cap so that a price war among near-equal costs cannot run long.
//     On dense geometric and random problems this leaves few rows free.
//  2. Augmentation: for each row still free, a Dijkstra-like search of the
//     reduced costs c_ij - v_j from that row until a free column is reached,
//     then the potentials of the scanned columns are updated and the path is
//     flipped. Each step scans one row contiguously (AVX2 where the CPU has it,
//     chosen at run time; the scalar path computes the same values), columns at
//     the current distance are taken as a batch, free ones first, so ties (duplicate
//     points, equal costs) end the search at once. No allocation per step.
//
//  3. Candidate rounds (square matrices, `AssignmentOptions::Method::candidates`,
//     the default from 768 rows): after the column reduction, steps 1 (augmenting
//     row reduction) and 2 (searches, with a binary heap) run on each row's K
//     columns of least reduced cost c_ij - v_j instead of whole rows, so a search
//     costs what it visits, not rows x cols. The potentials then prove or refute
//     optimality on the whole matrix: a matched row whose column is not its least
//     reduced cost over all columns (to 1e-12 relative) is set free, as is a row whose
//     search found no free column among the candidates; those rows get lists four
//     times as long and are searched again, until none is left (a row whose list is
//     its whole row proves itself). Lowering a column's potential, as steps 1 and 2
//     do, raises that column's reduced cost in every other row, so it can only break
//     the optimality of the row that owns the column: only rows matched or whose
//     column's potential fell since their last check are checked again, and every
//     round starts from a consistent state. Once the lists would pass an eighth of
//     the matrix (costs without locality), the rows left free are searched densely
//     (step 2), which the proof of the others allows. The result is exact for any
//     matrix; on squared distances between clouds the optimum is almost always among
//     a row's 16 nearest columns, so one round plus a few repaired rows is the usual
//     case.
//
// Rectangular matrices (rows < cols) keep every column potential at 0 until the
// column is matched (no column reduction), which keeps the free columns'
// potentials equal and the rectangular optimum exact.
//
// Complexity: O(rows^2 cols) worst case; memory O(cols) besides the matrix (O(rows K) more for the
// candidate lists). Each candidate round reads the whole matrix twice (lists and check): O(rows cols).
// On squared distances between random or lattice-like clouds the initialisation
// settles most rows and the searches are short: see bench/run_assignment_bench.sh.
//
// Determinism: every choice is made by index (lowest row in column reduction,
// lowest column among equal costs, free rows in index order), never by timing
// or threads; the AVX2 and scalar paths perform the same floating-point
// operations in the same order per entry, so they return the same assignment.
//
// Precision: costs and potentials are doubles; the returned cost is the sum of
// the chosen entries in row order, so it equals the optimum up to rounding
// (~1e-15 relative on the tests' problems).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace spillway::database {

/// How solve_assignment() searches. Both methods return an optimal assignment (the same cost up to rounding);
/// they may differ among equal-cost optima.
struct AssignmentOptions {
  enum class Method {
    automatic,   ///< candidates for square matrices of at least 768 rows, dense otherwise
    dense,       ///< every search scans whole rows (the reference method)
    candidates,  ///< searches on each row's cheapest columns, checked against the whole matrix (square only;
                 ///< a rectangular matrix is solved dense)
  };
  Method method = Method::automatic;
  /// Columns per row in the first round of the candidate method (0: the default, 16); each further round
  /// quadruples it. Tests set it small to force the repair rounds.
  std::size_t first_candidates = 0;
};

/// The result of solve_assignment().
struct Assignment {
  std::vector<std::int64_t> row_to_col;  ///< for each row, its column (every row is assigned when rows <= cols)
  double cost = 0.0;                      ///< sum of the chosen costs (double)
};

/// Exact minimum-cost assignment of a dense rows x cols cost matrix (row-major, double), rows <= cols:
/// every row gets a distinct column (rectangular: the smaller set matched into the larger). Shortest
/// augmenting path with potentials (Jonker-Volgenant / LAPJV family, as SciPy's since 1.4), O(n^3) worst case.
/// rows == 0 gives an empty assignment of cost 0.
/// Throws std::invalid_argument on rows > cols (transpose first), a size mismatch (cost.size() != rows * cols),
/// more than 2^31 - 1 columns, or a non-finite cost (naming row, col).
Assignment solve_assignment(std::span<const double> cost, std::size_t rows, std::size_t cols,
                            const AssignmentOptions& options = {});

/// Squared-distance cost matrix between two point sets (N*3 xyz each), in double, coordinates taken relative to
/// `origin` (so far-away scenes lose no precision): entry (i, j), at i * Nb + j, is |(a_i - origin) - (b_j - origin)|^2.
/// Throws std::invalid_argument when a size is not a multiple of 3.
std::vector<double> squared_distance_costs(std::span<const double> a, std::span<const double> b,
                                           const std::array<double, 3>& origin = {0, 0, 0});

}  // namespace spillway::database
