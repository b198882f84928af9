// The sequence value type (see sequence.hpp).
#include "sequence.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway::database {

namespace {
double unit(std::uint64_t seed, std::uint64_t k) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (k + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) / 9007199254740992.0;  // [0, 1)
}
}  // namespace

Sequence::Sequence(std::size_t groups, std::vector<double> p, std::string mode, double interval, std::uint64_t seed,
                   std::int64_t start_group, std::int64_t min_gap, std::vector<std::int64_t> cycle)
    : groups_(groups), p_(std::move(p)), mode_(std::move(mode)), interval_(interval), seed_(seed),
      start_group_(start_group), min_gap_(min_gap), cycle_(std::move(cycle)) {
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

void Sequence::extend(std::vector<std::int64_t>& chain, std::int64_t last) const {
  if (chain.empty()) chain.push_back(cycle_.empty() ? start_group_ : cycle_.front());
  while (static_cast<std::int64_t>(chain.size()) <= last) chain.push_back(next(chain));
}

std::vector<std::int64_t> Sequence::groups_until(std::int64_t last) const {
  std::vector<std::int64_t> out;
  if (last < 0) return out;
  out.reserve(static_cast<std::size_t>(last) + 1);
  extend(out, last);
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
}

void Sequence::hash_fields(Hasher& hasher) const {
  hasher.str(mode_).f64(interval_).u64(seed_).i64(start_group_).u64(groups_).f64s(p_).i64(min_gap_);
  hasher.u64(cycle_.size());
  for (auto g : cycle_) hasher.i64(g);
}

std::optional<std::string> Sequence::find_non_finite() const { return std::nullopt; }

std::string Sequence::summary() const {
  return "sequence over " + std::to_string(groups_) + " groups (" + mode_ + "), an emission every " +
         std::to_string(interval_) + " frames" +
         (cycle_.empty() ? std::string() : ", a closed loop of " + std::to_string(cycle_.size()) + " emissions");
}

ValuePtr Sequence::load(const h5::Group& group) {
  const auto shape = group.shape("P");
  if (shape.size() != 2 || shape[0] != shape[1]) throw std::runtime_error(group.where() + ": 'P' is not M x M");
  try {
    return std::make_shared<Sequence>(shape[0], group.read<double>("P"), group.attr_string("mode"),
                                      group.attr_double("interval"), static_cast<std::uint64_t>(group.attr_int("seed")),
                                      group.attr_int("start_group"), group.has_attr("min_gap") ? group.attr_int("min_gap") : 0,
                                      group.has("cycle") ? group.read<std::int64_t>("cycle") : std::vector<std::int64_t>{});
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(group.where() + ": " + e.what());
  }
}

SPILLWAY_REGISTER_VALUE_TYPE(Sequence, "An endless emission schedule: a Markov chain over groups (sequence.hpp).");

}  // namespace spillway::database
