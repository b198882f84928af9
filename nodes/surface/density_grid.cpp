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

/// A particle in index space, in binned order: its centre, its kernel's factor and the
/// voxels its support covers.
struct Splat {
  float x, y, z, c;
  int lo[3], hi[3];
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

FloatGrid::Ptr grid_of(const Volume& v) { return v.grid() ? v.grid()->grid : nullptr; }

// A large frame spends minutes in the splat loop and OpenVDB's filter and level set, none
// of which returned to the node before it was done: an interrupt went unheard until then
// (issue 15). The splat loop checks per chunk, OpenVDB's phases poll this interrupter, and
// each stage ends with a check.
struct Interrupter {
  void start(const char* = nullptr) {}
  void end() {}
  bool wasInterrupted(int = -1) const { return cancellation::requested(); }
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
    ls = openvdb::tools::meshToLevelSet<FloatGrid>(interrupter, *transform, polygons.points, polygons.triangles,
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

/// The binned particles in index space, with their kernels' factors and the voxels they cover.
std::vector<Splat> make_splats(const Particles& particles, const Bins& bins, const SurfaceSettings& s, double hv) {
  const double v = s.voxel_size, h = s.kernel_radius;
  const auto positions = particles.positions();
  const auto weight = particles.weight();
  const double coefficient = std::pow(s.particle_spacing, 3) * 315.0 / (64.0 * std::numbers::pi * std::pow(h, 9)) *
                             std::pow(v, 6);  // phi in voxel units: V W = coefficient * (hv^2 - r^2)^3
  const float hvf = static_cast<float>(hv);
  std::vector<Splat> splats(bins.binned.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, bins.binned.size(), 4096), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const std::uint32_t i = bins.binned[k].second;
      Splat& p = splats[k];
      p.x = static_cast<float>(positions[3 * i] / v);
      p.y = static_cast<float>(positions[3 * i + 1] / v);
      p.z = static_cast<float>(positions[3 * i + 2] / v);
      p.c = static_cast<float>(coefficient) * (weight.empty() ? 1.0f : weight[i]);
      const float q[3] = {p.x, p.y, p.z};
      for (int a = 0; a < 3; ++a) {
        p.lo[a] = iceil(q[a] - hvf);
        p.hi[a] = ifloor(q[a] + hvf);
      }
    }
  });
  return splats;
}

/// Adds one splat's kernel to the dense 8^3 `buffer` of the leaf at voxel (ox, oy, oz);
/// returns whether it reached a voxel of the leaf.
bool add_splat(const Splat& p, int ox, int oy, int oz, float hv2, float* buffer) {
  const int x0 = std::max(ox, p.lo[0]), x1 = std::min(ox + kLeafDim - 1, p.hi[0]);
  const int y0 = std::max(oy, p.lo[1]), y1 = std::min(oy + kLeafDim - 1, p.hi[1]);
  const int z0 = std::max(oz, p.lo[2]), z1 = std::min(oz + kLeafDim - 1, p.hi[2]);
  if (x0 > x1 || y0 > y1 || z0 > z1) return false;
  bool any = false;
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
      any = true;
    }
  }
  return any;
}

/// One target leaf: gathers the particles of the cells around it, in their fixed order,
/// into `buffer` (no sharing between threads, no atomics). Null when no kernel reaches it.
LeafT* splat_leaf(std::uint64_t target, const Bins& bins, const std::vector<Splat>& splats, int R, float hv2,
                  std::vector<float>& buffer) {
  std::fill(buffer.begin(), buffer.end(), 0.0f);
  const auto lc = unpack(target);
  const int ox = static_cast<int>(lc[0]) * kLeafDim, oy = static_cast<int>(lc[1]) * kLeafDim,
            oz = static_cast<int>(lc[2]) * kLeafDim;
  bool any = false;
  for (int dx = -R; dx <= R; ++dx)
    for (int dy = -R; dy <= R; ++dy)
      for (int dz = -R; dz <= R; ++dz) {
        const std::uint64_t key = pack(lc[0] + dx, lc[1] + dy, lc[2] + dz);
        const auto it = std::lower_bound(bins.cell_keys.begin(), bins.cell_keys.end(), key);
        if (it == bins.cell_keys.end() || *it != key) continue;
        const std::size_t cell = static_cast<std::size_t>(it - bins.cell_keys.begin());
        for (std::uint32_t k = bins.cell_start[cell]; k < bins.cell_start[cell + 1]; ++k) {
          if (add_splat(splats[k], ox, oy, oz, hv2, buffer.data())) any = true;
        }
      }
  if (!any) return nullptr;
  auto* leaf = new LeafT(Coord(ox, oy, oz), 0.0f, false);
  float* values = leaf->buffer().data();
  for (openvdb::Index n = 0; n < LeafT::SIZE; ++n) {
    values[n] = buffer[n];
    if (buffer[n] > 0.0f) leaf->setValueOn(n);
  }
  return leaf;
}

/// The density grid of the splats over the target leaves (`leaves`: how many hold a value),
/// smoothed when asked.
FloatGrid::Ptr density_grid(const std::vector<std::uint64_t>& targets, const Bins& bins,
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
        leaves[t] = splat_leaf(targets[t], bins, splats, R, hv2, buffer);
      }
    });
  } catch (...) {
    for (LeafT* leaf : leaves) delete leaf;  // not yet owned by a tree
    throw;
  }
  FloatGrid::Ptr grid = FloatGrid::create(0.0f);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(s.voxel_size));
  grid->setName("density");
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  auto& tree = grid->tree();
  for (LeafT* leaf : leaves) {
    if (leaf != nullptr) {
      tree.addLeaf(leaf);
      ++leaf_count;
    }
  }
  if (s.smoothing > 0) {
    Interrupter interrupter;
    openvdb::tools::Filter<FloatGrid, FloatGrid::ValueConverter<float>::Type, Interrupter> filter(*grid, &interrupter);
    filter.gaussian(1, s.smoothing);
    stop_if_interrupted();
  }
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

  // 3. The target leaves; 4. each gathers the splats around it.
  const std::vector<std::uint64_t> targets = target_leaves(bins.cell_keys, R);
  const std::vector<Splat> splats = make_splats(particles, bins, s, hv);
  FloatGrid::Ptr grid = density_grid(targets, bins, splats, R, hv, s, result.leaves);
  result.active_voxels = static_cast<std::size_t>(grid->activeVoxelCount());
  result.splat_seconds = seconds_since(t0);

  // 5. The isosurface.
  const auto t1 = std::chrono::steady_clock::now();
  Polygons polygons;
  if (result.leaves > 0)
    openvdb::tools::volumeToMesh(*grid, polygons.points, polygons.triangles, polygons.quads, s.iso, 0.0);
  stop_if_interrupted();
  result.mesh = surface_mesh(polygons, origin, s.normals);
  result.density = s.keep_density ? volume_of(grid, origin, v) : std::make_shared<Volume>(origin, v);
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
