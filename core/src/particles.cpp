// The particle-frame value type (layout documented in particles.hpp).
#include "spillway/particles.hpp"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

#include "spillway/hash.hpp"
#include "value_detail.hpp"

namespace spillway {

namespace {

using detail::corrupt;
using detail::describe_non_finite;
using detail::format_number;

constexpr const char* kAxis[3] = {"x", "y", "z"};

void check_size(const char* what, std::size_t got, std::size_t expected, std::size_t n, const char* per) {
  if (got != expected) {
    throw std::invalid_argument(std::string("particles: ") + what + " has " + std::to_string(got) +
                                " values, expected " + std::to_string(expected) + " (" + per + " for " +
                                std::to_string(n) + " ids)");
  }
}

/// Whether ids[from - 1] >= ids[from] for any `from` in [from, to): the borrow out of ids[i] - ids[i - 1] - 1
/// (Hacker's Delight 2-13), in the top bit; 64-bit adds and logic, which the compiler vectorises with the
/// baseline instruction set (it has no unsigned 64-bit compare).
bool any_descent(const std::uint64_t* ids, std::size_t from, std::size_t to) {
  std::uint64_t borrow = 0;
  for (std::size_t i = from; i < to; ++i) {
    const std::uint64_t a = ids[i], b = ids[i - 1];
    borrow |= (~a & b) | (~(a ^ b) & (a - b - 1));
  }
  return (borrow >> 63) != 0;
}

/// Where the ids stop increasing (ids[i - 1] >= ids[i]), up to `most` of them (the ids split there into
/// runs that increase); tested a block at a time, without a branch per id.
std::vector<std::size_t> descents(std::span<const std::uint64_t> ids, std::size_t most) {
  std::vector<std::size_t> at;
  constexpr std::size_t kBlock = 256;
  for (std::size_t from = 1; from < ids.size(); from += kBlock) {
    const std::size_t to = std::min(ids.size(), from + kBlock);
    if (!any_descent(ids.data(), from, to)) continue;
    for (std::size_t i = from; i < to; ++i) {
      if (ids[i - 1] < ids[i]) continue;
      if (at.size() == most) return at;
      at.push_back(i);
    }
  }
  return at;
}

/// True when ids made of the increasing runs that start at 0 and at each of `starts` hold no id twice:
/// the runs merged, smallest head first, each id taken greater than the one before.
bool runs_unique(std::span<const std::uint64_t> ids, const std::vector<std::size_t>& starts) {
  std::vector<std::size_t> head{0}, end;
  head.insert(head.end(), starts.begin(), starts.end());
  end.assign(head.begin() + 1, head.end());
  end.push_back(ids.size());
  bool first = true;
  std::uint64_t last = 0;
  for (;;) {
    std::size_t best = head.size();
    for (std::size_t r = 0; r < head.size(); ++r)
      if (head[r] < end[r] && (best == head.size() || ids[head[r]] < ids[head[best]])) best = r;
    if (best == head.size()) return true;
    const std::uint64_t id = ids[head[best]++];
    if (!first && id <= last) return false;
    first = false;
    last = id;
  }
}

void check_unique_ids(std::span<const std::uint64_t> ids) {
  // Solvers emit ids in increasing order, and FrameAssembly in a few increasing runs (a closed loop's
  // wrap, the standing water's two copies at its cross-fade): check those by merging the runs, with
  // no copy of the ids and no sort; sort only ids in many runs, or to name a duplicate the merge found.
  constexpr std::size_t kFewRuns = 8;
  const std::vector<std::size_t> starts = descents(ids, kFewRuns);
  if (starts.empty()) return;
  if (starts.size() < kFewRuns && runs_unique(ids, starts)) return;
  std::vector<std::pair<std::uint64_t, std::size_t>> order(ids.size());
  for (std::size_t i = 0; i < ids.size(); ++i) order[i] = {ids[i], i};
  std::sort(order.begin(), order.end());
  for (std::size_t i = 1; i < order.size(); ++i) {
    if (order[i - 1].first == order[i].first) {
      throw std::invalid_argument("particles: duplicate id " + std::to_string(order[i].first) + " (particles " +
                                  std::to_string(order[i - 1].second) + " and " + std::to_string(order[i].second) +
                                  ")");
    }
  }
}

/// Whether any of values[from, from + 64) is an inf or a NaN: all exponent bits set, so that the magnitude's
/// bits plus the lowest exponent bit carry into the sign bit. Adds and ors of the bits, which the compiler
/// vectorises with the baseline instruction set (a compare per float it did not: the check runs on every
/// output, and took a tenth of the CPU of 1,000 endless river frames).
bool block_has_non_finite(const float* values) {
  std::uint32_t carry = 0;
  for (std::size_t b = 0; b < 64; ++b) carry |= (std::bit_cast<std::uint32_t>(values[b]) & 0x7fffffffu) + 0x00800000u;
  return (carry & 0x80000000u) != 0;
}

std::optional<std::string> first_non_finite_in(std::span<const float> values, std::size_t width, const char* what,
                                               std::span<const std::uint64_t> ids) {
  std::size_t k = 0;
  while (k + 64 <= values.size() && !block_has_non_finite(values.data() + k)) k += 64;
  for (; k < values.size(); ++k) {
    if (std::isfinite(values[k])) continue;
    const std::size_t i = k / width;
    std::string where =
        std::string(what) + " of particle " + std::to_string(i) + " (id " + std::to_string(ids[i]) + ")";
    if (width == 3) where += std::string(" ") + kAxis[k % 3];
    return where + " is " + describe_non_finite(values[k]);
  }
  return std::nullopt;
}

}  // namespace

Particles::Particles(ParticleFields fields)
    : origin_(fields.origin),
      time_(fields.time),
      ids_(std::move(fields.ids)),
      positions_(std::move(fields.positions)),
      velocities_(std::move(fields.velocities)),
      density_(std::move(fields.density)),
      weight_(std::move(fields.weight)) {
  const std::size_t n = ids_.size();
  if (n > std::numeric_limits<std::size_t>::max() / 3) throw std::invalid_argument("particles: too many ids");
  check_size("positions", positions_.size(), 3 * n, n, "3 per particle");
  check_size("velocities", velocities_.size(), 3 * n, n, "3 per particle");
  if (density_) check_size("density", density_->size(), n, n, "1 per particle");
  if (weight_) check_size("weight", weight_->size(), n, n, "1 per particle");
  check_unique_ids(ids_);
}

std::size_t Particles::bytes() const {
  return ids_.size() * sizeof(std::uint64_t) + (positions_.size() + velocities_.size()) * sizeof(float) +
         (density_ ? density_->size() * sizeof(float) : 0) + (weight_ ? weight_->size() * sizeof(float) : 0);
}

namespace {

/// A dataset's unit in the spirit of openPMD: `unit` says it, `unitSI` is the factor to SI (every
/// value here is SI already), so that a generic reader need not know this layout to scale it.
void describe(h5::Group& group, const std::string& dataset, const char* unit, const char* description) {
  group.set_dataset_attr(dataset, "unit", unit);
  group.set_dataset_attr(dataset, "unitSI", 1.0);
  group.set_dataset_attr(dataset, "description", description);
}

}  // namespace

// The attributes go into the cache's copy too: one layout for every file, and the cache keys
// hash the values, never the file bytes (a file's checksum is taken from the file as written).
void Particles::save_fields(h5::Group& group) const {
  const std::size_t n = ids_.size();
  group.set_attr("time", time_);
  group.write("origin", std::span<const double>(origin_));
  describe(group, "origin", "m", "the point the positions are offsets from, in double precision");
  group.write("ids", std::span<const std::uint64_t>(ids_));
  describe(group, "ids", "1", "particle ids, unique in a frame and stable over a particle's life");
  group.write("positions", std::span<const float>(positions_), {n, 3});
  describe(group, "positions", "m",
           "offsets from origin: a particle's position is origin + positions[i] (add them in double precision)");
  group.set_dataset_attr("positions", "offset_from", "origin");
  group.write("velocities", std::span<const float>(velocities_), {n, 3});
  describe(group, "velocities", "m/s", "velocities");
  if (density_) {
    group.write("density", std::span<const float>(*density_));
    describe(group, "density", "kg/m^3", "mass densities");
  }
  if (weight_) {
    group.write("weight", std::span<const float>(*weight_));
    describe(group, "weight", "1", "cross-fade weights in [0, 1]");
  }
}

void Particles::hash_fields(Hasher& hasher) const {
  for (double o : origin_) hasher.f64(o);
  hasher.f64(time_);
  hasher.u64s(ids_);
  hasher.f32s(positions_);
  hasher.f32s(velocities_);
  // A flag before each optional column, so that "absent" and "empty" differ.
  hasher.u64(density_ ? 1 : 0);
  if (density_) hasher.f32s(*density_);
  hasher.u64(weight_ ? 1 : 0);
  if (weight_) hasher.f32s(*weight_);
}

std::optional<std::string> Particles::find_non_finite() const {
  for (std::size_t k = 0; k < 3; ++k) {
    if (!std::isfinite(origin_[k])) return std::string("origin ") + kAxis[k] + " is " + describe_non_finite(origin_[k]);
  }
  if (!std::isfinite(time_)) return "time is " + describe_non_finite(time_);
  if (auto bad = first_non_finite_in(positions_, 3, "position", ids_)) return bad;
  if (auto bad = first_non_finite_in(velocities_, 3, "velocity", ids_)) return bad;
  if (density_) {
    if (auto bad = first_non_finite_in(*density_, 1, "density", ids_)) return bad;
  }
  if (weight_) {
    if (auto bad = first_non_finite_in(*weight_, 1, "weight", ids_)) return bad;
  }
  return std::nullopt;
}

std::string Particles::summary() const {
  std::string out = "particles " + std::to_string(size()) + " at t=" + format_number(time_) + " s";
  if (density_ || weight_) {
    out += " with ";
    out += density_ ? (weight_ ? "density, weight" : "density") : "weight";
  }
  out += ", origin (" + format_number(origin_[0]) + ", " + format_number(origin_[1]) + ", " +
         format_number(origin_[2]) + ")";
  return out;
}

ValuePtr Particles::load(const h5::Group& group) {
  const std::vector<std::size_t> ids_shape = group.shape("ids");
  if (ids_shape.size() != 1) corrupt(group, "particles 'ids' is not 1-D");
  const std::size_t n = ids_shape[0];
  const std::vector<std::size_t> xyz{n, 3};
  if (group.shape("positions") != xyz) corrupt(group, "particles 'positions' is not [" + std::to_string(n) + ",3]");
  if (group.shape("velocities") != xyz) corrupt(group, "particles 'velocities' is not [" + std::to_string(n) + ",3]");
  const std::vector<double> origin = group.read<double>("origin");
  if (origin.size() != 3) corrupt(group, "particles 'origin' does not hold 3 values");

  ParticleFields fields;
  fields.origin = {origin[0], origin[1], origin[2]};
  fields.time = group.attr_double("time");
  fields.ids = group.read<std::uint64_t>("ids");
  fields.positions = group.read<float>("positions");
  fields.velocities = group.read<float>("velocities");
  for (const char* name : {"density", "weight"}) {
    if (!group.has(name)) continue;
    if (group.shape(name) != std::vector<std::size_t>{n}) {
      corrupt(group, std::string("particles '") + name + "' is not [" + std::to_string(n) + "]");
    }
    (std::string(name) == "density" ? fields.density : fields.weight) = group.read<float>(name);
  }
  try {
    return std::make_shared<Particles>(std::move(fields));
  } catch (const std::invalid_argument& e) {
    corrupt(group, e.what());
  }
}

// ---- ParticleFrames

ParticleFrames::ParticleFrames(double fps, double start_time, std::vector<FramePtr> frames)
    : fps_(fps), start_time_(start_time), frames_(std::move(frames)) {
  if (!(std::isfinite(fps_) && fps_ > 0.0)) throw std::invalid_argument("particle_frames: fps must be positive");
  if (!std::isfinite(start_time_)) throw std::invalid_argument("particle_frames: start_time must be finite");
  for (std::size_t k = 0; k < frames_.size(); ++k) {
    if (!frames_[k]) throw std::invalid_argument("particle_frames: frame " + std::to_string(k) + " is null");
  }
}

std::string ParticleFrames::group_name(std::size_t k) {
  std::string digits = std::to_string(k);
  if (digits.size() < 6) digits.insert(0, 6 - digits.size(), '0');
  return "frame_" + digits;
}

std::size_t ParticleFrames::bytes() const {
  std::size_t total = sizeof(*this);
  for (const auto& f : frames_) total += f->bytes();
  return total;
}

void ParticleFrames::save_fields(h5::Group& group) const {
  group.set_attr("fps", fps_);
  group.set_attr("start_time", start_time_);
  group.set_attr("count", static_cast<std::int64_t>(frames_.size()));
  for (std::size_t k = 0; k < frames_.size(); ++k) {
    h5::Group g = group.create_group(group_name(k));
    frames_[k]->save(g);
  }
}

void ParticleFrames::hash_fields(Hasher& hasher) const {
  hasher.f64(fps_);
  hasher.f64(start_time_);
  hasher.u64(frames_.size());
  for (const auto& f : frames_) f->hash(hasher);
}

std::optional<std::string> ParticleFrames::find_non_finite() const {
  for (std::size_t k = 0; k < frames_.size(); ++k) {
    if (auto bad = frames_[k]->find_non_finite()) return "frame " + std::to_string(k) + ": " + *bad;
  }
  return std::nullopt;
}

std::string ParticleFrames::summary() const {
  std::size_t most = 0;
  for (const auto& f : frames_) most = std::max(most, f->size());
  return "particle_frames " + std::to_string(frames_.size()) + " at " + format_number(fps_) + " fps, up to " +
         std::to_string(most) + " particles";
}

ValuePtr ParticleFrames::load(const h5::Group& group) {
  const double fps = group.attr_double("fps");
  const double start = group.attr_double("start_time");
  const std::int64_t count = group.attr_int("count");
  if (count < 0) corrupt(group, "particle_frames 'count' is negative");
  std::vector<FramePtr> frames;
  frames.reserve(static_cast<std::size_t>(count));
  for (std::int64_t k = 0; k < count; ++k) {
    const std::string name = group_name(static_cast<std::size_t>(k));
    if (!group.has(name)) corrupt(group, "particle_frames is missing group '" + name + "'");
    frames.push_back(std::static_pointer_cast<const Particles>(Particles::load(group.open_group(name))));
  }
  try {
    return std::make_shared<ParticleFrames>(fps, start, std::move(frames));
  } catch (const std::invalid_argument& e) {
    corrupt(group, e.what());
  }
}

// ---- ParticlesBuilder

ParticlesBuilder& ParticlesBuilder::reserve(std::size_t n) {
  ids_.reserve(n);
  positions_.reserve(3 * n);
  velocities_.reserve(3 * n);
  return *this;
}

ParticlesBuilder& ParticlesBuilder::time(double t) {
  time_ = t;
  return *this;
}

ParticlesBuilder& ParticlesBuilder::origin(const std::array<double, 3>& o) {
  origin_ = o;
  return *this;
}

ParticlesBuilder& ParticlesBuilder::add(std::uint64_t id, const std::array<double, 3>& position,
                                        const std::array<double, 3>& velocity, std::optional<float> density,
                                        std::optional<float> weight) {
  ids_.push_back(id);
  positions_.insert(positions_.end(), position.begin(), position.end());
  for (double v : velocity) velocities_.push_back(static_cast<float>(v));
  if (density) density_.push_back(*density);
  if (weight) weight_.push_back(*weight);
  return *this;
}

Particles ParticlesBuilder::build() && {
  const std::size_t n = ids_.size();
  if (!density_.empty() && density_.size() != n) {
    throw std::invalid_argument("particles: density given for " + std::to_string(density_.size()) + " of " +
                                std::to_string(n) + " particles");
  }
  if (!weight_.empty() && weight_.size() != n) {
    throw std::invalid_argument("particles: weight given for " + std::to_string(weight_.size()) + " of " +
                                std::to_string(n) + " particles");
  }
  std::array<double, 3> origin{0.0, 0.0, 0.0};
  if (origin_) {
    origin = *origin_;
  } else if (n != 0) {
    for (std::size_t k = 0; k < 3; ++k) {
      double lo = std::numeric_limits<double>::infinity();
      double hi = -lo;
      for (std::size_t i = 0; i < n; ++i) {
        lo = std::min(lo, positions_[3 * i + k]);
        hi = std::max(hi, positions_[3 * i + k]);
      }
      const double centre = lo + 0.5 * (hi - lo);
      origin[k] = std::isfinite(centre) ? std::round(centre * 1024.0) / 1024.0 : 0.0;
    }
  }
  ParticleFields fields;
  fields.origin = origin;
  fields.time = time_;
  fields.ids = std::move(ids_);
  fields.positions.resize(3 * n);
  for (std::size_t i = 0; i < 3 * n; ++i) fields.positions[i] = static_cast<float>(positions_[i] - origin[i % 3]);
  fields.velocities = std::move(velocities_);
  if (!density_.empty()) fields.density = std::move(density_);
  if (!weight_.empty()) fields.weight = std::move(weight_);
  return Particles(std::move(fields));
}

}  // namespace spillway
