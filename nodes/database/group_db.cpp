// The group_db value type (layout in group_db.hpp).
#include "group_db.hpp"

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <numeric>
#include <stdexcept>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway::database {

namespace {

std::string group_name(std::size_t k) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "group_%06zu", k);
  return buffer;
}

void check_group(const Group& g, std::size_t k) {
  const std::size_t n = g.ids.size();
  const std::string which = "group " + std::to_string(k);
  if (n == 0) throw std::invalid_argument(which + " has no particles");
  if (g.alive.size() % n != 0 || g.alive.empty()) throw std::invalid_argument(which + ": alive is not frames x n");
  const std::size_t frames = g.alive.size() / n;
  if (g.trajectory.size() != 3 * frames * n) throw std::invalid_argument(which + ": trajectory is not frames x n x 3");
  if (g.velocity_at_capture.size() != 3 * n) throw std::invalid_argument(which + ": velocity_at_capture is not n x 3");
  if (!g.entry.empty() && g.entry.size() != n) throw std::invalid_argument(which + ": entry is not n");
  if (!g.core.empty() && g.core.size() != n) throw std::invalid_argument(which + ": core is not n");
  if (!g.velocity.empty() && g.velocity.size() != 3 * frames * n) throw std::invalid_argument(which + ": velocity is not frames x n x 3");
  if (!(std::isfinite(g.duration) && g.duration >= 0.0)) throw std::invalid_argument(which + ": duration must be >= 0");
  if (g.capture_frame < g.first_frame || g.capture_frame >= g.first_frame + static_cast<std::int64_t>(frames)) {
    throw std::invalid_argument(which + ": capture_frame outside its trajectory");
  }
}

std::array<double, 3> read3(const h5::Group& group, const char* name) {
  const auto v = group.read<double>(name);
  if (v.size() != 3) throw_load_error("group database", group.where(), std::string("'") + name + "' does not hold 3 numbers");
  return {v[0], v[1], v[2]};
}

}  // namespace

GroupDB::GroupDB(std::array<double, 3> origin, std::array<double, 3> box_lower, std::array<double, 3> box_upper,
                 double fps, std::string source, std::vector<Group> groups, OverlapInfo overlap,
                 std::optional<Group> layer)
    : origin_(origin), box_lower_(box_lower), box_upper_(box_upper), fps_(fps), source_(std::move(source)),
      groups_(std::move(groups)), overlap_(overlap), layer_(std::move(layer)) {
  if (!(std::isfinite(fps_) && fps_ > 0.0)) throw std::invalid_argument("group database: fps must be positive");
  if (layer_ && layer_->ids.empty()) layer_.reset();
  std::vector<Group*> all;
  for (Group& g : groups_) all.push_back(&g);
  if (layer_) all.push_back(&*layer_);
  for (std::size_t k = 0; k < all.size(); ++k) {
    Group& g = *all[k];
    check_group(g, k);
    const std::size_t n = g.size(), rows = g.frames();
    g.born.assign(n, static_cast<std::uint32_t>(rows));
    g.dies.assign(n, 0);
    for (std::size_t r = 0; r < rows; ++r) {
      for (std::size_t i = 0; i < n; ++i) {
        if (!g.alive[r * n + i]) continue;
        g.born[i] = std::min(g.born[i], static_cast<std::uint32_t>(r));
        g.dies[i] = static_cast<std::uint32_t>(r);
      }
    }
  }
}

std::size_t GroupDB::bytes() const {
  std::size_t total = sizeof(*this) + source_.size();
  for (const Group& g : groups_) total += group_bytes(g);
  if (layer_) total += group_bytes(*layer_);
  return total;
}

std::size_t GroupDB::group_bytes(const Group& g) {
  return g.ids.size() * 8 + g.trajectory.size() * 4 + g.alive.size() + g.velocity_at_capture.size() * 4 +
         g.entry.size() * 4 + g.core.size() + g.velocity.size() * 4;
}

namespace {
/// Units in the spirit of openPMD, as the particle files carry them (docs/formats.md): `unit`,
/// `unitSI` (the factor to SI; 1 here, or none for frames) and a description.
void describe(h5::Group& group, const std::string& dataset, const char* unit, const char* description) {
  group.set_dataset_attr(dataset, "unit", unit);
  if (std::string(unit) != "frames") group.set_dataset_attr(dataset, "unitSI", 1.0);
  group.set_dataset_attr(dataset, "description", description);
}
}  // namespace

void GroupDB::save_fields(h5::Group& group) const {
  group.set_attr("schema_version", kGroupDbSchemaVersion);
  group.set_attr("fps", fps_);
  group.set_attr("source", source_);
  group.write("origin", std::span<const double>(origin_));
  group.write("box_lower", std::span<const double>(box_lower_));
  group.write("box_upper", std::span<const double>(box_upper_));
  describe(group, "origin", "m", "the database's origin: trajectories are float offsets from it");
  describe(group, "box_lower", "m", "the capture box's lower corner (absolute)");
  describe(group, "box_upper", "m", "the capture box's upper corner (absolute)");
  group.set_attr("groups", static_cast<std::int64_t>(groups_.size()));
  group.set_attr("overlap_frames", overlap_.overlap_frames);
  group.set_attr("margin_frames", overlap_.margin_frames);
  group.set_attr("capture_start", overlap_.capture_start);
  group.set_attr("source_last_frame", overlap_.source_last_frame);
  for (std::size_t k = 0; k < groups_.size(); ++k) {
    h5::Group out = group.create_group(group_name(k));
    save_group(out, groups_[k]);
  }
  if (layer_) {
    h5::Group out = group.create_group("layer");
    save_group(out, *layer_);
  }
}

void GroupDB::save_group(h5::Group& out, const Group& g) {
    out.set_attr("capture_frame", g.capture_frame);
    out.set_attr("first_frame", g.first_frame);
    const std::size_t n = g.size(), frames = g.frames();
    out.write("ids", std::span<const std::uint64_t>(g.ids));
    out.write("trajectory", std::span<const float>(g.trajectory), {frames, n, 3});
    out.write("alive", std::span<const std::uint8_t>(g.alive), {frames, n});
    out.write("velocity_at_capture", std::span<const float>(g.velocity_at_capture), {n, 3});
    out.set_attr("duration", g.duration);
    if (g.has_entry()) out.write("entry", std::span<const float>(g.entry));
    if (!g.core.empty()) out.write("core", std::span<const std::uint8_t>(g.core));
    if (g.has_velocity()) out.write("velocity", std::span<const float>(g.velocity), {frames, n, 3});
    describe(out, "ids", "1", "the particles' ids in the source simulation");
    describe(out, "trajectory", "m", "positions [frame, particle, xyz], offsets from the database's origin");
    out.set_dataset_attr("trajectory", "offset_from", "origin");
    describe(out, "alive", "1", "1 where the particle is in the scene at that frame");
    describe(out, "velocity_at_capture", "m/s", "each particle's velocity at the group's capture");
    if (g.has_entry()) describe(out, "entry", "frames", "when each particle entered the capture box, frames from the group's centre");
    if (!g.core.empty()) describe(out, "core", "1", "1 for the group's own water (its interval), 0 for its margins");
    if (g.has_velocity()) describe(out, "velocity", "m/s", "velocities [frame, particle, xyz]");
}

void GroupDB::hash_fields(Hasher& hasher) const {
  hasher.u64(static_cast<std::uint64_t>(kGroupDbSchemaVersion)).f64(fps_).str(source_);
  for (double v : origin_) hasher.f64(v);
  for (double v : box_lower_) hasher.f64(v);
  for (double v : box_upper_) hasher.f64(v);
  hasher.u64(groups_.size()).f64(overlap_.overlap_frames).f64(overlap_.margin_frames).i64(overlap_.capture_start);
  hasher.i64(overlap_.source_last_frame);
  std::vector<const Group*> all;
  for (const Group& g : groups_) all.push_back(&g);
  if (layer_) all.push_back(&*layer_);
  hasher.u64(layer_ ? 1 : 0);
  for (const Group* gp : all) {
    const Group& g = *gp;
    hasher.f64(g.duration).f32s(g.entry).f32s(g.velocity).u64(g.core.size());
    hasher.bytes(g.core.data(), g.core.size());
    hasher.i64(g.capture_frame).i64(g.first_frame);
    hasher.u64s(g.ids);
    hasher.f32s(g.trajectory);
    hasher.f32s(g.velocity_at_capture);
    hasher.u64(g.alive.size());
    hasher.bytes(g.alive.data(), g.alive.size());
  }
}

std::optional<std::string> GroupDB::find_non_finite() const {
  for (std::size_t k = 0; k < groups_.size(); ++k) {
    for (float v : groups_[k].trajectory) {
      if (!std::isfinite(v)) return "group " + std::to_string(k) + " has a non-finite trajectory position";
    }
    for (float v : groups_[k].velocity) {
      if (!std::isfinite(v)) return "group " + std::to_string(k) + " has a non-finite velocity";
    }
  }
  if (layer_) {
    for (float v : layer_->trajectory)
      if (!std::isfinite(v)) return std::string("the standing water has a non-finite position");
  }
  return std::nullopt;
}

std::string GroupDB::summary() const {
  std::size_t particles = 0;
  for (const Group& g : groups_) particles += g.size();
  return "group_db " + std::to_string(groups_.size()) + " groups, " + std::to_string(particles) + " particles" +
         (layer_ ? ", standing water " + std::to_string(layer_->size()) : std::string());
}

bool GroupDB::has_entry_times() const {
  if (groups_.empty()) return false;
  for (const Group& g : groups_)
    if (!g.has_entry()) return false;
  return true;
}

double GroupDB::mean_capture_interval() const {
  double sum = 0.0;
  bool durations = !groups_.empty();
  for (const Group& g : groups_) {
    durations = durations && g.duration > 0.0;
    sum += g.duration;
  }
  if (durations) return sum / static_cast<double>(groups_.size());
  if (groups_.size() < 2) return 0.0;
  return static_cast<double>(groups_.back().capture_frame - groups_.front().capture_frame) /
         static_cast<double>(groups_.size() - 1);
}

Group GroupDB::load_group(const h5::Group& in, std::int64_t version) {
  Group g;
  g.capture_frame = in.attr_int("capture_frame");
  g.first_frame = in.attr_int("first_frame");
  g.ids = in.read<std::uint64_t>("ids");
  const std::size_t n = g.ids.size();
  const auto shape = in.shape("trajectory");
  if (shape.size() != 3 || shape[1] != n || shape[2] != 3) throw_load_error("group database", in.where(), "'trajectory' is not [frames, n, 3]");
  if (in.shape("alive") != std::vector<std::size_t>{shape[0], n}) throw_load_error("group database", in.where(), "'alive' is not [frames, n]");
  g.trajectory = in.read<float>("trajectory");
  g.alive = in.read<std::uint8_t>("alive");
  g.velocity_at_capture = in.read<float>("velocity_at_capture");
  if (version >= 2) {
    g.duration = in.attr_double("duration");
    if (in.has("entry")) g.entry = in.read<float>("entry");
    if (in.has("core")) g.core = in.read<std::uint8_t>("core");
    if (in.has("velocity")) {
      if (in.shape("velocity") != shape) throw_load_error("group database", in.where(), "'velocity' is not [frames, n, 3]");
      g.velocity = in.read<float>("velocity");
    }
  }
  return g;
}

ValuePtr GroupDB::load(const h5::Group& group) {
  if (!group.has_attr("type") || group.attr_string("type") != type()) {
    throw_load_error("group database", group.where(), "is not a group database (attribute 'type' is not 'group_db')");
  }
  if (!group.has_attr("schema_version")) throw_load_error("group database", group.where(), "has no 'schema_version'");
  const std::int64_t version = group.attr_int("schema_version");
  if (version != kGroupDbSchemaVersion && version != 1) {
    throw_load_error("group database", group.where(), "has schema version " + std::to_string(version) + ", this build reads version " +
                           std::to_string(kGroupDbSchemaVersion) + "; rebuild the database with this build");
  }
  const std::int64_t count = group.attr_int("groups");
  // The count is checked against the groups the file holds before anything is sized by it.
  if (count < 0 || (count > 0 && !group.has(group_name(static_cast<std::size_t>(count - 1))))) {
    throw_load_error("group database", group.where(), "says it holds " + std::to_string(count) + " groups, but '" +
                           group_name(static_cast<std::size_t>(std::max<std::int64_t>(count - 1, 0))) +
                           "' is missing (truncated, or not written by a Writer)");
  }
  // The last name alone proves little: a 38 KB file holding just 'group_009999999' would have
  // 1e7 groups sized before the first missing one is found. The groups must all be there.
  std::size_t held = 0;
  for (const std::string& child : group.children()) held += child.rfind("group_", 0) == 0 ? 1 : 0;
  if (held != static_cast<std::uint64_t>(count)) {
    throw_load_error("group database", group.where(), "says it holds " + std::to_string(count) + " groups, but " +
                                                          std::to_string(held) + " are in the file (truncated, or not written by a Writer)");
  }
  std::vector<Group> groups;
  groups.reserve(held);
  for (std::size_t k = 0; k < held; ++k) {
    const std::string name = group_name(k);
    if (!group.has(name)) throw_load_error("group database", group.where(), "is missing '" + name + "' (truncated?)");
    groups.push_back(load_group(group.open_group(name), version));
  }
  std::optional<Group> layer;
  if (version >= 2 && group.has("layer")) layer = load_group(group.open_group("layer"), version);
  OverlapInfo overlap;
  if (version >= 2) {
    overlap.overlap_frames = group.attr_double("overlap_frames");
    overlap.margin_frames = group.attr_double("margin_frames");
    overlap.capture_start = group.attr_int("capture_start");
    if (group.has_attr("source_last_frame")) overlap.source_last_frame = group.attr_int("source_last_frame");
  }
  try {
    return std::make_shared<GroupDB>(read3(group, "origin"), read3(group, "box_lower"), read3(group, "box_upper"),
                                     group.attr_double("fps"), group.attr_string("source"), std::move(groups), overlap,
                                     std::move(layer));
  } catch (const std::invalid_argument& e) {
    throw_load_error("group database", group.where(), e.what());
  }
}

SPILLWAY_REGISTER_VALUE_TYPE(GroupDB, "A particle database: captured groups with their trajectories (group_db.hpp).");

}  // namespace spillway::database
