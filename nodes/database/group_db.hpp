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
//     dataset   "born", "dies"   i32 [n]: each particle's first and last row alive (schema 3; derived from
//                                alive, stored so that a frame reads the alive rows it shows, not all of them;
//                                a particle never alive has born = frames, dies = 0)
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
// Schema 2 files (no born, dies) load as they did: the outline reads the whole alive array to derive them.
//
// A database loaded from a file (a cache entry, or a GroupDB node's `file`) is read lazily: load()
// reads the attributes and dataset shapes only, and keeps the file open (h5::Group::reopen) for as
// long as the value lives. A group's arrays are read when a consumer first asks for them: groups(),
// group(k) and layer() read whole groups; the per-frame path (FrameAssembly) reads a group's ids,
// entry, born and dies (outline; schema 2: the whole alive array instead of born and dies), the rows of
// alive its frames show (alive_row), and only the parts of the rows of trajectory and velocity they show
// (read_span: with pread() at the datasets' offsets where they are contiguous and unfiltered float32,
// so that frames read at once without the HDF5 lock; through HDF5, row(), otherwise), and keeps them
// itself (RowStore, assembly.hpp).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::database {

inline constexpr std::int64_t kGroupDbSchemaVersion = 3;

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

/// What a group is without its arrays (a lazily loaded database knows it from the file's attributes
/// and dataset shapes before reading any of them).
struct GroupInfo {
  std::int64_t capture_frame = 0;
  std::int64_t first_frame = 0;
  std::size_t particles = 0;
  std::size_t frames = 0;
  double duration = 0.0;
  bool has_entry = false, has_core = false, has_velocity = false;
  bool has_lifetimes = false;  ///< born and dies stored (schema 3)
  std::int64_t last_frame() const { return first_frame + static_cast<std::int64_t>(frames) - 1; }
  /// The bytes its arrays take in memory (what Group's vectors hold once read).
  std::size_t bytes() const;
};

/// One recorded row of a group: n particles' positions (offsets from the origin), velocities and
/// alive flags.
struct GroupRow {
  const float* trajectory = nullptr;  ///< n * 3
  const float* velocity = nullptr;    ///< n * 3, m/s; null in a schema-1 group
  const std::uint8_t* alive = nullptr;  ///< n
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
  ~GroupDB() override;
  GroupDB(const GroupDB&) = delete;
  GroupDB& operator=(const GroupDB&) = delete;
  /// The size of the whole database in memory, read or not: what an eager load held, and what a lazy
  /// one holds at most once every group has been read (the memory budget counts it at that size). The
  /// rows the per-frame path reads of a group that is later read whole too are not counted again.
  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  /// Reads the metadata and keeps the file open; the arrays are read on first use (see the layout
  /// above). Throws h5 errors (corrupt entry) on a wrong shape, and std::runtime_error naming the file
  /// on a wrong type or schema version. A group that cannot be read when it is first used (the file
  /// damaged since) throws std::runtime_error naming the file and the group then, each time it is asked for.
  static ValuePtr load(const h5::Group& group);

  const std::array<double, 3>& origin() const { return origin_; }
  const std::array<double, 3>& box_lower() const { return box_lower_; }
  const std::array<double, 3>& box_upper() const { return box_upper_; }
  double fps() const { return fps_; }
  const std::string& source() const { return source_; }
  /// Every group, whole: reads all of them from a lazily loaded file first (once; thread-safe).
  const std::vector<Group>& groups() const;
  std::size_t group_count() const { return groups_.size(); }
  /// Refers to the standing water in info(), outline() and row().
  static constexpr std::size_t kLayer = std::numeric_limits<std::size_t>::max();
  /// Group k's metadata (k < group_count(), or kLayer when has_layer()); reads nothing.
  const GroupInfo& info(std::size_t k) const;
  /// Group k whole (read on first use; thread-safe).
  const Group& group(std::size_t k) const;
  /// What the per-frame path needs of group k (or kLayer) besides its rows, read on first use
  /// (thread-safe): its ids, entry, born and dies, and the metadata fields. The other arrays may be empty
  /// here (so frames(), is_alive(), is_core(), position(), velocity_at() and has_velocity()
  /// are not to be used; info() has the counts): read rows with row(), whole groups with group().
  const Group& outline(std::size_t k) const;
  /// Row r of group k's (or kLayer's) trajectory, velocity and alive, read on first use with the rows
  /// beside it (thread-safe); the pointers stay valid while the database lives.
  GroupRow row(std::size_t k, std::size_t r) const;
  /// Row r of group k's (or kLayer's) alive flags (n of them), read on first use (thread-safe): by itself
  /// (schema 3, checked against born and dies), or with the outline (schema 2).
  const std::uint8_t* alive_row(std::size_t k, std::size_t r) const;
  /// Particles [first, first + count) of row r of group k's (or kLayer's) trajectory and velocity, copied
  /// into `trajectory` and `velocity` (3 * count floats each; velocity unused without has_velocity), kept
  /// nowhere here: for a consumer that keeps what it needs itself (FrameAssembly's RowStore). A lazily
  /// loaded database reads them from its file, with pread() straight at their offset where the datasets are
  /// contiguous and unfiltered (no library lock: threads read at once), through HDF5 (row()) otherwise;
  /// checked finite. Thread-safe; throws std::runtime_error naming the file and the group, as row() does.
  void read_span(std::size_t k, std::size_t r, std::size_t first, std::size_t count, float* trajectory,
                 float* velocity) const;
  /// True for a database read lazily from a file (rows come from read_span); false for one in memory.
  bool reads_file() const { return lazy_ != nullptr; }
  /// Bytes read_span has read straight from the file, without HDF5 (0 where it could not).
  std::size_t bytes_read_raw() const;
  /// Bytes read from the file so far (0 for a database built in memory): how far a lazy load has gone.
  std::size_t bytes_read() const;
  /// Mean number of frames between successive captures (0 with fewer than two groups).
  double mean_capture_interval() const;
  const OverlapInfo& overlap() const { return overlap_; }
  /// The standing water no group holds (see the layout above), whole; null when there is none.
  const Group* layer() const;
  bool has_layer() const { return layer_.has_value(); }
  /// True when every group has entry times (a schema-2 database built with overlap margins).
  bool has_entry_times() const;

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  static void save_group(h5::Group& out, const Group& g);
  struct Lazy;  // the open file and what has been read of it (group_db.cpp)
  GroupDB(std::array<double, 3> origin, std::array<double, 3> box_lower, std::array<double, 3> box_upper, double fps,
          std::string source, OverlapInfo overlap, std::vector<GroupInfo> infos, std::unique_ptr<Lazy> lazy);
  static GroupInfo read_info(const h5::Group& in, std::int64_t version);
  Group& slot_group(std::size_t k) const;
  std::size_t slot_index(std::size_t k) const;
  void read_outline(std::size_t k) const;
  const std::uint8_t* read_alive_row(std::size_t k, std::size_t r) const;
  void read_whole(std::size_t k) const;
  void read_all() const;

  std::array<double, 3> origin_, box_lower_, box_upper_;
  double fps_;
  std::string source_;
  // Filled in place by the lazy loader, one group at a time, never resized: a group's arrays are
  // written once, before its stage in lazy_ says so, and read only after.
  mutable std::vector<Group> groups_;
  OverlapInfo overlap_;
  mutable std::optional<Group> layer_;
  std::vector<GroupInfo> infos_;  ///< the groups', then the layer's
  std::unique_ptr<Lazy> lazy_;    ///< null for a database built in memory
};

}  // namespace spillway::database
