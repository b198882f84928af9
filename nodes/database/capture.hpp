// What CaptureBox measures of a simulation (as free functions, for the node and its tests):
// when each particle entered the capture box, how steady the flow through the box is, and the
// groups' capture intervals (paper section 3.1, with steady capture and overlap margins).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "spillway/particles.hpp"

namespace spillway::database {

struct Box {
  std::array<double, 3> lower{}, upper{};
  bool contains(const std::array<double, 3>& x) const {
    for (int a = 0; a < 3; ++a)
      if (x[a] < lower[a] || x[a] > upper[a]) return false;
    return true;
  }
};

/// Per source frame: what passed the box.
struct BoxFlow {
  std::vector<double> in_flight;    ///< particles in the frame
  std::vector<double> entries;      ///< particles that entered the box for the first time, in (f - 1, f]
  std::vector<double> speed;        ///< mean speed of the particles in the box (0 when empty)
  /// Entry time of every particle that ever entered the box, in (fractional) frames: the instant its path
  /// crossed into the box, interpolated between the frame before and the first frame it is inside (or the
  /// frame after, for water that crossed the whole box between two frames: its path, a straight line
  /// between them, passed through it).
  std::unordered_map<std::uint64_t, double> entry;
  /// The last frame each particle that entered the box was seen in.
  std::unordered_map<std::uint64_t, std::int64_t> last_seen;
  /// Frames from entry to removal that 99% of the removed particles take (0 when none was removed).
  double travel_p99 = 0.0;
};

BoxFlow measure_box_flow(const ParticleFrames& frames, const Box& box);

/// Relative change of a quantity over a window: |mean of the second half - mean of the first| / overall mean.
double half_change(const std::vector<double>& v, std::size_t begin, std::size_t end);

struct Steadiness {
  double count = 0.0, flux = 0.0, speed = 0.0;  ///< half_change of in_flight, entries, speed
  double worst() const { return std::max(count, std::max(flux, speed)); }
};
Steadiness steadiness(const BoxFlow& flow, std::size_t begin, std::size_t end);

/// The first frame from which a window of `length` frames is steady within `tolerance` (and leaves `tail`
/// frames after it); when none is, the frame whose window is steadiest. `found` says which.
std::size_t steady_start(const BoxFlow& flow, std::size_t length, std::size_t tail, double tolerance, bool& found,
                         std::size_t from = 0);

}  // namespace spillway::database
