// The SPHSolver's scene checked against its own geometry before anything is
// simulated, and its start prepared (issue 13, item 4): where a sample lies
// relative to a container primitive (so a block or inlet that reaches through a
// wall is trimmed, not left to fall outside), which lattice points two blocks
// share, the speed checks against expected_max_speed and the WCSPH speed of
// sound, and the relaxation of jittered blocks before t = 0.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "scene.hpp"
#include "solver.hpp"

namespace spillway::sph {

/// Where a point lies relative to a container primitive.
enum class ContainerSide {
  inside,          ///< in the fluid region the walls bound (a box container's extends upwards: open top)
  outside,         ///< beside the fluid region where the walls are: in a wall's shell or behind it
  beyond_open_end  ///< past an open end (channel, ledge and pipe ends): neither, water may leave there
};

/// The fluid region of a container primitive (box_container, open_channel, ledge,
/// pipe, curved_pipe) as shapes.hpp samples its walls:
///  - box_container: inside when lower <= x, y <= upper and z >= lower z (any height);
///  - open_channel: for x in [a_x, b_x], inside when y in [a_y, b_y] and z >= a_z; past either x end, beyond;
///  - ledge: as open_channel with the floor at a_z up to ledge_x and at a_z - drop from it on;
///  - pipe: for an axial position in [0, |b - a|], inside within `radius` of the axis; past either end, beyond;
///  - curved_pipe: for an angle about `axis` within the sweep, inside within `radius` of the arc; else beyond.
/// Points on a face count as inside.
class ContainerRegion {
 public:
  /// The region of `b`, or nothing for a shape that is not a container primitive (obstacles, meshes).
  static std::optional<ContainerRegion> of(const BoundarySpec& b);
  ContainerSide side(const Vec3& p) const;

 private:
  explicit ContainerRegion(const BoundarySpec& b) : spec_(b) {}
  BoundarySpec spec_;
  // Pipe: unit axis and length; curved pipe: the arc's frame (n normal, e1 start, e2 = n x e1) and sweep (radians).
  Vec3 u_{}, n_{}, e1_{}, e2_{};
  double length_ = 0.0, sweep_ = 0.0;
};

/// The lattice index range [first, last] per axis of a block's points
/// origin + (i + 0.5) d strictly inside (lower, upper).
struct BlockLattice {
  std::array<long, 3> first{}, last{};
  /// Whether the lattice point of indices i (per axis) is one of the block's.
  bool contains(const std::array<long, 3>& i) const {
    for (int a = 0; a < 3; ++a)
      if (i[a] < first[a] || i[a] > last[a]) return false;
    return true;
  }
};
BlockLattice block_lattice(const EmitterSpec& e, const Vec3& origin, double d);
/// The lattice indices of a lattice point.
std::array<long, 3> lattice_index(const Vec3& p, const Vec3& origin, double d);

/// The speed checks' warnings, each naming the parameters to change (empty: nothing to say).
/// An inflow faster than expected_max_speed, or (WCSPH) at a Mach number over kMachLimit.
std::string inflow_speed_warning(std::size_t index, const EmitterSpec& e, const SolverParams& sp, double sound_speed);
/// The fastest particle over the frames against expected_max_speed and (WCSPH) the Mach number.
std::string measured_speed_warning(double speed_max, const SolverParams& sp, double sound_speed);
/// WCSPH's compressibility bound: at Mach number Ma the water compresses by about Ma^2 (1% at 0.1).
constexpr double kMachLimit = 0.1;

/// What the relaxation of jittered blocks did.
struct RelaxationResult {
  int sweeps = 0;
  double compression_after = 0.0;   ///< the worst particle's rho/rho0 - 1 after the last sweep
  bool applied = false;             ///< false: a particle was lost on the way, the positions are left as they were
};

/// Relaxes the initial water `xyz` (N*3, changed in place) among the boundary
/// particles `boundary`: sweeps of DFSPH's density solve with gravity off whose
/// velocities are dropped after each step, so compressed particles move apart
/// towards the rest density without gaining speed (jittered blocks start with
/// particles as close as 0.4 d, which the first pressure solve would otherwise
/// push apart at about jitter x d / dt). Stops after `max_sweeps` or when the
/// worst particle is compressed by at most `target` (a fraction of rho0).
RelaxationResult relax_start(const SolverParams& sp, std::span<const double> boundary, std::vector<double>& xyz,
                             int max_sweeps, double target);

}  // namespace spillway::sph
