// The particle database (paper section 3.1): groups of particles captured in a
// box, with each particle's whole trajectory. A value type of its own, so that
// a database is cached, hashed, written and loaded like any value.
//
// HDF5 layout (GroupDB::save), in the value's group (docs/formats.md):
//   attribute "type"            "group_db"
//   attribute "schema_version"  i64, kGroupDbSchemaVersion
//   attribute "fps"             f64, frames per second of the source simulation
//   attribute "source"          string, the content hash of the source particle frames
//   dataset   "origin"          f64 [3]: positions below are float32 offsets from it (the box centre)
//   dataset   "box_lower", "box_upper"  f64 [3]: the capture box, absolute, metres
//   groups    "group_000000", ...: one per group, in capture order, each with
//     attribute "capture_frame"  i64: the source frame the group formed in
//     attribute "first_frame"    i64: the source frame of trajectory row 0
//     dataset   "ids"            u64 [n]: the particles' ids in the source simulation
//     dataset   "trajectory"     f32 [frames, n, 3]: offsets from origin, m; rows first_frame..first_frame+frames-1
//     dataset   "alive"          u8  [frames, n]: 1 where the particle existed in that frame
//     dataset   "velocity_at_capture"  f32 [n, 3], m/s
//     attribute "duration"       f64: frames of entry time the group's own water spans (its capture interval)
//     dataset   "entry"          f32 [n]: when the particle entered the capture box, in frames, relative to the
//                                centre of the group's capture interval (schema 2)
//     dataset   "core"           u8 [n]: 1 for the group's own water (entered within its capture interval), 0 for
//                                the overlap margin around it (the neighbouring water, kept for the cross-fade)
//     dataset   "velocity"       f32 [frames, n, 3]: the simulated velocities, m/s (schema 2)
//   attribute "overlap_frames"  f64: the cross-fade length the margins were sized for (schema 2)
//   attribute "margin_frames"   f64: every group holds the water that entered within this many frames of its centre
//   attribute "capture_start"   i64: the first source frame of the capture window (the steady reference)
//   attribute "source_last_frame" i64: the source's last frame (-1: unknown); recordings that end there were cut short
//   group     "layer" (optional): the standing water, laid out as a group (ids, trajectory, alive, velocity;
//             first_frame = capture_start): water that is in the scene over the whole capture window and the
//             rest of the simulation, but entered the box before the capture (or never), so no group holds it;
//             FrameAssembly replays it as a loop of its frames with a cross-fade at the wrap
// A particle's positions at capture are trajectory row (capture_frame - first_frame).
// Schema 1 files (no entry, core, velocity) load as groups that are all core, with velocities from positions.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::database {

inline constexpr std::int64_t kGroupDbSchemaVersion = 2;

struct Group {
  std::int64_t capture_frame = 0;
  std::int64_t first_frame = 0;
  std::vector<std::uint64_t> ids;            ///< n
  std::vector<float> trajectory;             ///< frames * n * 3, offsets from the database origin
  std::vector<std::uint8_t> alive;           ///< frames * n
  std::vector<float> velocity_at_capture;    ///< n * 3
  /// Schema 2 (empty in a schema-1 group): entry time relative to the group's centre (frames), core flag,
  /// and the simulated velocities (frames * n * 3).
  std::vector<float> entry;                  ///< n
  std::vector<std::uint8_t> core;            ///< n
  std::vector<float> velocity;               ///< frames * n * 3, m/s
  double duration = 0.0;                     ///< frames of entry time the group's core spans (0: unknown)
  /// Derived (not stored): each particle's first and last row alive; set by GroupDB.
  std::vector<std::uint32_t> born, dies;

  std::size_t size() const { return ids.size(); }
  std::size_t frames() const { return ids.empty() ? 0 : alive.size() / ids.size(); }
  std::int64_t last_frame() const { return first_frame + static_cast<std::int64_t>(frames()) - 1; }
  /// Row of the capture frame in trajectory/alive.
  std::size_t capture_row() const { return static_cast<std::size_t>(capture_frame - first_frame); }
  const float* position(std::size_t row, std::size_t particle) const { return &trajectory[3 * (row * size() + particle)]; }
  bool is_alive(std::size_t row, std::size_t particle) const { return alive[row * size() + particle] != 0; }
  bool has_entry() const { return !entry.empty(); }
  bool is_core(std::size_t particle) const { return core.empty() || core[particle] != 0; }
  bool has_velocity() const { return !velocity.empty(); }
  const float* velocity_at(std::size_t row, std::size_t particle) const { return &velocity[3 * (row * size() + particle)]; }
};

/// How a database's groups overlap (schema 2; all zero for a schema-1 database).
struct OverlapInfo {
  double overlap_frames = 0.0;  ///< the cross-fade length the margins were sized for
  double margin_frames = 0.0;   ///< each group holds the water that entered within this of its centre
  std::int64_t capture_start = 0;  ///< first source frame of the capture window
  /// The source simulation's last frame (-1: unknown): a recording that ends there was cut short by the
  /// end of the simulation, not ended by the particle's removal.
  std::int64_t source_last_frame = -1;
};

class GroupDB final : public TypedValue<GroupDB> {
 public:
  static constexpr const char* kTypeName = "group_db";
  GroupDB(std::array<double, 3> origin, std::array<double, 3> box_lower, std::array<double, 3> box_upper, double fps,
          std::string source, std::vector<Group> groups, OverlapInfo overlap = {},
          std::optional<Group> layer = std::nullopt);
  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  /// Throws h5 errors (corrupt entry) on a wrong shape, and std::runtime_error
  /// naming the file on a wrong type or schema version.
  static ValuePtr load(const h5::Group& group);

  const std::array<double, 3>& origin() const { return origin_; }
  const std::array<double, 3>& box_lower() const { return box_lower_; }
  const std::array<double, 3>& box_upper() const { return box_upper_; }
  double fps() const { return fps_; }
  const std::string& source() const { return source_; }
  const std::vector<Group>& groups() const { return groups_; }
  /// Mean number of frames between successive captures (0 with fewer than two groups).
  double mean_capture_interval() const;
  const OverlapInfo& overlap() const { return overlap_; }
  /// The standing water no group holds (see the layout above); null when there is none.
  const Group* layer() const { return layer_ ? &*layer_ : nullptr; }
  /// True when every group has entry times (a schema-2 database built with overlap margins).
  bool has_entry_times() const;

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  static void save_group(h5::Group& out, const Group& g);
  static Group load_group(const h5::Group& in, std::int64_t version);
  static std::size_t group_bytes(const Group& g);

  std::array<double, 3> origin_, box_lower_, box_upper_;
  double fps_;
  std::string source_;
  std::vector<Group> groups_;
  OverlapInfo overlap_;
  std::optional<Group> layer_;
};

}  // namespace spillway::database
