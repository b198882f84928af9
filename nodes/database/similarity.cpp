// The similarity value type (layout in similarity.hpp).
#include "similarity.hpp"

#include <cmath>
#include <stdexcept>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway::database {

Similarity::Similarity(std::size_t groups, std::vector<double> d, std::string equalize,
                       std::vector<std::int64_t> match_offsets, std::vector<std::int32_t> match)
    : groups_(groups), d_(std::move(d)), equalize_(std::move(equalize)), match_offsets_(std::move(match_offsets)),
      match_(std::move(match)) {
  if (d_.size() != groups_ * groups_) throw std::invalid_argument("similarity: D is not M x M");
  const std::size_t pairs = groups_ < 2 ? 0 : groups_ * (groups_ - 1) / 2;
  if (match_offsets_.size() != pairs + 1) throw std::invalid_argument("similarity: match_offsets is not pairs + 1");
  if (match_offsets_.back() != static_cast<std::int64_t>(match_.size())) {
    throw std::invalid_argument("similarity: match_offsets does not end at the match count");
  }
}

void Similarity::save_fields(h5::Group& group) const {
  group.set_attr("equalize", equalize_);
  group.write("D", std::span<const double>(d_), {groups_, groups_});
  group.write("match_offsets", std::span<const std::int64_t>(match_offsets_));
  group.write("match", std::span<const std::int32_t>(match_));
}

void Similarity::hash_fields(Hasher& hasher) const {
  hasher.str(equalize_).u64(groups_).f64s(d_);
  for (auto o : match_offsets_) hasher.i64(o);
  hasher.bytes(match_.data(), match_.size() * sizeof(std::int32_t));
}

std::optional<std::string> Similarity::find_non_finite() const {
  for (std::size_t k = 0; k < d_.size(); ++k) {
    if (!std::isfinite(d_[k])) return "D(" + std::to_string(k / groups_) + ", " + std::to_string(k % groups_) + ") is not finite";
  }
  return std::nullopt;
}

std::string Similarity::summary() const {
  return "similarity " + std::to_string(groups_) + " x " + std::to_string(groups_) + " (" + equalize_ + ")";
}

ValuePtr Similarity::load(const h5::Group& group) {
  const auto shape = group.shape("D");
  if (shape.size() != 2 || shape[0] != shape[1]) throw std::runtime_error(group.where() + ": 'D' is not M x M");
  try {
    return std::make_shared<Similarity>(shape[0], group.read<double>("D"), group.attr_string("equalize"),
                                        group.read<std::int64_t>("match_offsets"), group.read<std::int32_t>("match"));
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(group.where() + ": " + e.what());
  }
}

SPILLWAY_REGISTER_VALUE_TYPE(Similarity,
                             "D_ij of every pair of groups and their particle correspondences (similarity.hpp).");

}  // namespace spillway::database
