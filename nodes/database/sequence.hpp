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
// Random access (`block` B > 0): the chain is drawn in blocks of B emissions,
// each from (seed, block number) alone, so emission k costs O(B) whatever k is.
// Block b opens with a head of h = max(min_gap, 1) emissions: an anchor (block 0:
// start_group; any other block: drawn from the chain's stationary distribution)
// and the chain from it. The rest of the block is the chain from its head; its
// last steps are drawn conditioned on reaching the next block's anchor (a Markov
// bridge: step j after i with weight P(i,j) (P^n)(j, anchor), n the steps left,
// over the last kBridgeSteps), and its last min_gap emissions avoid the groups
// of the next head, so min_gap holds across the joins too. Within a block the
// draws are the chain's own. B = 0: one chain from emission 0 (emission k costs
// O(k); the paper's chain as printed).
//
// HDF5 layout: attributes "type" = "sequence", "mode", "interval" (f64, frames),
// "seed" (i64), "start_group" (i64), "min_gap" (i64), "block" (i64; absent: 0);
// dataset "P" f64 [M, M] (rows sum to 1); dataset "cycle" i64 [K] only for a
// closed loop.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::database {

class Sequence final : public TypedValue<Sequence> {
 public:
  static constexpr const char* kTypeName = "sequence";
  /// Throws std::invalid_argument unless P is M x M with non-negative rows summing to 1 (1e-9).
  /// `block`: emissions per independently drawn block (0: one sequential chain); throws unless 0 or
  /// at least 4 (min_gap + 1).
  Sequence(std::size_t groups, std::vector<double> p, std::string mode, double interval, std::uint64_t seed,
           std::int64_t start_group, std::int64_t min_gap = 0, std::vector<std::int64_t> cycle = {},
           std::int64_t block = 0);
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
  /// Emissions per block (0: sequential; see the file comment).
  std::int64_t block() const { return block_; }
  /// The groups of block b's B emissions (block() > 0, no closed loop); O(B M).
  std::vector<std::int64_t> block_groups(std::int64_t b) const;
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
  std::int64_t block_ = 0;
  std::vector<double> stationary_;  ///< block_ > 0: the chain's stationary distribution (anchors' draw)

  std::vector<std::int64_t> head(std::int64_t b) const;
  std::int64_t draw(std::int64_t current, const std::vector<double>& weight, double u,
                    const std::vector<std::int64_t>& history, std::int64_t last_use_fallback) const;
};

/// Reads a sequence's groups emission by emission for one caller: the sequential chain as far as it
/// was needed, or the last two blocks drawn (a frame's emissions mostly span two blocks, and the next
/// frame's the same two). Not shared between threads (FrameAssembly keeps one per thread).
class SequenceCursor {
 public:
  explicit SequenceCursor(const Sequence& sequence) : sequence_(sequence) {}
  /// The group of emission k (k >= 0).
  std::int64_t group(std::int64_t k);
  /// The groups of emissions 0..last.
  std::vector<std::int64_t> groups_until(std::int64_t last);

 private:
  const Sequence& sequence_;
  std::vector<std::int64_t> chain_;  ///< sequential: emissions 0..
  std::array<std::int64_t, 2> block_index_{-1, -1};
  std::array<std::vector<std::int64_t>, 2> block_;  ///< blocked: block block_index_[i]'s groups
  std::size_t older_ = 0;                            ///< the slot the next block drawn replaces
};

}  // namespace spillway::database
