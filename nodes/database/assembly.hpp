// Assembling one endless frame from a database and an emission schedule (the
// FrameAssembly node's work, as a free function for the node and bench/).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include "group_db.hpp"
#include "sequence.hpp"
#include "spillway/particles.hpp"

namespace spillway::database {

struct AssemblyStats {
  std::size_t emissions_active = 0;
};

/// The cross-fade weight of a particle that entered the capture box `entry` frames from its group's centre,
/// in an emission that shows `interval` frames of entry time: the window [-interval/2, interval/2] smoothed
/// by a ramp `overlap` frames long at each edge. Emissions `interval` apart sum to exactly 1 at every entry
/// time (a partition of unity), so where successive groups overlap the weighted density is the source's.
double seam_weight(double entry, double interval, double overlap);

/// How far a group's recorded frames reach before and after its centre (the maxima over the groups).
struct EmissionSpan {
  double before = 0.0, after = 0.0;
};
EmissionSpan emission_span(const GroupDB& db);

/// The standing water (GroupDB::layer) is replayed as a loop of its recorded rows: a period of
/// rows - 1 - F frames, F = min(15, rows / 4), the last F rows of one period cross-fading into the first F of
/// the next (in a closed loop, a whole number of periods per loop). Per frame, one or two copies: the row to
/// show (fractional in a loop), the copy's weight, and its tag (ids: kLayerIds | tag << 40 | index).
struct LayerCopy {
  double row = 0.0;
  float weight = 1.0f;
  std::uint64_t tag = 0;
};
inline constexpr std::uint64_t kLayerIds = std::uint64_t{1} << 63;
std::vector<LayerCopy> layer_copies(const GroupInfo& layer, const Sequence& sequence, std::int64_t frame);

/// A group's particles of non-zero cross-fade weight (seam_weight of their entry times), in index
/// order, with that weight: the same in every emission of the group, and most of a group's particles
/// have none (they belong to its margins, shown by the neighbouring emissions), so a run works
/// them out once (FrameAssembly keeps them) instead of for every particle of every emission.
struct SeamList {
  bool computed = false;  ///< false for a group without entry times (every particle counts, weight 1)
  std::vector<std::uint32_t> index;
  std::vector<double> weight;
  /// What a frame reads of each listed particle, side by side (one stream instead of four): its index,
  /// first and last row alive, weight as the frame multiplies it, and whether it fades in and out (its
  /// recording's ends are not the source particle's emission or removal, or the source's end is unknown).
  struct Particle {
    std::uint32_t index = 0, born = 0, dies = 0;
    float weight = 0.0f;
    bool fade_in = false, fade_out = false;
  };
  std::vector<Particle> particles;
};
/// One per group of `db`, for `sequence`'s interval.
std::vector<SeamList> seam_lists(const GroupDB& db, const Sequence& sequence);

/// The rows FrameAssembly shows, kept across the frames of a run: a row an emission shows is shown again
/// by the same emission in the next frame, and by the later emissions of the same group. Of each group only
/// the particles its seam list holds are kept (the others have no weight), and of those only the ones
/// alive at that row: for the river, about a quarter of each row. Memory: at most that part of the
/// database's trajectories and velocities, allocated per group when first shown and filled row by row as
/// frames show them (GroupDB::read_span: for a lazily loaded database,
/// pread() from the file, which needs no library lock, so frames read at once). Thread-safe; each row is
/// read once. A database built in memory is read in place (nothing is kept here).
class RowStore {
 public:
  RowStore(const GroupDB& db, const std::vector<SeamList>& seams);
  ~RowStore();
  RowStore(const RowStore&) = delete;
  RowStore& operator=(const RowStore&) = delete;
  /// Row r of group k (or GroupDB::kLayer): alive flags of all n particles, and trajectory and velocity
  /// (null without velocities) of some: particle i's position is trajectory + 3 (i - first), or, `compact`,
  /// only the seam list's particles alive in the row, in list order (the c-th of them at trajectory + 3 c).
  struct Rows {
    const float* trajectory = nullptr;
    const float* velocity = nullptr;
    const std::uint8_t* alive = nullptr;
    std::size_t first = 0;
    bool compact = false;
    const std::uint32_t* listed = nullptr;  ///< compact: the kept particles' places in the seam list, rising
    std::size_t count = 0;                  ///< compact: how many are kept
  };
  Rows row(std::size_t k, std::size_t r) const;
  /// Bytes of rows kept so far.
  std::size_t bytes() const { return bytes_.load(); }
  struct Slot;  // public for the helpers beside it (assembly.cpp)

 private:
  Slot& slot(std::size_t k) const;
  void measure(Slot& s, std::size_t k, std::size_t r) const;
  float* lay_out(Slot& s, std::size_t k) const;
  void fill(Slot& s, std::size_t k, std::size_t r, float* to) const;
  const GroupDB& db_;
  std::unique_ptr<Slot[]> slots_;  ///< the groups', then the layer's
  std::size_t count_ = 0;
  mutable std::atomic<std::size_t> bytes_{0};
};

/// Throws std::invalid_argument when the database's overlap margins are too narrow for the sequence's
/// interval and the database's cross-fade (an emission would show water its group does not hold).
void check_overlap(const GroupDB& db, const Sequence& sequence);

/// The emissions endless frame `frame` may show, first and last (a margin of one either side).
std::pair<std::int64_t, std::int64_t> emissions_at(const GroupDB& db, const Sequence& sequence, std::int64_t frame);

/// The particles of endless frame `frame` (>= 0): every emission k active at it
/// (its group's trajectories replayed with the group's centre at frame
/// k * interval, shifted so that frame 0 is in the steady state; between two
/// recorded frames positions and velocities are interpolated linearly), each
/// particle at its recorded position (float offsets from the database origin),
/// its simulated velocity (schema 1: central differences), and a weight: the
/// cross-fade seam_weight of its entry time, times a fade in over its first
/// `fade_frames` frames in the scene and out over its last. Particles of weight 0
/// are left out. Ids: e * 2^24 + index in the group, e = k (or k mod K for a
/// closed loop of K emissions). Schema-1 groups (no entry times) are placed at
/// whole frames round(k * interval) with weight 1, as before. `cursor` reads the
/// schedule (it may be reused across frames). O(particles in the frame) plus, for
/// a blocked schedule, O(block) per block entered (any frame alike), or, for a
/// sequential one, O(new chain steps).
/// `seams`, from seam_lists of the same database and schedule, spares working the weights out again;
/// `rows`, a RowStore of the same database and seams, keeps the rows read for the frames after.
ParticleFields assemble_frame(const GroupDB& db, const Sequence& sequence, std::int64_t frame, double fade_frames,
                              SequenceCursor& cursor, AssemblyStats* stats = nullptr,
                              const std::vector<SeamList>* seams = nullptr, const RowStore* rows = nullptr);

}  // namespace spillway::database
