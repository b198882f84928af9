// The sequence value type (see sequence.hpp).
#include "sequence.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway::database {

namespace {
constexpr std::int64_t kBridgeSteps = 8;                  ///< steps of a block drawn towards the next anchor
constexpr std::uint64_t kAnchorSalt = 0xA5A5F00DCAFEBEEFull;  ///< the anchors' draws apart from the steps'
constexpr std::int64_t kMaxBlock = std::int64_t{1} << 20;

double unit(std::uint64_t seed, std::uint64_t k) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (k + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) / 9007199254740992.0;  // [0, 1)
}

/// The stationary distribution of the row-stochastic M x M matrix p, by the lazy power
/// iteration pi <- (pi + pi p) / 2 (the same fixed point; it converges for periodic chains too).
std::vector<double> stationary_distribution(const std::vector<double>& p, std::size_t m) {
  std::vector<double> pi(m, 1.0 / static_cast<double>(m)), next(m);
  for (int it = 0; it < 10000; ++it) {
    std::fill(next.begin(), next.end(), 0.0);
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = 0; j < m; ++j) next[j] += pi[i] * p[i * m + j];
    double change = 0.0;
    for (std::size_t j = 0; j < m; ++j) {
      next[j] = 0.5 * (pi[j] + next[j]);
      change += std::abs(next[j] - pi[j]);
    }
    pi.swap(next);
    if (change < 1e-13) break;
  }
  return pi;
}

/// Index drawn with probability weight[j] / sum (u in [0, 1)); -1 when every weight is 0.
std::int64_t choose(const std::vector<double>& weight, double u) {
  double total = 0.0;
  for (double w : weight) total += w;
  if (!(total > 0.0)) return -1;
  double sum = 0.0;
  std::int64_t last = -1;
  for (std::size_t j = 0; j < weight.size(); ++j) {
    if (weight[j] <= 0.0) continue;
    sum += weight[j] / total;
    last = static_cast<std::int64_t>(j);
    if (u < sum) break;
  }
  return last;
}

/// Of the groups `allowed`, the one whose last use in `chain` is longest ago (never used: the first such); -1 if none.
std::int64_t least_recent(const std::vector<bool>& allowed, const std::vector<std::int64_t>& chain) {
  std::vector<std::int64_t> last(allowed.size(), -1);
  for (std::size_t e = 0; e < chain.size(); ++e) last[static_cast<std::size_t>(chain[e])] = static_cast<std::int64_t>(e);
  std::int64_t best = -1;
  for (std::size_t j = 0; j < allowed.size(); ++j)
    if (allowed[j] && (best < 0 || last[j] < last[static_cast<std::size_t>(best)])) best = static_cast<std::int64_t>(j);
  return best;
}
}  // namespace

Sequence::Sequence(std::size_t groups, std::vector<double> p, std::string mode, double interval, std::uint64_t seed,
                   std::int64_t start_group, std::int64_t min_gap, std::vector<std::int64_t> cycle,
                   std::int64_t block)
    : groups_(groups), p_(std::move(p)), mode_(std::move(mode)), interval_(interval), seed_(seed),
      start_group_(start_group), min_gap_(min_gap), cycle_(std::move(cycle)), block_(block) {
  if (block_ != 0 && (block_ < 4 * (min_gap_ + 1) || block_ > kMaxBlock)) {
    throw std::invalid_argument("sequence: a block of " + std::to_string(block_) + " emissions needs 0 or " +
                                std::to_string(4 * (min_gap_ + 1)) + ".." + std::to_string(kMaxBlock) +
                                " (at least 4 x (min_gap + 1))");
  }
  // At a join an emission must differ from min_gap emissions before it and up to min_gap after it (the
  // next head, drawn beforehand): 2 min_gap < groups leaves a group to draw, always.
  if (block_ != 0 && cycle_.empty() && 2 * min_gap_ >= static_cast<std::int64_t>(groups)) {
    throw std::invalid_argument("sequence: min_gap " + std::to_string(min_gap_) + " of " + std::to_string(groups) +
                                " groups leaves no group at a block's join (drawn in blocks, min_gap must be under half "
                                "the groups)");
  }
  if (min_gap_ < 0 || min_gap_ >= static_cast<std::int64_t>(groups)) {
    throw std::invalid_argument("sequence: min_gap " + std::to_string(min_gap_) + " needs more than that many groups (" +
                                std::to_string(groups) + ")");
  }
  for (auto g : cycle_)
    if (g < 0 || g >= static_cast<std::int64_t>(groups)) throw std::invalid_argument("sequence: the loop holds a group that does not exist");
  if (groups_ == 0) throw std::invalid_argument("sequence: no groups");
  if (p_.size() != groups_ * groups_) throw std::invalid_argument("sequence: P is not M x M");
  if (!(std::isfinite(interval_) && interval_ > 0.0)) throw std::invalid_argument("sequence: interval must be > 0");
  if (start_group_ < 0 || start_group_ >= static_cast<std::int64_t>(groups_)) {
    throw std::invalid_argument("sequence: start_group " + std::to_string(start_group_) + " is not a group (0.." +
                                std::to_string(groups_ - 1) + ")");
  }
  cdf_.resize(p_.size());
  for (std::size_t i = 0; i < groups_; ++i) {
    double sum = 0.0;
    for (std::size_t j = 0; j < groups_; ++j) {
      const double v = p_[i * groups_ + j];
      if (!(std::isfinite(v) && v >= 0.0)) throw std::invalid_argument("sequence: P has a negative or non-finite entry");
      sum += v;
      cdf_[i * groups_ + j] = sum;
    }
    if (std::abs(sum - 1.0) > 1e-9) throw std::invalid_argument("sequence: row " + std::to_string(i) + " of P sums to " + std::to_string(sum));
    cdf_[i * groups_ + groups_ - 1] = 1.0;
  }
  if (block_ > 0 && cycle_.empty()) stationary_ = stationary_distribution(p_, groups_);
}

std::int64_t Sequence::next(const std::vector<std::int64_t>& chain) const {
  const auto k = static_cast<std::int64_t>(chain.size());
  if (!cycle_.empty()) return cycle_[static_cast<std::size_t>(k % static_cast<std::int64_t>(cycle_.size()))];
  const std::int64_t current = chain.back();
  const double u = unit(seed_, static_cast<std::uint64_t>(k));
  const double* row = &cdf_[static_cast<std::size_t>(current) * groups_];
  if (min_gap_ == 0) {
    for (std::size_t j = 0; j < groups_; ++j) {
      if (u < row[j]) return static_cast<std::int64_t>(j);
    }
    return static_cast<std::int64_t>(groups_ - 1);
  }
  // The groups used in the last min_gap emissions are not allowed; the draw is over the rest.
  std::vector<std::int64_t> last_use(groups_, std::numeric_limits<std::int64_t>::min() / 2);  // never used
  for (std::int64_t e = std::max<std::int64_t>(0, k - std::max<std::int64_t>(min_gap_, static_cast<std::int64_t>(groups_)));
       e < k; ++e)
    last_use[static_cast<std::size_t>(chain[static_cast<std::size_t>(e)])] = e;
  double total = 0.0;
  for (std::size_t j = 0; j < groups_; ++j)
    if (last_use[j] < k - min_gap_) total += p(static_cast<std::size_t>(current), j);
  std::int64_t oldest = -1;
  for (std::size_t j = 0; j < groups_; ++j) {
    if (last_use[j] >= k - min_gap_) continue;
    if (oldest < 0 || last_use[j] < last_use[static_cast<std::size_t>(oldest)]) oldest = static_cast<std::int64_t>(j);
  }
  if (!(total > 0.0)) return oldest;  // no allowed group has any probability: the one used longest ago
  double sum = 0.0;
  std::int64_t chosen = oldest;
  for (std::size_t j = 0; j < groups_; ++j) {
    if (last_use[j] >= k - min_gap_) continue;
    const double pj = p(static_cast<std::size_t>(current), j);
    if (pj <= 0.0) continue;
    sum += pj / total;
    chosen = static_cast<std::int64_t>(j);
    if (u < sum) break;
  }
  return chosen;
}

std::vector<std::int64_t> Sequence::head(std::int64_t b) const {
  const std::int64_t h = std::max<std::int64_t>(min_gap_, 1);
  std::vector<std::int64_t> out;
  out.reserve(static_cast<std::size_t>(h));
  if (b == 0) {
    out.push_back(start_group_);
  } else {
    const std::int64_t anchor = choose(stationary_, unit(seed_ ^ kAnchorSalt, static_cast<std::uint64_t>(b)));
    out.push_back(anchor < 0 ? start_group_ : anchor);
  }
  std::vector<double> weight(groups_);
  while (static_cast<std::int64_t>(out.size()) < h) {
    std::vector<bool> allowed(groups_, true);
    for (auto g : out) allowed[static_cast<std::size_t>(g)] = false;  // the head is shorter than min_gap + 1
    const auto current = static_cast<std::size_t>(out.back());
    for (std::size_t j = 0; j < groups_; ++j) weight[j] = allowed[j] ? p(current, j) : 0.0;
    const auto k = static_cast<std::uint64_t>(b * block_) + out.size();
    std::int64_t j = choose(weight, unit(seed_, k));
    out.push_back(j >= 0 ? j : least_recent(allowed, out));
  }
  return out;
}

std::vector<std::int64_t> Sequence::block_groups(std::int64_t b) const {
  if (block_ <= 0 || !cycle_.empty()) throw std::logic_error("sequence: block_groups of a sequence without blocks");
  std::vector<std::int64_t> out = head(b);
  out.reserve(static_cast<std::size_t>(block_));
  const std::vector<std::int64_t> next_head = head(b + 1);
  // bridge[n][j] = (P^n)(j, anchor): the chance that n steps from j reach the next block's anchor.
  std::vector<std::vector<double>> bridge(kBridgeSteps + 1, std::vector<double>(groups_, 0.0));
  bridge[0][static_cast<std::size_t>(next_head.front())] = 1.0;
  for (std::int64_t n = 1; n <= kBridgeSteps; ++n)
    for (std::size_t i = 0; i < groups_; ++i)
      for (std::size_t j = 0; j < groups_; ++j) bridge[n][i] += p(i, j) * bridge[n - 1][j];
  std::vector<double> weight(groups_), plain(groups_);
  while (static_cast<std::int64_t>(out.size()) < block_) {
    const auto pos = static_cast<std::int64_t>(out.size());
    const std::int64_t steps_left = block_ - pos;  // from this emission to the next anchor
    std::vector<bool> allowed(groups_, true);
    for (std::int64_t e = std::max<std::int64_t>(0, pos - min_gap_); e < pos; ++e) allowed[static_cast<std::size_t>(out[e])] = false;
    // min_gap across the join: the next head's emission q is q + steps_left emissions after this one.
    for (std::int64_t q = 0; q + steps_left <= min_gap_; ++q) allowed[static_cast<std::size_t>(next_head[q])] = false;
    const auto current = static_cast<std::size_t>(out.back());
    for (std::size_t j = 0; j < groups_; ++j) {
      plain[j] = allowed[j] ? p(current, j) : 0.0;
      weight[j] = steps_left <= kBridgeSteps ? plain[j] * bridge[steps_left][j] : plain[j];
    }
    const double u = unit(seed_, static_cast<std::uint64_t>(b * block_ + pos));
    std::int64_t j = choose(weight, u);
    if (j < 0) j = choose(plain, u);
    if (j < 0) j = least_recent(allowed, out);
    out.push_back(j);
  }
  return out;
}

void Sequence::extend(std::vector<std::int64_t>& chain, std::int64_t last) const {
  if (block_ > 0 && cycle_.empty()) throw std::logic_error("sequence: extend() of a blocked sequence (use SequenceCursor)");
  if (chain.empty()) chain.push_back(cycle_.empty() ? start_group_ : cycle_.front());
  while (static_cast<std::int64_t>(chain.size()) <= last) chain.push_back(next(chain));
}

std::vector<std::int64_t> Sequence::groups_until(std::int64_t last) const {
  SequenceCursor cursor(*this);
  return cursor.groups_until(last);
}

std::int64_t SequenceCursor::group(std::int64_t k) {
  const auto& cycle = sequence_.cycle();
  if (!cycle.empty()) return cycle[static_cast<std::size_t>(k % static_cast<std::int64_t>(cycle.size()))];
  const std::int64_t b = sequence_.block();
  if (b == 0) {
    sequence_.extend(chain_, k);
    return chain_[static_cast<std::size_t>(k)];
  }
  std::size_t slot = block_index_[0] == k / b ? 0 : 1;
  if (block_index_[slot] != k / b) {  // neither: draw it in place of the one used less recently
    slot = older_;
    block_[slot] = sequence_.block_groups(k / b);
    block_index_[slot] = k / b;
  }
  older_ = 1 - slot;
  return block_[slot][static_cast<std::size_t>(k % b)];
}

std::vector<std::int64_t> SequenceCursor::groups_until(std::int64_t last) {
  std::vector<std::int64_t> out;
  if (last < 0) return out;
  out.reserve(static_cast<std::size_t>(last) + 1);
  for (std::int64_t k = 0; k <= last; ++k) out.push_back(group(k));
  return out;
}

void Sequence::save_fields(h5::Group& group) const {
  group.set_attr("mode", mode_);
  group.set_attr("interval", interval_);
  group.set_attr("seed", static_cast<std::int64_t>(seed_));
  group.set_attr("start_group", start_group_);
  group.set_attr("min_gap", min_gap_);
  group.write("P", std::span<const double>(p_), {groups_, groups_});
  if (!cycle_.empty()) group.write("cycle", std::span<const std::int64_t>(cycle_));
  if (block_ > 0) group.set_attr("block", block_);
}

void Sequence::hash_fields(Hasher& hasher) const {
  hasher.str(mode_).f64(interval_).u64(seed_).i64(start_group_).u64(groups_).f64s(p_).i64(min_gap_);
  hasher.u64(cycle_.size());
  for (auto g : cycle_) hasher.i64(g);
  hasher.i64(block_);
}

std::optional<std::string> Sequence::find_non_finite() const { return std::nullopt; }

std::string Sequence::summary() const {
  return "sequence over " + std::to_string(groups_) + " groups (" + mode_ + "), an emission every " +
         std::to_string(interval_) + " frames" +
         (cycle_.empty() ? std::string() : ", a closed loop of " + std::to_string(cycle_.size()) + " emissions") +
         (block_ > 0 && cycle_.empty() ? ", drawn in blocks of " + std::to_string(block_) + " emissions" : std::string());
}

ValuePtr Sequence::load(const h5::Group& group) {
  const auto shape = group.shape("P");
  if (shape.size() != 2 || shape[0] != shape[1]) throw std::runtime_error(group.where() + ": 'P' is not M x M");
  try {
    return std::make_shared<Sequence>(shape[0], group.read<double>("P"), group.attr_string("mode"),
                                      group.attr_double("interval"), static_cast<std::uint64_t>(group.attr_int("seed")),
                                      group.attr_int("start_group"), group.has_attr("min_gap") ? group.attr_int("min_gap") : 0,
                                      group.has("cycle") ? group.read<std::int64_t>("cycle") : std::vector<std::int64_t>{},
                                      group.has_attr("block") ? group.attr_int("block") : 0);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(group.where() + ": " + e.what());
  }
}

SPILLWAY_REGISTER_VALUE_TYPE(Sequence, "An endless emission schedule: a Markov chain over groups (sequence.hpp).");

}  // namespace spillway::database
