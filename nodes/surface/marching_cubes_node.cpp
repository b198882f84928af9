// The MarchingCubes node: the water surface of one frame (algorithm and field in
// density_grid.hpp).
#include <cmath>

#include "spillway/common/param_builders.hpp"
#include "density_grid.hpp"
#include "spillway/mesh.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::surface {

namespace {
using nodes::bool_param;
using nodes::float_param;
using nodes::int_param;
}  // namespace

class MarchingCubes final : public Node {
 public:
  explicit MarchingCubes(const Params& p) {
    settings_.kernel_radius = p.get_float("kernel_radius");
    settings_.voxel_size = p.get_float("voxel_size");
    settings_.iso = p.get_float("iso");
    settings_.particle_spacing = p.get_float("particle_spacing");
    settings_.smoothing = static_cast<int>(p.get_int("smoothing"));
    settings_.memory_limit_mb = p.get_float("memory_limit_mb");
    settings_.normals = p.get_bool("normals");
    settings_.keep_density = p.get_bool("keep_density");
    settings_.keep_level_set = p.get_bool("keep_level_set");
    settings_.level_set_half_width = p.get_float("level_set_half_width");
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "MarchingCubes";
    // 2: a leaf the kernels reach only where they are 0 is no longer kept (the density's
    // leaves and the `leaves` count can change; the mesh does not).
    s.version = "2";
    s.category = "surface";
    s.frames = FrameMode::Inherit;
    s.doc =
        "The water surface of one frame. Each particle's poly6 kernel (Mueller et al. 2003, normalised: "
        "315/(64 pi h^9) (h^2 - r^2)^3), times its cross-fade weight (1 without weights) and its rest volume "
        "particle_spacing^3, is summed into a sparse OpenVDB grid local to the frame's origin, giving a fluid "
        "fraction that is about 1 inside water at rest and 0.5 at a flat surface; the `iso` surface of that field "
        "is meshed by marching cubes (OpenVDB's volumeToMesh, quads split into triangles, oriented outwards). "
        "Overlapping groups whose weights sum to 1 blend without a seam. Vertices are float offsets from the frame "
        "origin, so far coordinates keep their precision. Parallel with oneTBB; the mesh does not depend on the "
        "number of threads. A frame whose grid would need more than memory_limit_mb is refused with the estimate, "
        "before anything is allocated. An empty frame gives an empty mesh. With keep_level_set, `level_set` is the "
        "surface as a narrow-band signed distance field (OpenVDB's meshToLevelSet of the mesh: negative inside the "
        "water, in metres, background half width x voxel size), for a .vdb Writer.";
    s.inputs = {PortSpec{"particles", Particles::type(), "the frame's particles (weights used when present)", false}};
    s.outputs = {PortSpec{"mesh", Mesh::type(), "the isosurface: a closed triangle mesh where the water is", false},
                 PortSpec{"density", Volume::type(),
                          "the fluid fraction field, for a .vdb Writer (an empty volume unless keep_density)", false},
                 PortSpec{"level_set", Volume::type(),
                          "the surface's narrow-band signed distance, negative inside the water, for a .vdb Writer "
                          "(an empty volume unless keep_level_set)",
                          false}};
    s.params = {
        float_param("kernel_radius", 0.04, "m",
                    "h, the kernel's support radius: 4 x the particle radius (2 x the spacing) of an SPHSolver with "
                    "particle_radius 0.01; larger is smoother and rounder",
                    1e-6, 100.0),
        // At least 0.1 mm, as Preview's: OpenVDB refuses a voxel under about 1.4e-5 m ("Non-zero scale
        // values required"); the range says so when the graph loads, naming the parameter.
        float_param("voxel_size", 0.01, "m", "grid spacing; the mesh resolves features of about this size", 1e-4, 100.0),
        float_param("iso", 0.5, "",
                    "level of the fluid fraction to mesh: 0.5 (half the rest value of the normalised kernel sum) puts "
                    "the surface where the water ends for a flat surface; lower inflates, higher shrinks",
                    1e-6, 100.0),
        float_param("particle_spacing", 0.02, "m",
                    "rest spacing of the particles (2 x the SPHSolver's particle_radius): each particle carries the "
                    "volume spacing^3, so the field is 1 inside water at rest",
                    1e-6, 100.0),
        int_param("smoothing", 0, "Gaussian filter passes over the field before meshing (0: none)", 0, 100),
        float_param("memory_limit_mb", 4096.0, "MB",
                    "refuse a frame whose grid would need more than this (the estimate is an upper bound)", 1.0, 1e9),
        bool_param("normals", false, "compute per-vertex normals (area-weighted) and store them in the mesh"),
        bool_param("keep_density", false, "output the field on `density` (else an empty volume: nothing to cache)"),
        bool_param("keep_level_set", false,
                   "output the surface's signed distance on `level_set` (else an empty volume: nothing computed)"),
        float_param("level_set_half_width", 3.0, "voxels",
                    "half width of the level set's narrow band: voxels within this many voxel sizes of the surface "
                    "hold the distance, the rest +/- half width x voxel_size",
                    1.0, 1000.0),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      if (c.params.get_float("kernel_radius") <= c.params.get_float("particle_spacing")) {
        // The kernel of one particle would not reach its neighbours: the field breaks into a
        // blob per particle (docs/validation.md, "Surface accuracy against run time": h = 2r).
        problems.push_back({"kernel_radius",
                            "kernel_radius is not larger than particle_spacing: each particle's kernel would end before "
                            "its neighbours and the surface would break into blobs and bubbles",
                            "use a kernel_radius of 1.5 to 3 x particle_spacing (the default 0.04 is 2 x 0.02)"});
      }
      if (c.params.get_float("voxel_size") > c.params.get_float("kernel_radius")) {
        problems.push_back({"voxel_size", "voxel_size is larger than kernel_radius: the field would be undersampled",
                            "use a voxel_size of at most kernel_radius (about a quarter of it is typical)"});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto particles = ctx.input_as<Particles>("particles");
    if (!particles) throw NodeError("input 'particles' is not connected", "connect a frame of particles");
    SurfaceResult r;
    try {
      r = mesh_particles(*particles, settings_);
    } catch (const SurfaceTooLarge& e) {
      throw NodeError(e.what(), e.hint);
    } catch (const std::invalid_argument& e) {
      throw NodeError(e.what(), "check the MarchingCubes parameters");
    }
    ctx.metric("particles", static_cast<double>(particles->size()));
    ctx.metric("active_voxels", static_cast<double>(r.active_voxels));
    ctx.metric("band_leaves", static_cast<double>(r.band_leaves));
    ctx.metric("estimated_mb", r.estimated_bytes / (1024.0 * 1024.0));
    ctx.metric("vertices", static_cast<double>(r.mesh->vertex_count()));
    ctx.metric("triangles", static_cast<double>(r.mesh->triangle_count()));
    ctx.metric("splat_seconds", r.splat_seconds);
    ctx.metric("mesh_seconds", r.mesh_seconds);
    ctx.metric("mesher_seconds", r.mesher_seconds);
    if (settings_.keep_level_set) {
      ctx.metric("level_set_voxels", static_cast<double>(r.level_set_voxels));
      ctx.metric("level_set_seconds", r.level_set_seconds);
    }
    ctx.set_output("mesh", r.mesh);
    ctx.set_output("density", r.density);
    ctx.set_output("level_set", r.level_set);
  }

 private:
  SurfaceSettings settings_;
};

SPILLWAY_REGISTER_NODE(MarchingCubes);

}  // namespace spillway::surface
