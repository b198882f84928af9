// The endless emission schedule (paper section 3.3) as a value type: a Markov
// chain over the groups, evaluated lazily. Emission k (k = 0, 1, 2, ...) emits
// group group_at(k), its capture instant at frame k * interval. The chain's
// draw for step k is a counter-based random number of (seed, k), so the
// schedule is the same for any way of evaluating it.
//
// Beyond the Markov chain: `min_gap` keeps a group from being emitted again
// within that many emissions of its last use (the chain's draw is renormalized
// over the groups allowed), so the chain has no short loops; and a closed loop
// (`cycle`, K groups) makes emission k emit cycle[k mod K], so the schedule
// repeats every K emissions.
//
// HDF5 layout: attributes "type" = "sequence", "mode", "interval" (f64, frames),
// "seed" (i64), "start_group" (i64), "min_gap" (i64); dataset "P" f64 [M, M]
// (rows sum to 1); dataset "cycle" i64 [K] only for a closed loop.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::database {

class Sequence final : public TypedValue<Sequence> {
 public:
  static constexpr const char* kTypeName = "sequence";
  /// Throws std::invalid_argument unless P is M x M with non-negative rows summing to 1 (1e-9).
  Sequence(std::size_t groups, std::vector<double> p, std::string mode, double interval, std::uint64_t seed,
           std::int64_t start_group, std::int64_t min_gap = 0, std::vector<std::int64_t> cycle = {});
  std::size_t bytes() const override { return p_.size() * 8 + 64; }
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  std::size_t groups() const { return groups_; }
  double p(std::size_t i, std::size_t j) const { return p_[i * groups_ + j]; }
  const std::string& mode() const { return mode_; }
  double interval() const { return interval_; }
  std::uint64_t seed() const { return seed_; }
  std::int64_t start_group() const { return start_group_; }
  std::int64_t min_gap() const { return min_gap_; }
  /// The closed loop's groups (empty: an endless chain).
  const std::vector<std::int64_t>& cycle() const { return cycle_; }
  bool is_loop() const { return !cycle_.empty(); }
  /// The group of the next emission after `chain` (the groups of emissions 0..chain.size()-1; not empty).
  std::int64_t next(const std::vector<std::int64_t>& chain) const;
  /// Appends to `chain` (emissions from 0) until it holds emissions 0..last.
  void extend(std::vector<std::int64_t>& chain, std::int64_t last) const;
  /// Groups of emissions 0..last (last + 1 entries); O(last).
  std::vector<std::int64_t> groups_until(std::int64_t last) const;

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::size_t groups_;
  std::vector<double> p_;
  std::vector<double> cdf_;  ///< row-wise cumulative P
  std::string mode_;
  double interval_;
  std::uint64_t seed_;
  std::int64_t start_group_;
  std::int64_t min_gap_;
  std::vector<std::int64_t> cycle_;
};

}  // namespace spillway::database
