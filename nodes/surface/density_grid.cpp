// The density field and its isosurface (see density_grid.hpp). The only file of
// the surface nodes that includes OpenVDB.
#include "density_grid.hpp"
#include "spillway/common/text.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <sstream>

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Filter.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/progress.hpp"

namespace spillway::surface {

struct VolumeGrid {
  openvdb::FloatGrid::Ptr grid;
};

namespace {

using openvdb::Coord;
using openvdb::FloatGrid;
using LeafT = openvdb::FloatTree::LeafNodeType;

void initialise_openvdb() {
  static const bool done = [] {
    openvdb::initialize();
    return true;
  }();
  (void)done;
}

constexpr int kLeafLog2 = 3;  // 8^3 voxels per leaf
constexpr int kLeafDim = 1 << kLeafLog2;
constexpr std::int64_t kKeyBias = std::int64_t{1} << 20;  // leaf coordinates in [-2^20, 2^20)

std::uint64_t pack(std::int64_t x, std::int64_t y, std::int64_t z) {
  return static_cast<std::uint64_t>(x + kKeyBias) << 42 | static_cast<std::uint64_t>(y + kKeyBias) << 21 |
         static_cast<std::uint64_t>(z + kKeyBias);
}
std::array<std::int64_t, 3> unpack(std::uint64_t k) {
  const std::uint64_t mask = (std::uint64_t{1} << 21) - 1;
  return {static_cast<std::int64_t>(k >> 42 & mask) - kKeyBias, static_cast<std::int64_t>(k >> 21 & mask) - kKeyBias,
          static_cast<std::int64_t>(k & mask) - kKeyBias};
}

std::string mb(double bytes) { return nodes::megabytes(bytes); }
std::string num(double v) { return nodes::number(v); }

/// floor and ceil to int without a libm call (the splat calls them per particle and row).
inline int ifloor(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i) ? 1 : 0);
}
inline int iceil(float x) {
  const int i = static_cast<int>(x);
  return i + (x > static_cast<float>(i) ? 1 : 0);
}

/// A particle in index space, in binned order: its centre and its kernel's factor. 16 bytes:
/// the voxels its support covers are worked out where they are needed (box()), not stored;
/// at 40 bytes a million particles' splats were over glibc's 32 MB limit for reusing freed
/// memory, and each call touched (page-faulted) them afresh.
struct Splat {
  float x, y, z, c;
  /// The voxels [lo, hi] of the support (radius `hv` voxels) along each axis.
  void box(float hv, int lo[3], int hi[3]) const {
    const float q[3] = {x, y, z};
    for (int a = 0; a < 3; ++a) lo[a] = iceil(q[a] - hv), hi[a] = ifloor(q[a] + hv);
  }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

FloatGrid::Ptr grid_of(const Volume& v) { return v.grid() ? v.grid()->grid : nullptr; }

// A large frame spends minutes in the splat loop and OpenVDB's filter and level set, none
// of which returned to the node before it was done: an interrupt went unheard until then
// (issue 15). The splat loop checks per chunk, OpenVDB's phases poll this interrupter, and
// each stage ends with a check. It is an openvdb::util::NullInterrupter (whose methods are
// virtual) and is passed as one, so that the calls below are the instantiations libopenvdb
// already holds (OPENVDB_USE_EXPLICIT_INSTANTIATION): compiling MeshToVolume and Filter again
// for an interrupter type of our own was most of this file's build time.
struct Interrupter final : openvdb::util::NullInterrupter {
  bool wasInterrupted(int = -1) override { return cancellation::requested(); }
  openvdb::util::NullInterrupter& base() { return *this; }
};

void stop_if_interrupted() {
  if (cancellation::requested()) throw Cancelled();
}

}  // namespace

// ---- Volume --------------------------------------------------------------------------------------

Volume::Volume(std::array<double, 3> origin, double voxel_size) : origin_(origin), voxel_size_(voxel_size) {}
Volume::Volume(std::array<double, 3> origin, double voxel_size, std::shared_ptr<const VolumeGrid> grid, VolumeKind kind)
    : origin_(origin), voxel_size_(voxel_size), grid_(std::move(grid)), kind_(kind) {}

std::string Volume::kind_name() const {
  if (!grid_) return "empty";
  return kind_ == VolumeKind::LevelSet ? "level_set" : "density";
}

std::size_t Volume::bytes() const {
  return sizeof(*this) + (grid_ ? static_cast<std::size_t>(grid_->grid->memUsage()) : 0);
}

std::size_t Volume::active_voxels() const {
  return grid_ ? static_cast<std::size_t>(grid_->grid->activeVoxelCount()) : 0;
}

double Volume::sample(const std::array<double, 3>& offset) const {
  if (!grid_) return 0.0;
  const auto& g = *grid_->grid;
  openvdb::tools::GridSampler<FloatGrid, openvdb::tools::BoxSampler> sampler(g);
  return sampler.wsSample(openvdb::Vec3d(offset[0], offset[1], offset[2]));
}

void Volume::save_fields(h5::Group& group) const {
  initialise_openvdb();
  group.set_attr("kind", kind_name());
  group.set_attr("voxel_size", voxel_size_);
  group.write("origin", std::span<const double>(origin_));
  if (!grid_) return;
  std::ostringstream stream(std::ios::binary);
  openvdb::GridPtrVec grids{grid_->grid};
  openvdb::io::Stream(stream).write(grids);
  const std::string bytes = stream.str();
  group.write("vdb", std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

ValuePtr Volume::load(const h5::Group& group) {
  initialise_openvdb();
  if (!group.has_attr("type") || group.attr_string("type") != type())
    throw std::runtime_error("volume " + group.where() + ": is not a volume (attribute 'type' is not 'volume')");
  const auto origin = group.read<double>("origin");
  if (origin.size() != 3) throw std::runtime_error("volume " + group.where() + ": 'origin' does not hold 3 numbers");
  const std::array<double, 3> o{origin[0], origin[1], origin[2]};
  const double voxel = group.attr_double("voxel_size");
  const std::string kind = group.attr_string("kind");
  if (kind == "empty") return std::make_shared<Volume>(o, voxel);
  if (kind != "density" && kind != "level_set")
    throw std::runtime_error("volume " + group.where() + ": unknown kind '" + kind +
                             "' (expected density, level_set or empty)");
  const auto bytes = group.read<std::uint8_t>("vdb");
  std::istringstream stream(std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()), std::ios::binary);
  openvdb::io::Stream in(stream);
  const auto grids = in.getGrids();
  if (!grids || grids->size() != 1) throw std::runtime_error("volume " + group.where() + ": 'vdb' does not hold one grid");
  auto grid = openvdb::gridPtrCast<FloatGrid>((*grids)[0]);
  if (!grid) throw std::runtime_error("volume " + group.where() + ": the grid is not a float grid");
  auto holder = std::make_shared<VolumeGrid>();
  holder->grid = grid;
  return std::make_shared<Volume>(o, voxel, std::move(holder),
                                  kind == "level_set" ? VolumeKind::LevelSet : VolumeKind::Density);
}

void Volume::hash_fields(Hasher& hasher) const {
  for (double v : origin_) hasher.f64(v);
  hasher.f64(voxel_size_);
  if (!grid_) {
    hasher.str("empty");
    return;
  }
  // Leaves in the tree's (coordinate) order: origin, active mask, values.
  for (auto leaf = grid_->grid->tree().cbeginLeaf(); leaf; ++leaf) {
    const Coord o = leaf->origin();
    hasher.i64(o.x()).i64(o.y()).i64(o.z());
    const auto& mask = leaf->getValueMask();
    for (openvdb::Index w = 0; w < LeafT::NodeMaskType::WORD_COUNT; ++w) hasher.u64(mask.template getWord<openvdb::Index64>(w));
    hasher.f32s(std::span<const float>(leaf->buffer().data(), LeafT::SIZE));
  }
  if (kind_ == VolumeKind::LevelSet) {
    // A level set's sign beyond the band lives in the background and in the inactive tiles
    // above the leaves (the interior): hash those too (a density's tiles are all 0).
    const auto& tree = grid_->grid->tree();
    hasher.str("level_set").f32s(std::span<const float>(&tree.background(), 1));
    auto it = tree.cbeginValueAll();
    it.setMaxDepth(tree.treeDepth() - 2);  // tiles only, not the voxels of the leaves
    for (; it; ++it) {
      const Coord c = it.getCoord();
      const float value = *it;
      hasher.i64(c.x()).i64(c.y()).i64(c.z()).u64(it.getLevel()).u64(it.isValueOn() ? 1 : 0);
      hasher.f32s(std::span<const float>(&value, 1));
    }
  }
}

std::optional<std::string> Volume::find_non_finite() const {
  if (!grid_) return std::nullopt;
  for (auto it = grid_->grid->cbeginValueOn(); it; ++it) {
    if (!std::isfinite(*it)) {
      const Coord c = it.getCoord();
      return "voxel (" + std::to_string(c.x()) + ", " + std::to_string(c.y()) + ", " + std::to_string(c.z()) +
             ") is not finite";
    }
  }
  return std::nullopt;
}

std::string Volume::summary() const {
  return grid_ ? "volume " + kind_name() + ", " + std::to_string(active_voxels()) + " active voxels of " +
                     num(voxel_size_) + " m"
               : std::string("volume (empty)");
}

void write_volume_vdb(const Volume& volume, const std::filesystem::path& file) {
  initialise_openvdb();
  const double v = volume.voxel_size() > 0.0 ? volume.voxel_size() : 1.0;
  FloatGrid::Ptr grid;
  if (const auto source = grid_of(volume)) {
    grid = source->copy();  // shares the tree; only the transform and metadata differ
  } else {
    grid = FloatGrid::create(0.0f);
  }
  auto transform = openvdb::math::Transform::createLinearTransform(v);
  const auto& o = volume.origin();
  transform->postTranslate(openvdb::Vec3d(o[0], o[1], o[2]));
  grid->setTransform(transform);
  const bool level_set = !volume.empty() && volume.kind() == VolumeKind::LevelSet;
  grid->setName(level_set ? "surface" : "density");
  grid->setGridClass(level_set ? openvdb::GRID_LEVEL_SET : openvdb::GRID_FOG_VOLUME);
  grid->insertMeta("spillway_origin", openvdb::Vec3DMetadata(openvdb::Vec3d(o[0], o[1], o[2])));
  openvdb::io::File out(file.string());
  out.write({grid});
  out.close();
}

// ---- The splat and the mesh ---------------------------------------------------------------------

namespace {

using Origin = std::array<double, 3>;

void check_surface_settings(const SurfaceSettings& s) {
  if (!(s.kernel_radius > 0.0) || !(s.voxel_size > 0.0) || !(s.particle_spacing > 0.0) || !std::isfinite(s.iso))
    throw std::invalid_argument("kernel radius, voxel size and particle spacing must be positive, iso finite");
  if (s.keep_level_set && !(s.level_set_half_width >= 1.0 && s.level_set_half_width <= 1000.0))
    throw std::invalid_argument("level_set_half_width must be between 1 and 1000 voxels");
}

double budget_bytes(const SurfaceSettings& s) { return s.memory_limit_mb * 1024.0 * 1024.0; }

/// A Volume holding `grid` (which it shares).
std::shared_ptr<Volume> volume_of(FloatGrid::Ptr grid, const Origin& origin, double v,
                                  VolumeKind kind = VolumeKind::Density) {
  auto holder = std::make_shared<VolumeGrid>();
  holder->grid = std::move(grid);
  return std::make_shared<Volume>(origin, v, std::move(holder), kind);
}

/// What volumeToMesh makes: points in the grid's local world space, and its polygons.
struct Polygons {
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
};

// The signed distance to the closed mesh volumeToMesh made, on the same transform: see
// "The level set" in density_grid.hpp.
std::shared_ptr<Volume> level_set_of(const Polygons& polygons, const Origin& origin, double v,
                                     double level_set_half_width) {
  const auto transform = openvdb::math::Transform::createLinearTransform(v);
  const auto half_width = static_cast<float>(level_set_half_width);
  FloatGrid::Ptr ls;
  if (polygons.points.empty()) {
    ls = FloatGrid::create(static_cast<float>(v) * half_width);
    ls->setTransform(transform);
  } else {
    Interrupter interrupter;
    ls = openvdb::tools::meshToLevelSet<FloatGrid>(interrupter.base(), *transform, polygons.points, polygons.triangles,
                                                   polygons.quads, half_width);
    stop_if_interrupted();
  }
  ls->setName("surface");
  ls->setGridClass(openvdb::GRID_LEVEL_SET);
  return volume_of(ls, origin, v, VolumeKind::LevelSet);
}

/// The result for a frame with no particle that contributes.
SurfaceResult empty_surface(const Origin& origin, double v, const SurfaceSettings& s) {
  SurfaceResult result;
  result.mesh = std::make_shared<Mesh>(origin);
  if (s.keep_density) {
    // An empty frame's field is an empty grid (a VDB file with no voxels), not "not kept".
    FloatGrid::Ptr grid = FloatGrid::create(0.0f);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(v));
    result.density = volume_of(grid, origin, v);
  } else {
    result.density = std::make_shared<Volume>(origin, v);
  }
  // No surface: a kept level set is an empty grid whose background says "outside" everywhere.
  result.level_set = s.keep_level_set ? level_set_of({}, origin, v, s.level_set_half_width)
                                      : std::make_shared<Volume>(origin, v);
  return result;
}

/// The particles that contribute (weight above 0), in index order.
std::vector<std::uint32_t> live_particles(const Particles& particles) {
  const auto weight = particles.weight();
  std::vector<std::uint32_t> live;
  live.reserve(particles.size());
  for (std::size_t i = 0; i < particles.size(); ++i) {
    if (weight.empty() || weight[i] > 0.0f) live.push_back(static_cast<std::uint32_t>(i));
  }
  return live;
}

/// The live particles binned by the leaf their centre lies in, sorted by (leaf, index):
/// the order every voxel's sum is taken in, whatever the threads.
struct Bins {
  std::vector<std::pair<std::uint64_t, std::uint32_t>> binned;  ///< (leaf key, particle), sorted
  std::vector<std::uint64_t> cell_keys;                         ///< the occupied leaves, in key order
  std::vector<std::uint32_t> cell_start;  ///< cell c's particles: binned[cell_start[c], cell_start[c + 1])
};

/// Throws SurfaceTooLarge for a particle beyond the range the leaf keys can pack.
void check_index_range(std::span<const float> positions, const std::vector<std::uint32_t>& live, double v,
                       double limit) {
  for (std::uint32_t i : live) {
    for (int a = 0; a < 3; ++a) {
      if (std::fabs(static_cast<double>(positions[3 * i + a]) / v) >= limit) {
        throw SurfaceTooLarge("particle " + std::to_string(i) + " lies " + num(positions[3 * i + a]) +
                                  " m from the frame origin, beyond the grid's index range at voxel size " + num(v) +
                                  " m",
                              "raise voxel_size, or remove the stray particle upstream", 0.0);
      }
    }
  }
}

Bins bin_particles(std::span<const float> positions, const std::vector<std::uint32_t>& live, double v, double hv) {
  Bins bins;
  const double limit = static_cast<double>(kKeyBias) * kLeafDim - 2.0 * hv - 2.0;
  auto& binned = bins.binned;
  binned.resize(live.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, live.size(), 4096), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const std::uint32_t i = live[k];
      std::int64_t c[3];
      for (int a = 0; a < 3; ++a) {
        const double x = std::clamp(static_cast<double>(positions[3 * i + a]) / v, -limit, limit);
        c[a] = static_cast<std::int64_t>(std::floor(x)) >> kLeafLog2;
      }
      binned[k] = {pack(c[0], c[1], c[2]), i};
    }
  });
  check_index_range(positions, live, v, limit);
  tbb::parallel_sort(binned.begin(), binned.end());
  for (std::size_t k = 0; k < binned.size(); ++k) {
    if (k == 0 || binned[k].first != binned[k - 1].first) {
      bins.cell_keys.push_back(binned[k].first);
      bins.cell_start.push_back(static_cast<std::uint32_t>(k));
    }
  }
  bins.cell_start.push_back(static_cast<std::uint32_t>(binned.size()));
  return bins;
}

/// The memory guard, before any grid is allocated: the leaves the kernels can reach are at
/// most (cells) x (2R+1)^3 and at most the leaves of the dilated bounding box. Returns the
/// estimate in bytes; throws SurfaceTooLarge when it is over memory_limit_mb.
double guard_grid_memory(const std::vector<std::uint64_t>& cell_keys, std::size_t live_count, int R, double hv,
                         const SurfaceSettings& s) {
  const double v = s.voxel_size, h = s.kernel_radius;
  std::array<std::int64_t, 3> lo{INT64_MAX, INT64_MAX, INT64_MAX}, hi{INT64_MIN, INT64_MIN, INT64_MIN};
  for (std::uint64_t key : cell_keys) {
    const auto c = unpack(key);
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], c[a]), hi[a] = std::max(hi[a], c[a]);
  }
  double box_leaves = 1.0;
  for (int a = 0; a < 3; ++a) box_leaves *= static_cast<double>(hi[a] - lo[a] + 1 + 2 * R);
  const double reach = std::pow(2.0 * R + 1.0, 3.0);
  const double leaf_bound = std::min(static_cast<double>(cell_keys.size()) * reach, box_leaves);
  const double voxel_bound =
      std::min(leaf_bound * LeafT::SIZE, static_cast<double>(live_count) * std::pow(2.0 * hv + 1.0, 3.0) +
                                             leaf_bound * 64.0 /* partly filled leaves */);
  const double estimated_bytes = voxel_bound * kSurfaceBytesPerVoxel + leaf_bound * 64.0;
  const double budget = budget_bytes(s);
  if (estimated_bytes > budget) {
    // The bound scales about as voxel^-3: the voxel size that would fit, with 10% to spare.
    const double fits = v * std::cbrt(estimated_bytes / budget) * 1.1;
    throw SurfaceTooLarge("the grid for " + std::to_string(live_count) + " particles at voxel size " + num(v) +
                              " m (kernel radius " + num(h) + " m) would need about " + mb(estimated_bytes) +
                              " (up to " + num(std::round(voxel_bound)) + " active voxels), over memory_limit_mb = " +
                              num(s.memory_limit_mb),
                          "raise voxel_size to about " + num(fits) + " m, or raise memory_limit_mb to " +
                              num(std::ceil(estimated_bytes / (1024.0 * 1024.0))),
                          estimated_bytes);
  }
  return estimated_bytes;
}

/// The target leaves: every leaf within R leaves of a cell, in key order. Duplicates are
/// removed whenever the list doubles, so it never holds much more than twice the leaves the
/// guard counted (cells x reach can be far more with a wide kernel).
std::vector<std::uint64_t> target_leaves(const std::vector<std::uint64_t>& cell_keys, int R) {
  std::vector<std::uint64_t> targets;
  std::size_t unique_size = 0;
  auto dedupe = [&] {
    tbb::parallel_sort(targets.begin(), targets.end());
    targets.erase(std::unique(targets.begin(), targets.end()), targets.end());
    unique_size = targets.size();
  };
  for (std::uint64_t key : cell_keys) {
    stop_if_interrupted();  // a serial pass of seconds for a wide kernel (bench/cancel_latency.sh)
    const auto c = unpack(key);
    for (int dx = -R; dx <= R; ++dx)
      for (int dy = -R; dy <= R; ++dy)
        for (int dz = -R; dz <= R; ++dz) targets.push_back(pack(c[0] + dx, c[1] + dy, c[2] + dz));
    if (targets.size() > 2 * unique_size + (std::size_t{1} << 20)) dedupe();
  }
  dedupe();
  return targets;
}

/// The binned particles in index space, with their kernels' factors.
std::vector<Splat> make_splats(const Particles& particles, const Bins& bins, const SurfaceSettings& s) {
  const double v = s.voxel_size, h = s.kernel_radius;
  const auto positions = particles.positions();
  const auto weight = particles.weight();
  const double coefficient = std::pow(s.particle_spacing, 3) * 315.0 / (64.0 * std::numbers::pi * std::pow(h, 9)) *
                             std::pow(v, 6);  // phi in voxel units: V W = coefficient * (hv^2 - r^2)^3
  std::vector<Splat> splats(bins.binned.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, bins.binned.size(), 4096), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const std::uint32_t i = bins.binned[k].second;
      Splat& p = splats[k];
      p.x = static_cast<float>(positions[3 * i] / v);
      p.y = static_cast<float>(positions[3 * i + 1] / v);
      p.z = static_cast<float>(positions[3 * i + 2] / v);
      p.c = static_cast<float>(coefficient) * (weight.empty() ? 1.0f : weight[i]);
    }
  });
  return splats;
}

/// Adds one splat's kernel to the dense 8^3 `buffer` of the leaf at voxel (ox, oy, oz).
void add_splat(const Splat& p, int ox, int oy, int oz, float hv, float hv2, float* buffer) {
  int plo[3], phi[3];
  p.box(hv, plo, phi);
  const int x0 = std::max(ox, plo[0]), x1 = std::min(ox + kLeafDim - 1, phi[0]);
  const int y0 = std::max(oy, plo[1]), y1 = std::min(oy + kLeafDim - 1, phi[1]);
  const int z0 = std::max(oz, plo[2]), z1 = std::min(oz + kLeafDim - 1, phi[2]);
  if (x0 > x1 || y0 > y1 || z0 > z1) return;
  // Locals, so that the stores into the buffer cannot alias them: the z loop vectorises.
  const float px = p.x, py = p.y, pz = p.z, pc = p.c;
  float ez2[kLeafDim];
  for (int z = z0; z <= z1; ++z) ez2[z - z0] = (static_cast<float>(z) - pz) * (static_cast<float>(z) - pz);
  const int nz = z1 - z0 + 1;
  for (int x = x0; x <= x1; ++x) {
    const float ex = static_cast<float>(x) - px, ex2 = ex * ex;
    for (int y = y0; y <= y1; ++y) {
      const float ey = static_cast<float>(y) - py, rest = hv2 - (ex2 + ey * ey);
      if (rest <= 0.0f) continue;
      float* __restrict row = &buffer[static_cast<std::size_t>(((x - ox) << 6) + ((y - oy) << 3) + (z0 - oz))];
      for (int z = 0; z < nz; ++z) {
        const float q = std::max(0.0f, rest - ez2[z]);
        row[z] += pc * q * q * q;
      }
    }
  }
}

/// A leaf holding `values` (x-major rows of 8, `stride` floats apart in y and `stride` x
/// `stride` in x), its voxels above 0 active; null when none is (a leaf the kernels reach
/// only where they are 0 adds nothing to the field).
LeafT* leaf_of(const float* values, std::size_t stride, const Coord& origin) {
  bool any = false;
  for (int x = 0; x < kLeafDim; ++x)
    for (int y = 0; y < kLeafDim; ++y) {
      const float* row = values + (static_cast<std::size_t>(x) * stride + static_cast<std::size_t>(y)) * stride;
      for (int z = 0; z < kLeafDim; ++z) any = any || row[z] > 0.0f;
    }
  if (!any) return nullptr;
  auto* leaf = new LeafT(origin, 0.0f, false);
  float* out = leaf->buffer().data();
  for (int x = 0; x < kLeafDim; ++x)
    for (int y = 0; y < kLeafDim; ++y) {
      const float* row = values + (static_cast<std::size_t>(x) * stride + static_cast<std::size_t>(y)) * stride;
      const openvdb::Index n0 = static_cast<openvdb::Index>((x << 6) + (y << 3));
      for (int z = 0; z < kLeafDim; ++z) {
        out[n0 + z] = row[z];
        if (row[z] > 0.0f) leaf->setValueOn(n0 + z);
      }
    }
  return leaf;
}

/// One target leaf (the simple path): gathers the particles of the cells around it, in their
/// fixed order, into `buffer` (no sharing between threads, no atomics). Null when no voxel
/// holds a value above 0.
LeafT* splat_leaf(std::uint64_t target, const Bins& bins, const std::vector<Splat>& splats, int R, float hv, float hv2,
                  std::vector<float>& buffer) {
  std::fill(buffer.begin(), buffer.end(), 0.0f);
  const auto lc = unpack(target);
  const int ox = static_cast<int>(lc[0]) * kLeafDim, oy = static_cast<int>(lc[1]) * kLeafDim,
            oz = static_cast<int>(lc[2]) * kLeafDim;
  for (int dx = -R; dx <= R; ++dx)
    for (int dy = -R; dy <= R; ++dy)
      for (int dz = -R; dz <= R; ++dz) {
        const std::uint64_t key = pack(lc[0] + dx, lc[1] + dy, lc[2] + dz);
        const auto it = std::lower_bound(bins.cell_keys.begin(), bins.cell_keys.end(), key);
        if (it == bins.cell_keys.end() || *it != key) continue;
        const std::size_t cell = static_cast<std::size_t>(it - bins.cell_keys.begin());
        for (std::uint32_t k = bins.cell_start[cell]; k < bins.cell_start[cell + 1]; ++k)
          add_splat(splats[k], ox, oy, oz, hv, hv2, buffer.data());
      }
  return leaf_of(buffer.data(), kLeafDim, Coord(ox, oy, oz));
}

/// An empty density grid on the frame's transform.
FloatGrid::Ptr new_density_grid(const SurfaceSettings& s) {
  FloatGrid::Ptr grid = FloatGrid::create(0.0f);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(s.voxel_size));
  grid->setName("density");
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  return grid;
}

/// Adds `leaves` (nulls skipped; the grid owns them after) and smooths when asked.
void fill_density_grid(FloatGrid& grid, const std::vector<LeafT*>& leaves, const SurfaceSettings& s,
                       std::size_t& leaf_count) {
  auto& tree = grid.tree();
  for (LeafT* leaf : leaves) {
    if (leaf != nullptr) {
      tree.addLeaf(leaf);
      ++leaf_count;
    }
  }
  if (s.smoothing > 0) {
    Interrupter interrupter;
    openvdb::tools::Filter<FloatGrid, FloatGrid, openvdb::util::NullInterrupter> filter(grid, &interrupter.base());
    filter.gaussian(1, s.smoothing);
    stop_if_interrupted();
  }
}

/// The density grid of the splats over the target leaves, each leaf gathered on its own (the
/// simple path; `leaf_count`: how many hold a value), smoothed when asked.
FloatGrid::Ptr density_grid_simple(const std::vector<std::uint64_t>& targets, const Bins& bins,
                                   const std::vector<Splat>& splats, int R, double hv, const SurfaceSettings& s,
                                   std::size_t& leaf_count) {
  const float hv2 = static_cast<float>(hv * hv);
  std::vector<LeafT*> leaves(targets.size(), nullptr);
  try {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, targets.size(), 16), [&](const auto& r) {
      std::vector<float> buffer(LeafT::SIZE);
      // Per leaf, not per chunk: with a wide kernel one chunk of 16 leaves ran past a second
      // on a loaded machine (bench/cancel_latency.sh); the check costs an atomic load.
      for (std::size_t t = r.begin(); t != r.end(); ++t) {
        stop_if_interrupted();
        leaves[t] = splat_leaf(targets[t], bins, splats, R, static_cast<float>(hv), hv2, buffer);
      }
    });
  } catch (...) {
    for (LeafT* leaf : leaves) delete leaf;  // not yet owned by a tree
    throw;
  }
  FloatGrid::Ptr grid = new_density_grid(s);
  fill_density_grid(*grid, leaves, s, leaf_count);
  return grid;
}

// ---- The fast path: blocks of leaves splatted densely -------------------------------------------
//
// Gathering leaf by leaf clips every particle to 8^3 voxels: with h = 4 voxels a particle is
// visited by about 8 leaves, each time for a few short rows. A block of 4^3 leaves takes the
// particles of the cells around it once, with rows clipped to 32 voxels, into a dense buffer
// that it then cuts into leaves: no grid merge, each leaf written by one thread. Each voxel
// gets the same terms in the same order as splat_leaf adds them (the cells in key order, each
// cell's particles in binned order, the very float operations), so its sum is the same to the
// bit and the simple path's result is the fast path's.

constexpr int kBlockLog2 = 2;  // 4^3 leaves a block
constexpr int kBlockLeaves = 1 << kBlockLog2;
constexpr int kBlockDim = kBlockLeaves * kLeafDim;  // 32 voxels
constexpr std::size_t kBlockVoxels = std::size_t{kBlockDim} * kBlockDim * kBlockDim;

/// The blocks the kernels can reach: every block holding a leaf within R leaves of a cell, in
/// key order (deduplicated as target_leaves does, but the list is (2R+1)^3 / 4^3 shorter).
std::vector<std::uint64_t> target_blocks(const std::vector<std::uint64_t>& cell_keys, int R) {
  std::vector<std::uint64_t> blocks;
  std::size_t unique_size = 0;
  auto dedupe = [&] {
    tbb::parallel_sort(blocks.begin(), blocks.end());
    blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
    unique_size = blocks.size();
  };
  for (std::size_t n = 0; n < cell_keys.size(); ++n) {
    if (n % 4096 == 0) stop_if_interrupted();
    const auto c = unpack(cell_keys[n]);
    std::int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) lo[a] = (c[a] - R) >> kBlockLog2, hi[a] = (c[a] + R) >> kBlockLog2;
    for (std::int64_t x = lo[0]; x <= hi[0]; ++x)
      for (std::int64_t y = lo[1]; y <= hi[1]; ++y)
        for (std::int64_t z = lo[2]; z <= hi[2]; ++z) blocks.push_back(pack(x, y, z));
    if (blocks.size() > 2 * unique_size + (std::size_t{1} << 20)) dedupe();
  }
  dedupe();
  return blocks;
}

/// Adds one splat's kernel to the block `buffer` (kBlockDim^3, x-major) over the voxels
/// [lo, hi] (the block, cut to the leaves its cell reaches), as add_splat does it. Cloned for
/// AVX2 (chosen at load time where the CPU has it): a row of 9 is one 8-wide step, not two
/// 4-wide ones; AVX2 brings no fused multiply-add, so each value is rounded as on SSE.
__attribute__((target_clones("avx2", "default"))) void add_splat_to_block(const Splat& p, const int o[3],
                                                                          const int lo[3], const int hi[3], float hv,
                                                                          float hv2, float* buffer) {
  int plo[3], phi[3];
  p.box(hv, plo, phi);
  const int x0 = std::max(lo[0], plo[0]), x1 = std::min(hi[0], phi[0]);
  const int y0 = std::max(lo[1], plo[1]), y1 = std::min(hi[1], phi[1]);
  const int z0 = std::max(lo[2], plo[2]), z1 = std::min(hi[2], phi[2]);
  if (x0 > x1 || y0 > y1 || z0 > z1) return;
  const float px = p.x, py = p.y, pz = p.z, pc = p.c;
  float ez2[kBlockDim];
  for (int z = z0; z <= z1; ++z) ez2[z - z0] = (static_cast<float>(z) - pz) * (static_cast<float>(z) - pz);
  const int nz = z1 - z0 + 1;
  for (int x = x0; x <= x1; ++x) {
    const float ex = static_cast<float>(x) - px, ex2 = ex * ex;
    for (int y = y0; y <= y1; ++y) {
      const float ey = static_cast<float>(y) - py, rest = hv2 - (ex2 + ey * ey);
      if (rest <= 0.0f) continue;
      float* __restrict row =
          &buffer[(static_cast<std::size_t>(x - o[0]) * kBlockDim + static_cast<std::size_t>(y - o[1])) * kBlockDim +
                  static_cast<std::size_t>(z0 - o[2])];
      for (int z = 0; z < nz; ++z) {
        const float q = std::max(0.0f, rest - ez2[z]);
        row[z] += pc * q * q * q;
      }
    }
  }
}

/// The particles of one cell into the block at voxel `o`: each clipped to the block and to
/// the leaves within R of its cell (those splat_leaf would let it reach).
void add_cell_to_block(std::uint64_t cell_key, std::size_t cell, const Bins& bins, const std::vector<Splat>& splats,
                       int R, float hv, float hv2, const int o[3], float* buffer) {
  const auto c = unpack(cell_key);
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max(o[a], static_cast<int>(c[a] - R) * kLeafDim);
    hi[a] = std::min(o[a] + kBlockDim - 1, static_cast<int>(c[a] + R + 1) * kLeafDim - 1);
  }
  for (std::uint32_t k = bins.cell_start[cell]; k < bins.cell_start[cell + 1]; ++k)
    add_splat_to_block(splats[k], o, lo, hi, hv, hv2, buffer);
}

/// One block: the cells within R leaves of it, in key order, summed into `buffer` (zero on
/// entry), then cut into the leaves holding a value (appended to `out`).
void splat_block(std::uint64_t block, const Bins& bins, const std::vector<Splat>& splats, int R, float hv, float hv2,
                 std::vector<float>& buffer, std::vector<LeafT*>& out) {
  std::fill(buffer.begin(), buffer.end(), 0.0f);
  const auto b = unpack(block);
  const int o[3] = {static_cast<int>(b[0]) * kBlockDim, static_cast<int>(b[1]) * kBlockDim,
                    static_cast<int>(b[2]) * kBlockDim};
  std::int64_t lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = b[a] * kBlockLeaves - R, hi[a] = b[a] * kBlockLeaves + kBlockLeaves - 1 + R;
  const auto& keys = bins.cell_keys;
  for (std::int64_t x = lo[0]; x <= hi[0]; ++x)
    for (std::int64_t y = lo[1]; y <= hi[1]; ++y) {
      stop_if_interrupted();
      // The cells of one (x, y) column are consecutive in key order.
      const std::uint64_t last = pack(x, y, hi[2]);
      for (auto it = std::lower_bound(keys.begin(), keys.end(), pack(x, y, lo[2])); it != keys.end() && *it <= last;
           ++it)
        add_cell_to_block(*it, static_cast<std::size_t>(it - keys.begin()), bins, splats, R, hv, hv2, o, buffer.data());
    }
  for (int lx = 0; lx < kBlockLeaves; ++lx)
    for (int ly = 0; ly < kBlockLeaves; ++ly)
      for (int lz = 0; lz < kBlockLeaves; ++lz) {
        const std::size_t at =
            (static_cast<std::size_t>(lx * kLeafDim) * kBlockDim + static_cast<std::size_t>(ly * kLeafDim)) *
                kBlockDim +
            static_cast<std::size_t>(lz * kLeafDim);
        LeafT* leaf =
            leaf_of(&buffer[at], kBlockDim, Coord(o[0] + lx * kLeafDim, o[1] + ly * kLeafDim, o[2] + lz * kLeafDim));
        if (leaf != nullptr) out.push_back(leaf);
      }
}

/// The density grid of the splats, block by block (the fast path; see above).
FloatGrid::Ptr density_grid_fast(const std::vector<std::uint64_t>& blocks, const Bins& bins,
                                 const std::vector<Splat>& splats, int R, double hv, const SurfaceSettings& s,
                                 std::size_t& leaf_count) {
  const float hv2 = static_cast<float>(hv * hv);
  std::vector<std::vector<LeafT*>> leaves(blocks.size());
  tbb::enumerable_thread_specific<std::vector<float>> buffers([] { return std::vector<float>(kBlockVoxels); });
  try {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 1), [&](const auto& r) {
      auto& buffer = buffers.local();
      for (std::size_t t = r.begin(); t != r.end(); ++t)
        splat_block(blocks[t], bins, splats, R, static_cast<float>(hv), hv2, buffer, leaves[t]);
    });
  } catch (...) {
    for (const auto& list : leaves)
      for (LeafT* leaf : list) delete leaf;  // not yet owned by a tree
    throw;
  }
  std::vector<LeafT*> all;
  for (const auto& list : leaves) all.insert(all.end(), list.begin(), list.end());
  FloatGrid::Ptr grid = new_density_grid(s);
  fill_density_grid(*grid, all, s, leaf_count);
  return grid;
}

/// The mesh of the isosurface's polygons. volumeToMesh treats values below the iso level
/// as inside (a level set); here the water is above it, so each polygon is reversed to face
/// outwards.
std::shared_ptr<const Mesh> surface_mesh(const Polygons& polygons, const Origin& origin, bool normals) {
  const auto& points = polygons.points;
  std::vector<float> vertices(3 * points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    for (int a = 0; a < 3; ++a) vertices[3 * i + a] = points[i][a];
  }
  std::vector<std::uint32_t> indices;
  indices.reserve(3 * polygons.triangles.size() + 6 * polygons.quads.size());
  for (const auto& q : polygons.quads) {
    indices.insert(indices.end(), {q[0], q[2], q[1]});
    indices.insert(indices.end(), {q[0], q[3], q[2]});
  }
  for (const auto& tri : polygons.triangles) indices.insert(indices.end(), {tri[0], tri[2], tri[1]});
  std::vector<float> vertex_normal;
  if (normals) vertex_normal = vertex_normals(vertices, indices);
  return std::make_shared<Mesh>(origin, std::move(vertices), std::move(indices), std::move(vertex_normal));
}

/// The mesher's output written straight into the Mesh's arrays, in parallel, in the layout
/// surface_mesh gives the simple path's copies: the vertices in point order, then the quads'
/// triangles pool by pool, then the triangles pool by pool, each reversed to face outwards.
std::shared_ptr<const Mesh> mesh_of(openvdb::tools::VolumeToMesh& mesher, const Origin& origin, bool normals) {
  const std::size_t point_count = mesher.pointListSize();
  const auto& points = mesher.pointList();
  std::vector<float> vertices(3 * point_count);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, point_count, 8192), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i)
      for (int a = 0; a < 3; ++a) vertices[3 * i + a] = points[i][a];
  });
  auto& pools = mesher.polygonPoolList();
  const std::size_t pool_count = mesher.polygonPoolListSize();
  std::vector<std::size_t> quads_before(pool_count + 1, 0), triangles_before(pool_count + 1, 0);
  for (std::size_t n = 0; n < pool_count; ++n) {
    quads_before[n + 1] = quads_before[n] + pools[n].numQuads();
    triangles_before[n + 1] = triangles_before[n] + pools[n].numTriangles();
  }
  const std::size_t quad_indices = 6 * quads_before[pool_count];
  std::vector<std::uint32_t> indices(quad_indices + 3 * triangles_before[pool_count]);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pool_count, 16), [&](const auto& r) {
    for (std::size_t n = r.begin(); n != r.end(); ++n) {
      const auto& pool = pools[n];
      std::uint32_t* out = &indices[6 * quads_before[n]];
      for (std::size_t i = 0; i < pool.numQuads(); ++i, out += 6) {
        const auto& q = pool.quad(i);
        out[0] = q[0], out[1] = q[2], out[2] = q[1], out[3] = q[0], out[4] = q[3], out[5] = q[2];
      }
      out = indices.data() + quad_indices + 3 * triangles_before[n];
      for (std::size_t i = 0; i < pool.numTriangles(); ++i, out += 3) {
        const auto& t = pool.triangle(i);
        out[0] = t[0], out[1] = t[2], out[2] = t[1];
      }
    }
  });
  std::vector<float> vertex_normal;
  if (normals) vertex_normal = vertex_normals(vertices, indices);
  return std::make_shared<Mesh>(origin, std::move(vertices), std::move(indices), std::move(vertex_normal));
}

/// The mesher's output as volumeToMesh returns it (for meshToLevelSet, when a level set is kept).
Polygons polygons_of(openvdb::tools::VolumeToMesh& mesher) {
  Polygons polygons;
  const auto& points = mesher.pointList();
  polygons.points.assign(points.get(), points.get() + mesher.pointListSize());
  auto& pools = mesher.polygonPoolList();
  for (std::size_t n = 0; n < mesher.polygonPoolListSize(); ++n) {
    for (std::size_t i = 0; i < pools[n].numQuads(); ++i) polygons.quads.push_back(pools[n].quad(i));
    for (std::size_t i = 0; i < pools[n].numTriangles(); ++i) polygons.triangles.push_back(pools[n].triangle(i));
  }
  return polygons;
}

// ---- The narrow band the mesher visits ----------------------------------------------------------
//
// volumeToMesh looks at every leaf of its grid for edges the iso level crosses, but only the
// leaves around the surface have any: on a large frame the others were most of its seconds,
// which run without a cancellation check (it takes no interrupter). A leaf wholly on one side
// of the iso level whose 26 neighbours are too (a missing one counts as the background) is
// given to the mesher as an inactive tile of that side: every cell (2^3 voxels) touching it
// lies in it and its neighbours, so has no sign change, and the cells that do have one keep
// all their corners in leaves that stay. The flags, the points and the polygons are the same.

/// Where a leaf lies against the iso level, as volumeToMesh sees it (inside: value < iso).
enum class Side : std::uint8_t { Both, Below, Above };

Side side_of(const LeafT& leaf, float iso) {
  const float* v = leaf.buffer().data();
  openvdb::Index below = 0;  // a count, not a branch: the loop vectorises
  for (openvdb::Index n = 0; n < LeafT::SIZE; ++n) below += v[n] < iso ? 1 : 0;
  return below == 0 ? Side::Above : below == LeafT::SIZE ? Side::Below : Side::Both;
}

std::uint64_t leaf_key(const Coord& origin) {
  return pack(origin.x() >> kLeafLog2, origin.y() >> kLeafLog2, origin.z() >> kLeafLog2);
}

/// Which leaves of a tree the mesher need not visit (see above), and the tile each becomes.
struct Band {
  std::vector<LeafT*> leaves;
  std::vector<char> outside;  ///< per leaf: 1 where it is not in the band
  std::vector<float> tile;    ///< per leaf outside the band: its tile's value (0, the background, or a value above)
};

Band narrow_band(openvdb::FloatTree& tree, float iso) {
  Band band;
  tree.getNodes(band.leaves);
  const auto& leaves = band.leaves;
  std::vector<std::pair<std::uint64_t, Side>> sides(leaves.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 256), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i)
      sides[i] = {leaf_key(leaves[i]->origin()), side_of(*leaves[i], iso)};
  });
  std::vector<std::pair<std::uint64_t, Side>> sorted = sides;
  tbb::parallel_sort(sorted.begin(), sorted.end());
  const Side background = 0.0f < iso ? Side::Below : Side::Above;
  band.outside.assign(leaves.size(), 0);
  band.tile.assign(leaves.size(), 0.0f);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 256), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Side side = sides[i].second;
      if (side == Side::Both) continue;
      const auto c = unpack(sides[i].first);
      bool same = true;
      for (int dx = -1; dx <= 1 && same; ++dx)
        for (int dy = -1; dy <= 1 && same; ++dy) {
          // The three neighbours in one (x, y) column are consecutive in key order.
          auto it = std::lower_bound(sorted.begin(), sorted.end(),
                                     std::make_pair(pack(c[0] + dx, c[1] + dy, c[2] - 1), Side::Both));
          for (int dz = -1; dz <= 1 && same; ++dz) {
            const std::uint64_t key = pack(c[0] + dx, c[1] + dy, c[2] + dz);
            while (it != sorted.end() && it->first < key) ++it;
            same = (it != sorted.end() && it->first == key ? it->second : background) == side;
          }
        }
      band.outside[i] = same ? 1 : 0;
      band.tile[i] = side == background ? 0.0f : leaves[i]->buffer().data()[0];
    }
  });
  return band;
}

/// The grid the mesher is given: `grid` itself with the leaves outside the band made tiles,
/// or, when the density is kept (`grid` is shared), a new grid of the band's leaves copied.
FloatGrid::Ptr band_grid(FloatGrid::Ptr grid, bool shared, float iso) {
  Band band = narrow_band(grid->tree(), iso);
  if (!shared) {
    for (std::size_t i = 0; i < band.leaves.size(); ++i) {
      if (i % 4096 == 0) stop_if_interrupted();  // serial: about a second per million leaves
      if (band.outside[i] != 0) grid->tree().addTile(1, band.leaves[i]->origin(), band.tile[i], false);  // frees it
    }
    return grid;
  }
  FloatGrid::Ptr copy = FloatGrid::create(0.0f);
  copy->setTransform(grid->transform().copy());
  for (std::size_t i = 0; i < band.leaves.size(); ++i) {
    if (i % 4096 == 0) stop_if_interrupted();
    if (band.outside[i] == 0) {
      copy->tree().addLeaf(new LeafT(*band.leaves[i]));
    } else if (band.tile[i] != 0.0f) {
      copy->tree().addTile(1, band.leaves[i]->origin(), band.tile[i], false);
    }
  }
  return copy;
}

/// The iso surface of `grid` (the simple path: volumeToMesh over the whole grid, its output
/// copied into the mesh; the fast path: the mesher over the narrow band, written straight into
/// the mesh). The grid is given over to the mesher unless the density is kept.
std::shared_ptr<const Mesh> iso_surface(FloatGrid::Ptr grid, const Origin& origin, const SurfaceSettings& s,
                                        Polygons* polygons, std::size_t& band_leaves, double& mesher_seconds) {
  if (s.simple) {
    band_leaves = grid->tree().leafCount();
    Polygons p;
    const auto t0 = std::chrono::steady_clock::now();
    openvdb::tools::volumeToMesh(*grid, p.points, p.triangles, p.quads, s.iso, 0.0);
    mesher_seconds = seconds_since(t0);
    stop_if_interrupted();
    auto mesh = surface_mesh(p, origin, s.normals);
    if (polygons != nullptr) *polygons = std::move(p);
    return mesh;
  }
  grid = band_grid(std::move(grid), s.keep_density, static_cast<float>(s.iso));
  band_leaves = grid->tree().leafCount();
  stop_if_interrupted();
  openvdb::tools::VolumeToMesh mesher(s.iso, 0.0);
  const auto t0 = std::chrono::steady_clock::now();
  mesher(*grid);
  mesher_seconds = seconds_since(t0);
  stop_if_interrupted();
  if (polygons != nullptr) *polygons = polygons_of(mesher);
  return mesh_of(mesher, origin, s.normals);
}

/// The mesh's area in m^2 (the vertices are offsets in metres).
double mesh_area(const Mesh& m) {
  double area = 0.0;
  const auto tri = m.triangles();
  const auto pos = m.vertices();
  for (std::size_t t = 0; t < tri.size(); t += 3) {
    const float* a = &pos[3 * tri[t]];
    const float* b = &pos[3 * tri[t + 1]];
    const float* c = &pos[3 * tri[t + 2]];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    area += 0.5 * std::sqrt(std::pow(u[1] * w[2] - u[2] * w[1], 2) + std::pow(u[2] * w[0] - u[0] * w[2], 2) +
                            std::pow(u[0] * w[1] - u[1] * w[0], 2));
  }
  return area;
}

/// The level set's guard: its band's estimated size (the mesh area in voxel faces x the
/// band's 2 x half width + 1 voxels) is added to `estimated_bytes`; throws SurfaceTooLarge
/// when the total is over memory_limit_mb.
void guard_level_set_memory(const Mesh& mesh, const SurfaceSettings& s, double& estimated_bytes) {
  const double v = s.voxel_size, budget = budget_bytes(s);
  const double area = mesh_area(mesh);
  const double band_voxels = area / (v * v) * (2.0 * s.level_set_half_width + 1.0);
  const double band_bytes = band_voxels * kLevelSetBytesPerVoxel;
  estimated_bytes += band_bytes;
  if (estimated_bytes > budget) {
    const double fits = std::max(
        1.0, ((budget - (estimated_bytes - band_bytes)) / (area / (v * v) * kLevelSetBytesPerVoxel) - 1.0) / 2.0);
    throw SurfaceTooLarge("the level set's band (about " + std::to_string(std::llround(band_voxels)) +
                              " voxels at half width " + num(s.level_set_half_width) + " over a surface of " +
                              num(area) + " m^2) with the density grid would need about " + mb(estimated_bytes) +
                              ", over memory_limit_mb = " + num(s.memory_limit_mb),
                          "lower level_set_half_width (to about " + num(std::floor(fits)) +
                              "), raise voxel_size, or raise memory_limit_mb to " +
                              num(std::ceil(estimated_bytes / (1024.0 * 1024.0))),
                          estimated_bytes);
  }
}

}  // namespace

SurfaceResult mesh_particles(const Particles& particles, const SurfaceSettings& s) {
  initialise_openvdb();
  const auto t0 = std::chrono::steady_clock::now();
  check_surface_settings(s);
  const auto& origin = particles.origin();
  const double v = s.voxel_size;
  const double hv = s.kernel_radius / v;  // kernel radius in voxels

  // 1. The particles that contribute, binned by leaf.
  const std::vector<std::uint32_t> live = live_particles(particles);
  if (live.empty()) return empty_surface(origin, v, s);
  const Bins bins = bin_particles(particles.positions(), live, v, hv);

  // 2. The memory guard, before any grid is allocated.
  SurfaceResult result;
  const int R = static_cast<int>(std::ceil(hv / kLeafDim));  // the kernel's reach in leaves
  result.estimated_bytes = guard_grid_memory(bins.cell_keys, live.size(), R, hv, s);

  // 3. The target leaves (or blocks of them); 4. each gathers the splats around it.
  const std::vector<Splat> splats = make_splats(particles, bins, s);
  FloatGrid::Ptr grid =
      s.simple ? density_grid_simple(target_leaves(bins.cell_keys, R), bins, splats, R, hv, s, result.leaves)
               : density_grid_fast(target_blocks(bins.cell_keys, R), bins, splats, R, hv, s, result.leaves);
  result.active_voxels = static_cast<std::size_t>(grid->activeVoxelCount());
  result.density = s.keep_density ? volume_of(grid, origin, v) : std::make_shared<Volume>(origin, v);
  result.splat_seconds = seconds_since(t0);

  // 5. The isosurface.
  const auto t1 = std::chrono::steady_clock::now();
  Polygons polygons;
  result.mesh = result.leaves > 0 ? iso_surface(std::move(grid), origin, s, s.keep_level_set ? &polygons : nullptr,
                                                result.band_leaves, result.mesher_seconds)
                                  : std::make_shared<Mesh>(origin);
  result.mesh_seconds = seconds_since(t1);

  // 6. The level set, only when asked for, after its guard.
  if (s.keep_level_set) {
    const auto t2 = std::chrono::steady_clock::now();
    guard_level_set_memory(*result.mesh, s, result.estimated_bytes);
    result.level_set = level_set_of(polygons, origin, v, s.level_set_half_width);
    result.level_set_voxels = result.level_set->active_voxels();
    result.level_set_seconds = seconds_since(t2);
  } else {
    result.level_set = std::make_shared<Volume>(origin, v);
  }
  return result;
}

SPILLWAY_REGISTER_VALUE_TYPE(Volume, "A scalar field on a sparse OpenVDB grid at a double origin (density_grid.hpp).");

}  // namespace spillway::surface
