// How similar two groups are (paper Eq. 1), exactly or approximately, for all
// pairs of a database: the Similarity node's work as a free function, so that
// bench/ can measure each method's error against run time.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace spillway::database {

struct SimilarityOptions {
  /// "exact": the minimum-cost perfect matching (assignment.hpp), with correspondences.
  /// "sliced": sliced Wasserstein: `directions` projections, sorted and matched by rank
  ///   (quantiles for unequal sizes), D ~ 3 x mean over directions; no correspondences.
  /// "representatives": each group as `representatives` k-means centroids, exact
  ///   matching of those, scaled by (smaller count / k); no correspondences.
  std::string method = "exact";
  std::string equalize = "rectangular";  ///< exact: "rectangular" or "kmeans"
  std::uint64_t seed = 1;
  int directions = 16;
  int representatives = 64;
};

struct SimilarityResult {
  std::vector<double> d;                  ///< M x M, symmetric, zero diagonal
  std::vector<std::int64_t> offsets;      ///< per pair i < j (row-major), P + 1 entries
  std::vector<std::int32_t> match;        ///< partners of group i's particles in group j (-1: none)
};

/// Splits the pairs across the processes of a distributed run: this process computes the
/// pairs p (row-major over i < j) with p % size == rank; `exchange` is then called once with
/// those filled in and must fill in every other pair from the other processes. Each pair is
/// computed exactly as in one process, so the result is the same bit for bit.
struct PairShare {
  int rank = 0, size = 1;
  std::function<void(std::vector<double>& pair_d, std::vector<std::vector<std::int32_t>>& pair_match)> exchange;
  bool mine(std::size_t pair) const { return static_cast<int>(pair % static_cast<std::size_t>(size)) == rank; }
};

/// `points[g]`: group g's capture positions, N*3, relative to the capture box.
/// Pairs run in parallel (oneTBB); deterministic for any thread count and any `share`.
SimilarityResult compute_similarity(const std::vector<std::vector<double>>& points, const SimilarityOptions& options,
                                    const PairShare* share = nullptr);

}  // namespace spillway::database
