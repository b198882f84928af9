// The sequence value type (see sequence.hpp).
#include "sequence.hpp"

#include <cmath>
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
                   std::int64_t start_group)
    : groups_(groups), p_(std::move(p)), mode_(std::move(mode)), interval_(interval), seed_(seed),
      start_group_(start_group) {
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

std::int64_t Sequence::next(std::int64_t current, std::int64_t k) const {
  const double u = unit(seed_, static_cast<std::uint64_t>(k));
  const double* row = &cdf_[static_cast<std::size_t>(current) * groups_];
  for (std::size_t j = 0; j < groups_; ++j) {
    if (u < row[j]) return static_cast<std::int64_t>(j);
  }
  return static_cast<std::int64_t>(groups_ - 1);
}

std::vector<std::int64_t> Sequence::groups_until(std::int64_t last) const {
  std::vector<std::int64_t> out;
  if (last < 0) return out;
  out.reserve(static_cast<std::size_t>(last) + 1);
  out.push_back(start_group_);
  for (std::int64_t k = 1; k <= last; ++k) out.push_back(next(out.back(), k));
  return out;
}

void Sequence::save(h5::Group& group) const {
  group.set_attr("type", type());
  group.set_attr("mode", mode_);
  group.set_attr("interval", interval_);
  group.set_attr("seed", static_cast<std::int64_t>(seed_));
  group.set_attr("start_group", start_group_);
  group.write("P", std::span<const double>(p_), {groups_, groups_});
}

void Sequence::hash(Hasher& hasher) const {
  hasher.str(type()).str(mode_).f64(interval_).u64(seed_).i64(start_group_).u64(groups_).f64s(p_);
}

std::optional<std::string> Sequence::find_non_finite() const { return std::nullopt; }

std::string Sequence::summary() const {
  return "sequence over " + std::to_string(groups_) + " groups (" + mode_ + "), an emission every " +
         std::to_string(interval_) + " frames";
}

ValuePtr Sequence::load(const h5::Group& group) {
  const auto shape = group.shape("P");
  if (shape.size() != 2 || shape[0] != shape[1]) throw std::runtime_error(group.where() + ": 'P' is not M x M");
  try {
    return std::make_shared<Sequence>(shape[0], group.read<double>("P"), group.attr_string("mode"),
                                      group.attr_double("interval"), static_cast<std::uint64_t>(group.attr_int("seed")),
                                      group.attr_int("start_group"));
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(group.where() + ": " + e.what());
  }
}

namespace {
const bool registered = TypeRegistry::instance().add(
    {Sequence::type(), "An endless emission schedule: a Markov chain over groups (sequence.hpp).", &Sequence::load});
}  // namespace

}  // namespace spillway::database
