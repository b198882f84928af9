// MarchingCubes, the mesh and volume value types, and the Writer's mesh (.ply, .obj)
// and volume (.vdb) formats: nodes driven through the registry with a stand-in
// context, and one graph run by the real program.
//
// The a-priori bounds (set before running, from the method, not from results):
//  - enclosed volume within 10% of the analytic one: the lattice approximates the
//    shape to about d/2 at the surface, the kernel rounds edges over about h;
//  - vertices within one voxel + d/2 of the analytic surface, d the spacing (marching
//    cubes places vertices on voxel edges by linear interpolation: within a voxel;
//    the lattice's own surface is within d/2 of the analytic one). Near box edges and
//    corners the kernel rounds the surface: there the bound is h.
#include <gtest/gtest.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>

#include "spillway/database/group_db.hpp"
#include "spillway/surface/density_grid.hpp"
#include "spillway/mesh.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"
#include "fake_context.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway;
using spillway::Mesh;
using spillway::surface::Volume;

namespace {

constexpr double kSpacing = 0.02;  // d: the SPHSolver's spacing at particle_radius 0.01
constexpr double kVoxel = 0.01;
constexpr double kKernel = 0.04;

using spillway::testing::FakeContext;

std::unique_ptr<Node> make_node(const std::string& type, const Params& params) {
  const RegisteredNode* node = Registry::instance().find(type);
  if (node == nullptr) throw std::runtime_error(type + " is not registered");
  return node->factory(params);
}

struct Surface {
  std::shared_ptr<const Mesh> mesh;
  std::shared_ptr<const Volume> density;
  std::map<std::string, double> metrics;
  std::shared_ptr<const Volume> level_set;
};

/// Runs MarchingCubes on `particles`; `overrides` replace the defaults.
Surface march(std::shared_ptr<const Particles> particles, const std::map<std::string, ParamValue>& overrides = {}) {
  FakeContext ctx;
  std::map<std::string, ParamValue> params = {
      {"kernel_radius", kKernel}, {"voxel_size", kVoxel},      {"iso", 0.5},
      {"particle_spacing", kSpacing}, {"smoothing", std::int64_t{0}}, {"memory_limit_mb", 4096.0},
      {"normals", false},         {"keep_density", false},     {"keep_level_set", false},
      {"level_set_half_width", 3.0}};
  for (const auto& [k, v] : overrides) params[k] = v;
  for (const auto& [k, v] : params) ctx.params_.set(k, v);
  ctx.inputs["particles"] = std::move(particles);
  make_node("MarchingCubes", ctx.params_)->compute(ctx);
  return {std::dynamic_pointer_cast<const Mesh>(ctx.outputs.at("mesh")),
          std::dynamic_pointer_cast<const Volume>(ctx.outputs.at("density")), ctx.metrics,
          std::dynamic_pointer_cast<const Volume>(ctx.outputs.at("level_set"))};
}

/// Lattice points (spacing d, cell-centred: (i + 1/2) d) inside `inside`, shifted by `shift`.
std::shared_ptr<Particles> lattice(const std::function<bool(double, double, double)>& inside, int half_cells,
                                   std::array<double, 3> shift = {0, 0, 0},
                                   std::optional<std::array<double, 3>> origin = std::nullopt,
                                   std::optional<float> weight = std::nullopt, std::uint64_t first_id = 0) {
  ParticlesBuilder b;
  if (origin) b.origin(*origin);
  std::uint64_t id = first_id;
  for (int i = -half_cells; i < half_cells; ++i)
    for (int j = -half_cells; j < half_cells; ++j)
      for (int k = -half_cells; k < half_cells; ++k) {
        const double x = (i + 0.5) * kSpacing, y = (j + 0.5) * kSpacing, z = (k + 0.5) * kSpacing;
        if (!inside(x, y, z)) continue;
        b.add(id++, {x + shift[0], y + shift[1], z + shift[2]}, {0, 0, 0}, std::nullopt, weight);
      }
  return std::make_shared<Particles>(std::move(b).build());
}

constexpr double kSphereR = 0.15;
bool in_sphere(double x, double y, double z) { return x * x + y * y + z * z < kSphereR * kSphereR; }
// A 0.40 x 0.32 x 0.24 m box, centred (lattice cells fill it exactly): 12 to 20 particles across, every
// side at least 6 h, so that the rounding of its edges (over about h) stays a small part of the volume.
constexpr double kBox[3] = {0.20, 0.16, 0.12};
bool in_box(double x, double y, double z) {
  return std::fabs(x) < kBox[0] && std::fabs(y) < kBox[1] && std::fabs(z) < kBox[2];
}

std::string mesh_hash(const Mesh& m) {
  Hasher h;
  m.hash(h);
  return h.hex();
}

}  // namespace

TEST(Surface, ASphereAtRestGivesAClosedMeshOfTheRightVolume) {
  const auto particles = lattice(in_sphere, 10);
  const Surface s = march(particles);
  ASSERT_FALSE(s.mesh->empty());
  EXPECT_EQ(s.mesh->open_edges(), 0u);
  const double analytic = 4.0 / 3.0 * std::numbers::pi * std::pow(kSphereR, 3);
  const double volume = s.mesh->signed_volume();
  double worst = 0.0;
  for (std::size_t i = 0; i < s.mesh->vertex_count(); ++i) {
    const auto v = s.mesh->absolute_vertex(i);
    worst = std::max(worst, std::fabs(std::hypot(v[0], v[1], v[2]) - kSphereR));
  }
  std::printf("[sphere] %zu particles: %zu vertices, %zu triangles, volume %.6f m^3 vs %.6f (%+.2f%%), "
              "worst vertex %.4f m from the sphere\n",
              particles->size(), s.mesh->vertex_count(), s.mesh->triangle_count(), volume, analytic,
              100 * (volume / analytic - 1), worst);
  EXPECT_NEAR(volume, analytic, 0.10 * analytic);
  EXPECT_LE(worst, kVoxel + 0.5 * kSpacing);
}

TEST(Surface, ABoxAtRestGivesAClosedMeshOfTheRightVolume) {
  const auto particles = lattice(in_box, 10, {0.5, -0.25, 2.0});
  const Surface s = march(particles, {{"normals", true}});
  ASSERT_FALSE(s.mesh->empty());
  EXPECT_EQ(s.mesh->open_edges(), 0u);
  EXPECT_TRUE(s.mesh->has_normals());
  const double analytic = 8 * kBox[0] * kBox[1] * kBox[2];
  const double volume = s.mesh->signed_volume();
  double worst_face = 0.0, worst = 0.0;
  for (std::size_t i = 0; i < s.mesh->vertex_count(); ++i) {
    const auto v = s.mesh->absolute_vertex(i);
    const double p[3] = {v[0] - 0.5, v[1] + 0.25, v[2] - 2.0};
    // Distance to the box surface; "face" vertices are at least h from every other face plane.
    double d[3], inside_distance = 1e9;
    int near_planes = 0;
    for (int a = 0; a < 3; ++a) {
      d[a] = std::fabs(p[a]) - kBox[a];
      inside_distance = std::min(inside_distance, -d[a]);
      if (std::fabs(d[a]) < kKernel) ++near_planes;
    }
    double outside = 0.0;
    for (double c : d) outside += std::max(c, 0.0) * std::max(c, 0.0);
    const double distance = outside > 0 ? std::sqrt(outside) : inside_distance;
    worst = std::max(worst, distance);
    if (near_planes <= 1) worst_face = std::max(worst_face, distance);
  }
  std::printf("[box] %zu particles: volume %.6f m^3 vs %.6f (%+.2f%%), worst vertex on faces %.4f m, anywhere %.4f m\n",
              particles->size(), volume, analytic, 100 * (volume / analytic - 1), worst_face, worst);
  EXPECT_NEAR(volume, analytic, 0.10 * analytic);
  EXPECT_LE(worst_face, kVoxel + 0.5 * kSpacing);
  EXPECT_LE(worst, kKernel);
  // Normals point outwards: at a vertex on the top face, +z.
  for (std::size_t i = 0; i < s.mesh->vertex_count(); ++i) {
    const auto v = s.mesh->absolute_vertex(i);
    if (std::fabs(v[0] - 0.5) < 0.05 && std::fabs(v[1] + 0.25) < 0.05 && v[2] - 2.0 > 0) {
      EXPECT_GT(s.mesh->normals()[3 * i + 2], 0.9f);
    }
  }
}

TEST(Surface, TwoHalfWeightedCopiesBlendIntoOneSurface) {
  // A cross-fade: two groups on the same places with weights 0.5 and 0.5 give the field,
  // and so the mesh, of one group at weight 1 (up to float rounding).
  const auto one = march(lattice(in_sphere, 10, {}, std::nullopt, 1.0f));
  ParticlesBuilder b;
  const auto half = lattice(in_sphere, 10, {}, std::nullopt, 0.5f);
  for (int copy = 0; copy < 2; ++copy)
    for (std::size_t i = 0; i < half->size(); ++i)
      b.add(copy * 100000 + i, half->absolute_position(i), {0, 0, 0}, std::nullopt, 0.5f);
  const auto two = march(std::make_shared<Particles>(std::move(b).build()));
  EXPECT_EQ(two.mesh->vertex_count(), one.mesh->vertex_count());
  EXPECT_NEAR(two.mesh->signed_volume(), one.mesh->signed_volume(), 1e-5 * one.mesh->signed_volume());
  EXPECT_EQ(two.mesh->open_edges(), 0u);
}

TEST(Surface, AnEmptyFrameGivesAnEmptyMesh) {
  const auto empty = std::make_shared<Particles>(ParticlesBuilder().build());
  const Surface s = march(empty, {{"keep_density", true}});
  EXPECT_TRUE(s.mesh->empty());
  EXPECT_EQ(s.mesh->vertex_count(), 0u);
  EXPECT_FALSE(s.density->empty());  // kept, with no voxels
  EXPECT_EQ(s.density->active_voxels(), 0u);
  // Every weight zero (a group faded out entirely): empty too.
  const Surface faded = march(lattice(in_sphere, 10, {}, std::nullopt, 0.0f));
  EXPECT_TRUE(faded.mesh->empty());
  // A single particle: too little water to reach iso 0.5 -> empty; at a low iso, a small closed blob.
  ParticlesBuilder b;
  b.add(1, {3, 4, 5}, {0, 0, 0});
  const auto single = std::make_shared<Particles>(std::move(b).build());
  EXPECT_TRUE(march(single).mesh->empty());
  const Surface blob = march(single, {{"iso", 0.01}});
  EXPECT_FALSE(blob.mesh->empty());
  EXPECT_EQ(blob.mesh->open_edges(), 0u);
  EXPECT_GT(blob.mesh->signed_volume(), 0.0);
}

TEST(Surface, TheMemoryGuardRefusesWithTheEstimate) {
  const auto particles = lattice(in_sphere, 10);
  try {
    march(particles, {{"voxel_size", 0.0004}, {"memory_limit_mb", 64.0}});
    FAIL() << "expected a refusal";
  } catch (const NodeError& e) {
    const std::string what = e.what();
    std::printf("[guard] %s\n  hint: %s\n", e.what(), e.hint.c_str());
    EXPECT_NE(what.find("would need about"), std::string::npos) << what;
    EXPECT_NE(what.find("memory_limit_mb = 64"), std::string::npos) << what;
    EXPECT_NE(e.hint.find("raise voxel_size to about"), std::string::npos) << e.hint;
  }
  // The default budget takes the default settings with room to spare, and the metric says the estimate.
  const Surface s = march(particles);
  EXPECT_GT(s.metrics.at("estimated_mb"), 0.0);
  EXPECT_LT(s.metrics.at("estimated_mb"), 100.0);
  EXPECT_GE(s.metrics.at("estimated_mb") * 1024 * 1024, s.metrics.at("active_voxels") * 4.0);
}

TEST(Surface, OneAndTwoThreadsGiveTheSameMesh) {
  // A jittered cloud of ~30k particles with weights: many leaves, so both threads work.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-0.3 * kSpacing, 0.3 * kSpacing);
  std::uniform_real_distribution<float> w(0.2f, 1.0f);
  ParticlesBuilder b;
  std::uint64_t id = 0;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      for (int k = 0; k < 20; ++k) {
        if ((i - 20) * (i - 20) + (k - 10) * (k - 10) > 150 && j > 30) continue;
        b.add(id++, {i * kSpacing + jitter(rng), j * kSpacing + jitter(rng), k * kSpacing + jitter(rng)}, {0, 0, 0},
              std::nullopt, w(rng));
      }
  const auto particles = std::make_shared<Particles>(std::move(b).build());
  Surface one, two;
  tbb::task_arena(1).execute([&] { one = march(particles, {{"smoothing", std::int64_t{1}}, {"keep_density", true}}); });
  tbb::task_arena(2).execute([&] { two = march(particles, {{"smoothing", std::int64_t{1}}, {"keep_density", true}}); });
  ASSERT_GT(one.mesh->triangle_count(), 1000u);
  EXPECT_EQ(mesh_hash(*one.mesh), mesh_hash(*two.mesh));
  Hasher a, c;
  one.density->hash(a);
  two.density->hash(c);
  EXPECT_EQ(a.hex(), c.hex());
}

// The default path (dense blocks of leaves, the mesher on a narrow band, its output written
// straight into the mesh) against the simple one (SurfaceSettings::simple: each leaf gathered
// alone, volumeToMesh over the whole grid, its output copied): the same bits, in every setting
// that takes a different branch: weights with dead particles, a kernel reaching two leaves
// (R = 2) and a narrow one (1.25 voxels), smoothing, the field and the level set kept, a far origin.
TEST(Surface, TheFastPathGivesTheSimplePathsMeshFieldAndLevelSet) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> jitter(-0.3 * kSpacing, 0.3 * kSpacing);
  std::uniform_real_distribution<float> w(-0.3f, 1.6f);  // about 1 in 6 dead (weight <= 0)
  ParticlesBuilder b;
  b.origin({1e5, -2e5, 3e3});
  std::uint64_t id = 0;
  // A slab with a hole through it and a drop above: inside, outside and both kinds of border.
  for (int i = 0; i < 28; ++i)
    for (int j = 0; j < 24; ++j)
      for (int k = 0; k < 16; ++k) {
        if ((i - 14) * (i - 14) + (j - 12) * (j - 12) < 20) continue;
        b.add(id++,
              {1e5 + i * kSpacing + jitter(rng), -2e5 + j * kSpacing + jitter(rng), 3e3 + k * kSpacing + jitter(rng)},
              {0, 0, 0}, std::nullopt, std::max(0.0f, w(rng)));
      }
  for (int i = 0; i < 5; ++i)
    b.add(id++, {1e5 + 0.25 + i * kSpacing, -2e5 + 0.25, 3e3 + 0.45}, {0, 0, 0}, std::nullopt, 0.7f);
  const auto particles = std::make_shared<Particles>(std::move(b).build());

  struct Case {
    double kernel, voxel;
    int smoothing;
  };
  for (const Case c : {Case{kKernel, kVoxel, 0}, Case{kKernel, kVoxel, 2}, Case{0.09, 0.01, 0}, Case{0.025, 0.02, 0}}) {
    SCOPED_TRACE("kernel " + std::to_string(c.kernel) + ", voxel " + std::to_string(c.voxel) + ", smoothing " +
                 std::to_string(c.smoothing));
    surface::SurfaceSettings s;
    s.kernel_radius = c.kernel;
    s.voxel_size = c.voxel;
    s.particle_spacing = kSpacing;
    s.smoothing = c.smoothing;
    s.normals = true;
    s.keep_density = true;
    s.keep_level_set = c.smoothing == 0 && c.kernel == kKernel;  // the slow part: once is enough
    surface::SurfaceSettings simple = s;
    simple.simple = true;
    const auto fast = surface::mesh_particles(*particles, s);
    const auto slow = surface::mesh_particles(*particles, simple);
    ASSERT_GT(slow.mesh->triangle_count(), 1000u);
    EXPECT_EQ(fast.mesh->vertex_count(), slow.mesh->vertex_count());
    EXPECT_EQ(mesh_hash(*fast.mesh), mesh_hash(*slow.mesh));
    EXPECT_EQ(fast.leaves, slow.leaves);
    EXPECT_EQ(fast.active_voxels, slow.active_voxels);
    EXPECT_EQ(slow.band_leaves, slow.leaves);
    EXPECT_LE(fast.band_leaves, slow.leaves);
    if (c.voxel == kVoxel) {
      EXPECT_LT(fast.band_leaves, slow.leaves);  // 4+ leaves thick: the band left some out
    }
    for (const auto& [a, z] : {std::pair{fast.density, slow.density}, std::pair{fast.level_set, slow.level_set}}) {
      Hasher ha, hz;
      a->hash(ha);
      z->hash(hz);
      EXPECT_EQ(ha.hex(), hz.hex());
    }
    // Without the field kept, the mesher takes the grid itself (made a band in place).
    s.keep_density = false;
    s.keep_level_set = false;
    EXPECT_EQ(mesh_hash(*surface::mesh_particles(*particles, s).mesh), mesh_hash(*slow.mesh));
  }
}

TEST(Surface, AFrameFarFromTheOriginGivesTheSameMesh) {
  const std::array<double, 3> far{1e5, -2e5, 1e5};
  const auto near_particles = lattice(in_sphere, 10, {}, std::array<double, 3>{0, 0, 0});
  const auto far_particles = lattice(in_sphere, 10, far, far);
  const Surface n = march(near_particles), f = march(far_particles);
  ASSERT_EQ(n.mesh->vertex_count(), f.mesh->vertex_count());
  ASSERT_EQ(n.mesh->triangle_count(), f.mesh->triangle_count());
  double worst = 0.0;
  for (std::size_t i = 0; i < n.mesh->vertex_count(); ++i) {
    const auto a = n.mesh->absolute_vertex(i), b = f.mesh->absolute_vertex(i);
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs((b[k] - far[k]) - a[k]));
  }
  EXPECT_LE(worst, 1e-6);  // a micrometre at 2e5 m (absolute float32 would give ~16 mm steps)
  // With the origin the builder picks (the box centre, rounded), the mesh moves by less than a voxel.
  const auto auto_far = lattice(in_sphere, 10, far);
  EXPECT_NEAR(march(auto_far).mesh->signed_volume(), n.mesh->signed_volume(), 0.01 * n.mesh->signed_volume());
}

TEST(Surface, MeshValuesRoundTripThroughHdf5) {
  const Mesh m({1e5, 2, 3}, {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2},
               vertex_normals(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1},
                                       std::vector<std::uint32_t>{0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2}));
  EXPECT_EQ(m.open_edges(), 0u);
  EXPECT_NEAR(m.signed_volume(), 1.0 / 6.0, 1e-12);
  spillway::testing::TempDir dir;
  {
    auto f = h5::File::create(dir.path() / "m.h5");
    m.save(f);
  }
  const auto f = h5::File::open(dir.path() / "m.h5");
  const auto back = std::dynamic_pointer_cast<const Mesh>(load_value("mesh", f));
  ASSERT_TRUE(back);
  EXPECT_EQ(mesh_hash(*back), mesh_hash(m));
  EXPECT_EQ(back->origin()[0], 1e5);
  EXPECT_THROW(Mesh({0, 0, 0}, {0, 0, 0}, {0, 0, 1}), std::invalid_argument);
  EXPECT_FALSE(Mesh({0, 0, 0}, {0, NAN, 0}, {}).find_non_finite() == std::nullopt);
  // A volume round-trips too (the OpenVDB stream in a u8 dataset).
  const Surface s = march(lattice(in_sphere, 10), {{"keep_density", true}});
  {
    auto g = h5::File::create(dir.path() / "v.h5");
    s.density->save(g);
  }
  const auto g = h5::File::open(dir.path() / "v.h5");
  const auto volume = std::dynamic_pointer_cast<const Volume>(load_value("volume", g));
  ASSERT_TRUE(volume);
  Hasher a, b;
  volume->hash(a);
  s.density->hash(b);
  EXPECT_EQ(a.hex(), b.hex());
  // Deep inside the sphere the fluid fraction is about 1 (the normalised kernel sum at rest).
  EXPECT_NEAR(volume->sample({0, 0, 0}), 1.0, 0.1);
}

// ---- The level set ----------------------------------------------------------------------------

TEST(SurfaceLevelSet, ASphereGivesItsSignedDistance) {
  // A priori: the level set is the distance to the mesh (meshToLevelSet), so at the mesh's
  // vertices it is 0 up to trilinear interpolation over one voxel (bound: a voxel; expected
  // far less), and along a radius it is r - R_mesh up to the mesh's own deviation from a
  // sphere (max |vertex radius - R_mesh|) plus half a voxel of interpolation.
  const auto particles = lattice(in_sphere, 10, {0.5, -0.25, 2.0});
  const Surface plain = march(particles);
  EXPECT_TRUE(plain.level_set->empty());  // not kept: nothing computed
  EXPECT_EQ(plain.metrics.count("level_set_voxels"), 0u);
  const Surface s = march(particles, {{"keep_level_set", true}});
  ASSERT_TRUE(s.level_set && !s.level_set->empty());
  EXPECT_EQ(s.level_set->kind(), surface::VolumeKind::LevelSet);
  EXPECT_EQ(s.level_set->kind_name(), "level_set");
  EXPECT_EQ(mesh_hash(*s.mesh), mesh_hash(*plain.mesh));  // the mesh does not change
  EXPECT_GT(s.metrics.at("level_set_voxels"), 0.0);
  const auto& o = s.level_set->origin();
  const auto& mo = s.mesh->origin();
  ASSERT_EQ(o, mo);
  const std::array<double, 3> centre{0.5 - o[0], -0.25 - o[1], 2.0 - o[2]};  // the sphere's centre, local
  const double background = 3 * kVoxel;
  EXPECT_NEAR(s.level_set->sample(centre), -background, 1e-6);  // inside, beyond the band
  EXPECT_NEAR(s.level_set->sample({centre[0] + 0.3, centre[1], centre[2]}), background, 1e-6);  // outside
  double radius_sum = 0.0, at_vertex = 0.0;
  for (std::size_t i = 0; i < s.mesh->vertex_count(); ++i) {
    const auto v = s.mesh->vertices().subspan(3 * i, 3);
    const std::array<double, 3> p{v[0], v[1], v[2]};
    radius_sum += std::hypot(p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]);
    at_vertex = std::max(at_vertex, std::fabs(s.level_set->sample(p)));
  }
  const double r_mesh = radius_sum / static_cast<double>(s.mesh->vertex_count());
  double spread = 0.0;
  for (std::size_t i = 0; i < s.mesh->vertex_count(); ++i) {
    const auto v = s.mesh->vertices().subspan(3 * i, 3);
    spread = std::max(spread, std::fabs(std::hypot(v[0] - centre[0], v[1] - centre[1], v[2] - centre[2]) - r_mesh));
  }
  double radial = 0.0;
  const double directions[][3] = {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}, {0.6, 0.8, 0}, {0.48, -0.6, 0.64}};
  for (const auto& d : directions)
    for (double t = -2 * kVoxel; t <= 2 * kVoxel + 1e-12; t += 0.25 * kVoxel) {
      const double r = r_mesh + t;
      const std::array<double, 3> p{centre[0] + r * d[0], centre[1] + r * d[1], centre[2] + r * d[2]};
      radial = std::max(radial, std::fabs(s.level_set->sample(p) - t));
    }
  std::printf(
      "[level set] %zu band voxels, |phi| at vertices <= %.2e m, R_mesh %.4f m (vertex spread %.4f m), "
      "|phi - (r - R_mesh)| <= %.4f m over +/- 2 voxels\n",
      s.level_set->active_voxels(), at_vertex, r_mesh, spread, radial);
  EXPECT_LE(at_vertex, kVoxel);
  EXPECT_LE(radial, spread + 0.5 * kVoxel);
  // A wider band: the interior reads -half width x voxel.
  const Surface wide = march(particles, {{"keep_level_set", true}, {"level_set_half_width", 5.0}});
  EXPECT_NEAR(wide.level_set->sample(centre), -5 * kVoxel, 1e-6);
  EXPECT_GT(wide.level_set->active_voxels(), s.level_set->active_voxels());
  // One and two threads: the same level set.
  Surface one, two;
  tbb::task_arena(1).execute([&] { one = march(particles, {{"keep_level_set", true}}); });
  tbb::task_arena(2).execute([&] { two = march(particles, {{"keep_level_set", true}}); });
  Hasher a, b;
  one.level_set->hash(a);
  two.level_set->hash(b);
  EXPECT_EQ(a.hex(), b.hex());
}

TEST(SurfaceLevelSet, AnEmptyFrameGivesAnAllOutsideLevelSet) {
  const auto empty = std::make_shared<Particles>(ParticlesBuilder().build());
  const Surface s = march(empty, {{"keep_level_set", true}});
  ASSERT_FALSE(s.level_set->empty());
  EXPECT_EQ(s.level_set->active_voxels(), 0u);
  EXPECT_NEAR(s.level_set->sample({0, 0, 0}), 3 * kVoxel, 1e-7);
  // Too little water for a surface: likewise all outside.
  ParticlesBuilder b;
  b.add(1, {3, 4, 5}, {0, 0, 0});
  const Surface single = march(std::make_shared<Particles>(std::move(b).build()), {{"keep_level_set", true}});
  EXPECT_TRUE(single.mesh->empty());
  EXPECT_EQ(single.level_set->active_voxels(), 0u);
  EXPECT_GT(single.level_set->sample({0, 0, 0}), 0.0);
}

TEST(SurfaceLevelSet, TheMemoryGuardCountsTheBand) {
  const auto particles = lattice(in_sphere, 10);
  const double density_mb = march(particles).metrics.at("estimated_mb");
  // 1 MB over the density's estimate: the default band (~0.3 MB) fits, a 1000-voxel one does not.
  const Surface fits = march(particles, {{"keep_level_set", true}, {"memory_limit_mb", density_mb + 1.0}});
  EXPECT_GT(fits.level_set->active_voxels(), 0u);
  try {
    march(particles,
          {{"keep_level_set", true}, {"level_set_half_width", 1000.0}, {"memory_limit_mb", density_mb + 1.0}});
    FAIL() << "expected a refusal";
  } catch (const NodeError& e) {
    std::printf("[level set guard] %s\n  hint: %s\n", e.what(), e.hint.c_str());
    EXPECT_NE(std::string(e.what()).find("level set's band"), std::string::npos) << e.what();
    EXPECT_NE(e.hint.find("lower level_set_half_width"), std::string::npos) << e.hint;
  }
}

TEST(SurfaceLevelSet, RoundTripsThroughHdf5) {
  spillway::testing::TempDir dir;
  const Surface s = march(lattice(in_sphere, 10, {1e5, 0, 0}), {{"keep_level_set", true}});
  {
    auto f = h5::File::create(dir.path() / "ls.h5");
    s.level_set->save(f);
  }
  const auto f = h5::File::open(dir.path() / "ls.h5");
  EXPECT_EQ(f.attr_string("kind"), "level_set");
  const auto back = std::dynamic_pointer_cast<const Volume>(load_value("volume", f));
  ASSERT_TRUE(back);
  EXPECT_EQ(back->kind(), surface::VolumeKind::LevelSet);
  EXPECT_EQ(back->origin(), s.level_set->origin());
  EXPECT_EQ(back->active_voxels(), s.level_set->active_voxels());
  Hasher a, b;
  back->hash(a);
  s.level_set->hash(b);
  EXPECT_EQ(a.hex(), b.hex());
  EXPECT_EQ(back->sample({0.001, 0.002, 0.003}), s.level_set->sample({0.001, 0.002, 0.003}));
  // The same grid saved as a density hashes differently (the kind is part of the content).
  const Volume as_density(s.level_set->origin(), s.level_set->voxel_size(), s.level_set->grid());
  Hasher c;
  as_density.hash(c);
  EXPECT_NE(c.hex(), b.hex());
}

// ---- The Writer ----------------------------------------------------------------------------------

namespace {

std::string slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

FakeContext write(ValuePtr value, const std::string& path, std::optional<std::int64_t> frame,
                  const std::string& format = "auto") {
  FakeContext ctx;
  ctx.params_.set("path", path);
  ctx.params_.set("format", format);
  ctx.inputs["value"] = std::move(value);
  ctx.frame_number = frame;
  make_node("Writer", ctx.params_)->compute(ctx);
  return ctx;
}

std::vector<std::string> listing(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST(SurfaceWriter, MeshesGoToPlyAndObjFrameNumbered) {
  spillway::testing::TempDir dir;
  const Surface s = march(lattice(in_sphere, 10, {1e5, 0, 0}), {{"normals", true}});
  const std::size_t n = s.mesh->vertex_count(), m = s.mesh->triangle_count();
  write(s.mesh, (dir.path() / "out/water.{frame:04d}.ply").string(), 12);
  write(s.mesh, (dir.path() / "out/water.{frame:04d}.obj").string(), 12);
  EXPECT_EQ(listing(dir.path()), (std::vector<std::string>{"out/water.0012.obj", "out/water.0012.ply"}));

  const std::string ply = slurp(dir.path() / "out/water.0012.ply");
  const auto end = ply.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = ply.substr(0, end);
  EXPECT_EQ(ply.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(header.find("element vertex " + std::to_string(n) + "\n"), std::string::npos);
  EXPECT_NE(header.find("property double x\n"), std::string::npos);  // 1e5 m: double coordinates
  EXPECT_NE(header.find("property float nx\n"), std::string::npos);
  EXPECT_NE(header.find("element face " + std::to_string(m) + "\nproperty list uchar uint vertex_indices\n"),
            std::string::npos);
  EXPECT_EQ(ply.size(), end + 11 + n * (24 + 12) + m * 13);
  // The first vertex, absolute, in double.
  double x0;
  std::memcpy(&x0, ply.data() + end + 11, 8);
  EXPECT_EQ(x0, s.mesh->absolute_vertex(0)[0]);

  std::istringstream obj(slurp(dir.path() / "out/water.0012.obj"));
  std::size_t v = 0, vn = 0, f = 0;
  std::string line;
  bool first = true;
  while (std::getline(obj, line)) {
    if (line.rfind("v ", 0) == 0) {
      if (first) {
        std::istringstream in(line.substr(2));
        double x, y, z;
        in >> x >> y >> z;
        EXPECT_EQ(x, s.mesh->absolute_vertex(0)[0]);  // shortest round-trip digits: exact
        first = false;
      }
      ++v;
    }
    vn += line.rfind("vn ", 0) == 0;
    f += line.rfind("f ", 0) == 0;
  }
  EXPECT_EQ(v, n);
  EXPECT_EQ(vn, n);
  EXPECT_EQ(f, m);
}

TEST(SurfaceWriter, TheDensityGoesToVdb) {
  openvdb::initialize();
  spillway::testing::TempDir dir;
  const std::array<double, 3> at{1e5, 10, -3};
  const Surface s = march(lattice(in_sphere, 10, at, at), {{"keep_density", true}});
  const auto ctx = write(s.density, (dir.path() / "vol/d.####.vdb").string(), 3);
  EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"vol/d.0003.vdb"});
  EXPECT_EQ(ctx.metrics.at("bytes_written"), static_cast<double>(fs::file_size(dir.path() / "vol/d.0003.vdb")));
  openvdb::io::File file((dir.path() / "vol/d.0003.vdb").string());
  file.open();
  const auto base = file.readGrid("density");
  file.close();
  const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(grid->activeVoxelCount(), s.density->active_voxels());
  EXPECT_NEAR(grid->voxelSize()[0], kVoxel, 1e-15);
  // Absolute placement: voxel (0,0,0) sits at the origin; the centre of the sphere is full of water.
  const auto p = grid->transform().indexToWorld(openvdb::Coord(0, 0, 0));
  EXPECT_EQ(p[0], at[0]);
  EXPECT_EQ(p[1], at[1]);
  EXPECT_NEAR(grid->tree().getValue(openvdb::Coord(0, 0, 0)), 1.0, 0.1);
  // A volume that was not kept is refused with what to change.
  const Surface not_kept = march(lattice(in_sphere, 10));
  try {
    write(not_kept.density, (dir.path() / "vol/e.####.vdb").string(), 3);
    FAIL();
  } catch (const NodeError& e) {
    EXPECT_NE(e.hint.find("keep_density: true"), std::string::npos) << e.hint;
  }
  try {
    write(not_kept.level_set, (dir.path() / "vol/e.####.vdb").string(), 3);
    FAIL();
  } catch (const NodeError& e) {
    EXPECT_NE(e.hint.find("keep_level_set: true"), std::string::npos) << e.hint;
  }
}

TEST(SurfaceWriter, TheLevelSetGoesToVdbAsALevelSetNamedSurface) {
  openvdb::initialize();
  spillway::testing::TempDir dir;
  const std::array<double, 3> at{1e5, 10, -3};
  const Surface s = march(lattice(in_sphere, 10, at, at), {{"keep_level_set", true}});
  write(s.level_set, (dir.path() / "ls.vdb").string(), std::nullopt);
  openvdb::io::File file((dir.path() / "ls.vdb").string());
  file.open();
  const auto names = file.getGrids();
  file.close();
  ASSERT_EQ(names->size(), 1u);
  const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*names)[0]);
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getName(), "surface");
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
  EXPECT_NEAR(grid->background(), 3 * kVoxel, 1e-7);
  EXPECT_EQ(grid->activeVoxelCount(), s.level_set->active_voxels());
  const auto p = grid->transform().indexToWorld(openvdb::Coord(0, 0, 0));
  EXPECT_EQ(p[0], at[0]);
  EXPECT_LT(grid->tree().getValue(openvdb::Coord(0, 0, 0)), 0.0f);   // the centre: inside
  EXPECT_GT(grid->tree().getValue(openvdb::Coord(30, 0, 0)), 0.0f);  // 0.3 m out: outside
}

TEST(SurfaceWriter, FormatsRefuseWhatTheyCannotHold) {
  spillway::testing::TempDir dir;
  const Surface s = march(lattice(in_sphere, 10), {{"keep_density", true}});
  try {
    write(s.mesh, (dir.path() / "m.csv").string(), std::nullopt);
    FAIL();
  } catch (const NodeError& e) {
    EXPECT_EQ(std::string(e.what()), "csv holds only tables, and the input is a mesh");
    EXPECT_EQ(e.hint, "write it to a .ply, .obj or .h5 file instead");
  }
  try {
    write(s.density, (dir.path() / "d.obj").string(), std::nullopt);
    FAIL();
  } catch (const NodeError& e) {
    EXPECT_EQ(std::string(e.what()), "obj holds only meshes, and the input is a volume");
  }
  // Any value still goes to .h5, and a mesh to an explicitly chosen format.
  write(s.mesh, (dir.path() / "m.h5").string(), std::nullopt);
  write(s.mesh, (dir.path() / "m.dat").string(), std::nullopt, "obj");
  EXPECT_EQ(listing(dir.path()), (std::vector<std::string>{"m.dat", "m.h5"}));
}

// ---- The real program ----------------------------------------------------------------------------

namespace {

/// Writes dir/db.h5: three groups of a blob of 512 particles, moving along x, overlapping.
void write_blob_database(const fs::path& dir) {
  using spillway::database::Group;
  std::vector<Group> groups;
  for (int gi = 0; gi < 3; ++gi) {
    Group g;
    const std::size_t frames = 30;
    g.first_frame = 3 * gi;
    g.capture_frame = g.first_frame + 15;
    std::vector<std::array<float, 3>> places;
    for (int i = -4; i < 4; ++i)
      for (int j = -4; j < 4; ++j)
        for (int k = -4; k < 4; ++k)
          places.push_back({static_cast<float>((i + 0.5) * kSpacing), static_cast<float>((j + 0.5) * kSpacing),
                            static_cast<float>((k + 0.5) * kSpacing)});
    const std::size_t n = places.size();
    for (std::size_t i = 0; i < n; ++i) g.ids.push_back(1000 * gi + i);
    g.trajectory.resize(frames * n * 3);
    g.alive.assign(frames * n, 1);
    g.velocity_at_capture.assign(3 * n, 0.0f);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t r = 0; r < frames; ++r) {
        float* x = &g.trajectory[3 * (r * n + i)];
        x[0] = places[i][0] + 0.01f * (static_cast<float>(r) - 15.0f) + 0.001f * gi;
        x[1] = places[i][1];
        x[2] = places[i][2];
      }
    groups.push_back(std::move(g));
  }
  {
    const spillway::database::GroupDB db({1e5, 0.2, 0.1}, {1e5 - 0.2, -0.2, -0.1}, {1e5 + 0.2, 0.6, 0.3}, 30.0, "test",
                                         std::move(groups));
    auto f = h5::File::create(dir / "db.h5");
    db.save(f);
  }
}

}  // namespace

TEST(SurfaceGraph, FramesOfTheDatabaseAreMeshedAndWritten) {
  // Three groups of a blob of particles replayed by FrameAssembly (with cross-fade weights),
  // meshed per frame and written as PLY, OBJ and VDB.
  spillway::testing::TempDir dir;
  write_blob_database(dir.path());
  spillway::testing::write_text(
      dir.path() / "g.yaml",
      "spillway: 1\nframes: 0:1\nnodes:\n"
      "  db:\n    type: GroupDB\n    params: {file: db.h5}\n"
      "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
      "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
      "  frames:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
      "  surface:\n    type: MarchingCubes\n    inputs: {particles: frames.particles}\n    params: {keep_density: true}\n"
      "  ply:\n    type: Writer\n    inputs: {value: surface.mesh}\n    params: {path: \"out/s.{frame:04d}.ply\"}\n"
      "  obj:\n    type: Writer\n    inputs: {value: surface.mesh}\n    params: {path: \"out/s.{frame:04d}.obj\"}\n"
      "  vdb:\n    type: Writer\n    inputs: {value: surface.density}\n    params: {path: \"out/s.{frame:04d}.vdb\"}\n"
      "outputs: [ply, obj, vdb]\n");
  const auto r = spillway::testing::run_spillway({"run", "g.yaml", "--cache", "off"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(listing(dir.path() / "out"),
            (std::vector<std::string>{"s.0000.obj", "s.0000.ply", "s.0000.vdb", "s.0001.obj", "s.0001.ply",
                                      "s.0001.vdb"}));
  const std::string ply = slurp(dir.path() / "out/s.0001.ply");
  EXPECT_NE(ply.find("element face "), std::string::npos);
  EXPECT_EQ(ply.find("element face 0\n"), std::string::npos);  // water is there
  // A mesh into a CSV is caught before anything runs, naming the parameter.
  // The database's frames meshed by MarchingCubes, as a graph's first lines.
  const std::string to_surface = "spillway: 1\nframes: 0:1\nnodes:\n"
                      "  db:\n    type: GroupDB\n    params: {file: db.h5}\n"
                      "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
                      "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
                      "  frames:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
                      "  surface:\n    type: MarchingCubes\n    inputs: {particles: frames.particles}\n";
  spillway::testing::write_text(dir.path() / "bad.yaml",
                      to_surface +
                      "  csv:\n    type: Writer\n    inputs: {value: surface.mesh}\n    params: {path: \"out/s.{frame:04d}.csv\"}\n"
                      "outputs: [csv]\n");
  const auto bad = spillway::testing::run_spillway({"validate", "bad.yaml"}, dir.path(), false);
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("csv holds only tables, and the input is a mesh"), std::string::npos) << bad.err;
  // A kernel that does not reach the neighbours (h <= spacing) is refused at load time too.
  spillway::testing::write_text(dir.path() / "blobs.yaml",
                      to_surface +
                      "    params: {kernel_radius: 0.02, voxel_size: 0.005}\n"
                      "outputs: [surface]\n");
  const auto blobs = spillway::testing::run_spillway({"validate", "blobs.yaml"}, dir.path(), false);
  EXPECT_EQ(blobs.exit_code, 2);
  EXPECT_NE(blobs.err.find("blobs.yaml:"), std::string::npos) << blobs.err;
  EXPECT_NE(blobs.err.find("kernel_radius is not larger than particle_spacing"), std::string::npos) << blobs.err;
  EXPECT_NE(blobs.err.find("use a kernel_radius of 1.5 to 3 x particle_spacing"), std::string::npos) << blobs.err;
}

TEST(SurfaceGraph, TheLevelSetOfARealRunReadsBackWithOpenVdb) {
  // The real program writes a frame's particles (.h5) and its level set (.vdb); the .vdb read
  // back with OpenVDB is a level set named "surface", at its absolute place, holding the values
  // that MarchingCubes gives in this process for the same particles.
  openvdb::initialize();
  spillway::testing::TempDir dir;
  write_blob_database(dir.path());
  spillway::testing::write_text(
      dir.path() / "g.yaml",
      "spillway: 1\nframes: 1:1\nnodes:\n"
      "  db:\n    type: GroupDB\n    params: {file: db.h5}\n"
      "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
      "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
      "  frames:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
      "  surface:\n    type: MarchingCubes\n    inputs: {particles: frames.particles}\n"
      "    params: {keep_level_set: true, level_set_half_width: 4}\n"
      "  ls:\n    type: Writer\n    inputs: {value: surface.level_set}\n    params: {path: \"out/s.{frame:04d}.vdb\"}\n"
      "  p:\n    type: Writer\n    inputs: {value: frames.particles}\n    params: {path: \"out/p.{frame:04d}.h5\"}\n"
      "outputs: [ls, p]\n");
  const auto r = spillway::testing::run_spillway({"run", "g.yaml", "--cache", "off"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(listing(dir.path() / "out"), (std::vector<std::string>{"p.0001.h5", "s.0001.vdb"}));

  const auto pf = h5::File::open(dir.path() / "out/p.0001.h5");
  const auto particles = std::dynamic_pointer_cast<const Particles>(load_value("particles", pf));
  ASSERT_TRUE(particles);
  ASSERT_GT(particles->size(), 0u);
  const Surface here = march(particles, {{"keep_level_set", true}, {"level_set_half_width", 4.0}});
  ASSERT_FALSE(here.mesh->empty());

  openvdb::io::File file((dir.path() / "out/s.0001.vdb").string());
  file.open();
  const auto base = file.readGrid("surface");
  file.close();
  const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  ASSERT_TRUE(grid);
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
  EXPECT_NEAR(grid->background(), 4 * kVoxel, 1e-7);
  EXPECT_NEAR(grid->voxelSize()[0], kVoxel, 1e-15);
  ASSERT_EQ(grid->activeVoxelCount(), here.level_set->active_voxels());
  const auto& o = here.level_set->origin();
  const auto p0 = grid->transform().indexToWorld(openvdb::Coord(0, 0, 0));
  EXPECT_EQ(p0[0], o[0]);
  EXPECT_EQ(p0[1], o[1]);
  EXPECT_EQ(p0[2], o[2]);
  double worst = 0.0;
  std::size_t negative = 0;
  for (auto it = grid->cbeginValueOn(); it; ++it) {
    const openvdb::Coord c = it.getCoord();
    const double here_value = here.level_set->sample({c.x() * kVoxel, c.y() * kVoxel, c.z() * kVoxel});
    worst = std::max(worst, std::fabs(static_cast<double>(*it) - here_value));
    negative += *it < 0.0f;
  }
  EXPECT_LE(worst, 1e-6);
  EXPECT_GT(negative, 0u);  // the band has an inside
  // The absolute place: the level set is 0 at the mesh's vertices, read through the file's transform.
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(*grid);
  double at_vertex = 0.0;
  for (std::size_t i = 0; i < here.mesh->vertex_count(); ++i) {
    const auto v = here.mesh->absolute_vertex(i);
    at_vertex = std::max(at_vertex, std::fabs(static_cast<double>(sampler.wsSample(openvdb::Vec3d(v[0], v[1], v[2])))));
  }
  EXPECT_LE(at_vertex, kVoxel);
}
