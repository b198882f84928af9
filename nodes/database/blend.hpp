// Blending two particle databases (paper section 3.4): the flow of database A
// switches, at the capture box, to the flow of database B.
//
// B is translated so that the two capture boxes coincide (A's box centre minus
// B's box centre; positions are float offsets from each database's origin, so
// the translation is applied as origin_B - origin_A + that difference, in
// double). Each group of A is paired with the group of B of least matching cost
// (paper Eq. 1: the exact minimum-cost matching of squared distances between
// the capture positions, assignment.hpp; rectangular when the sizes differ, the
// smaller set matched into the larger). The particle correspondences of that
// matching define each blended trajectory, with t = row - A's capture row:
//
//   t <= 0           A's trajectory (A's rows before and at the capture)
//   0 < t < window   (1 - w(t / window)) A(t) + w(t / window) B'(t),
//                    B' = the matched B particle, translated, time-aligned at B's capture row
//   t >= window      B'(t), until B's trajectory's rows end
//
// w is linear (the paper; the velocity jumps at both ends of the window) or
// smoothstep 3s^2 - 2s^3 (velocity continuous at both ends). In the window, A(t)
// past the last row A's particle was alive in (a particle removed soon after the
// capture, as at the curved pipe's end) is extrapolated at its last recorded
// velocity, so the blend has no kink where A's record stops. Rows past the end of
// B's recorded trajectory hold its last position (as GroupDB does after a
// particle's removal). Alive: A's before and at the capture, A's or B's in the
// window, B's after it.
//
// Sizes: when A's group has more particles than the chosen B group, the A
// particles left unmatched keep following A's trajectory (alive as in A). When B's
// group is the larger, its unmatched particles are not used. The output group has
// A's particles: A's ids, capture frame, first frame and velocity at capture; its
// rows run from A's first frame to the end of A's trajectory or of the longest B
// continuation, whichever is later. The output database has A's origin, box and
// frame rate, so the sequencer and FrameAssembly use it as any database.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "group_db.hpp"

namespace spillway::database {

enum class BlendWeight { Linear, Smooth };

/// How a particle travels in the window: `Lerp`, the paper's (1 - w) A(t) + w B'(t), which follows A's
/// path for a while (A's path may run through B's solids); `Offset`, B'(t) + (1 - w) (A(0) - B'(0)): B's
/// path from the switch on, with the offset at the switch decaying to 0, so the particle goes where B's
/// water goes (around B's solids) and arrives on B's path at the window's end.
enum class BlendPath { Lerp, Offset };

struct BlendOptions {
  int window = 10;                          ///< frames of the blend, >= 1
  BlendWeight weight = BlendWeight::Smooth;
  BlendPath path = BlendPath::Offset;
};

/// The blend weight at s = t / window, clamped to [0, 1].
double blend_weight(BlendWeight weight, double s);

/// The acceleration spike at the blend window's ends (see measure_acceleration_spike).
struct AccelerationSpike {
  double start = 0.0;     ///< max over particles of |x(c+1) - 2x(c) + x(c-1)|, c = the capture row, m / frame^2
  double end = 0.0;       ///< the same at row c + window
  /// The same statistic elsewhere: the median, over every group's other rows, of the row's max over its
  /// particles (so a ratio of 1 is no spike; a particle counts in a row when alive in all three rows).
  double baseline = 0.0;
  double start_ratio = 0.0;  ///< start / baseline (+inf when baseline is 0 and start is not; 1 when both are 0)
  double end_ratio = 0.0;    ///< end / baseline
};

/// Second differences of every particle's trajectory in every group of `db`: their max over particles at
/// each group's capture row (the window's start) and `window` rows after it (its end), against the median
/// of the same per-row max over all other rows.
AccelerationSpike measure_acceleration_spike(const GroupDB& db, int window);

struct BlendStats {
  std::size_t matched_groups = 0;            ///< groups of A given a partner (all of them)
  std::size_t matched_particles = 0;         ///< particles that switch to B
  std::size_t unmatched_particles = 0;       ///< A particles left following A (A's group larger than B's)
  std::vector<std::int64_t> partner;         ///< per group of A, the index of its group of B
  std::vector<double> cost;                  ///< per group of A, the matching cost to that group (m^2)
  double seconds = 0.0;                      ///< wall time of blend_databases
  AccelerationSpike spike;                   ///< of the blended database
};

/// Blends A into B (see the file comment). Throws std::invalid_argument naming both values on
/// different frame rates, capture boxes of different sizes (more than 1e-6 relative on an axis),
/// an empty database, or a window < 1.
std::shared_ptr<GroupDB> blend_databases(const GroupDB& a, const GroupDB& b, const BlendOptions& options,
                                         BlendStats* stats = nullptr);

}  // namespace spillway::database
