// How similar two groups are (paper Eq. 1), exactly or approximately, for all
// pairs of a database: the Similarity node's work as a free function, so that
// bench/ can measure each method's error against run time.
#pragma once

#include <cstdint>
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

/// `points[g]`: group g's capture positions, N*3, relative to the capture box.
/// Pairs run in parallel (oneTBB); deterministic for any thread count.
SimilarityResult compute_similarity(const std::vector<std::vector<double>>& points, const SimilarityOptions& options);

}  // namespace spillway::database
