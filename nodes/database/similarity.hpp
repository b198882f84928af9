// The similarity of every pair of groups (paper Eq. 1) and the particle
// correspondences behind it, as a value type.
//
// HDF5 layout (Similarity::save):
//   attribute "type" "similarity"; attribute "equalize" ("rectangular" or "kmeans")
//   dataset "D"        f64 [M, M]: symmetric, zero diagonal; D_ij = the minimum total squared
//                      distance (m^2) of a perfect matching between the capture positions
//   dataset "match_offsets" i64 [P+1], "match" i32 [..]: for each pair i < j in row-major
//                      order (P = M(M-1)/2), the partner in group j of each particle of group i
//                      (-1: unmatched, when group i is the larger one)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::database {

class Similarity final : public TypedValue<Similarity> {
 public:
  static constexpr const char* kTypeName = "similarity";
  Similarity(std::size_t groups, std::vector<double> d, std::string equalize, std::vector<std::int64_t> match_offsets,
             std::vector<std::int32_t> match);
  std::size_t bytes() const override { return d_.size() * 8 + match_.size() * 4 + match_offsets_.size() * 8; }
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  std::size_t groups() const { return groups_; }
  double d(std::size_t i, std::size_t j) const { return d_[i * groups_ + j]; }
  const std::vector<double>& matrix() const { return d_; }
  const std::string& equalize() const { return equalize_; }
  /// Index of pair (i, j), i < j, in the row-major list of pairs.
  std::size_t pair_index(std::size_t i, std::size_t j) const { return i * groups_ - i * (i + 1) / 2 + (j - i - 1); }
  /// For pair i < j: the partner in group j of each particle of group i (-1: none).
  std::span<const std::int32_t> partners(std::size_t i, std::size_t j) const {
    const std::size_t p = pair_index(i, j);
    return {match_.data() + match_offsets_[p], static_cast<std::size_t>(match_offsets_[p + 1] - match_offsets_[p])};
  }

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::size_t groups_;
  std::vector<double> d_;
  std::string equalize_;
  std::vector<std::int64_t> match_offsets_;
  std::vector<std::int32_t> match_;
};

}  // namespace spillway::database
