// Assembling one endless frame from a database and an emission schedule (the
// FrameAssembly node's work, as a free function for the node and bench/).
#pragma once

#include <cstdint>
#include <vector>

#include "group_db.hpp"
#include "sequence.hpp"
#include "spillway/particles.hpp"

namespace spillway::database {

struct AssemblyStats {
  std::size_t emissions_active = 0;
};

/// The particles of endless frame `frame` (>= 0): every emission k active at it
/// (its group's trajectories replayed with the capture instant at frame
/// round(k * interval), shifted so that frame 0 is in the steady state), each
/// particle at its recorded position (float offsets from the database origin,
/// copied as they are), velocity by central differences, weight fading in over
/// its first `fade_frames` frames in the emission and out over its last. Ids:
/// k * 2^24 + index in the group. `chain` may hold the schedule's groups from
/// emission 0 (Sequence::groups_until) for reuse across frames; it is extended as
/// needed. O(particles in the frame) plus O(new chain steps).
ParticleFields assemble_frame(const GroupDB& db, const Sequence& sequence, std::int64_t frame, double fade_frames,
                              std::vector<std::int64_t>& chain, AssemblyStats* stats = nullptr);

}  // namespace spillway::database
