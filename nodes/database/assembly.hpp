// Assembling one endless frame from a database and an emission schedule (the
// FrameAssembly node's work, as a free function for the node and bench/).
#pragma once

#include <cstdint>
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
};
/// One per group of `db`, for `sequence`'s interval.
std::vector<SeamList> seam_lists(const GroupDB& db, const Sequence& sequence);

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
/// `seams`, from seam_lists of the same database and schedule, spares working the weights out again.
ParticleFields assemble_frame(const GroupDB& db, const Sequence& sequence, std::int64_t frame, double fade_frames,
                              SequenceCursor& cursor, AssemblyStats* stats = nullptr,
                              const std::vector<SeamList>* seams = nullptr);

}  // namespace spillway::database
