// The Preview node: a PNG-ready picture of a mesh and/or particles (renderer in render.hpp).
#include <chrono>
#include <cmath>

#include "spillway/common/param_builders.hpp"
#include "spillway/mesh.hpp"
#include "image.hpp"
#include "render.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::preview {

namespace {
using nodes::enum_param;
using nodes::float_param;
using nodes::int_param;
using nodes::vec3_param;
using nodes::vec3_value;

/// A 3-vector that may be left out (default []: not given).
ParamSpec optional_point(std::string name, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::FloatList;
  p.default_value = std::vector<double>{};
  p.units = "m";
  p.doc = std::move(doc);
  return p;
}

ParamSpec colour_param(std::string name, std::vector<double> def, std::string doc) {
  ParamSpec p = vec3_param(std::move(name), std::move(def), "", std::move(doc));
  p.min = 0.0;
  p.max = 1.0;
  return p;
}

std::optional<std::array<double, 3>> optional_vec3(const Params& p, const std::string& name) {
  const auto& v = p.get_floats(name);
  if (v.size() != 3) return std::nullopt;
  return std::array<double, 3>{v[0], v[1], v[2]};
}

double length(const std::array<double, 3>& a) {
  return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}
bool parallel(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const std::array<double, 3> c{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  return length(c) < 1e-6 * length(a) * length(b);
}

/// The Preview node's own checks: its inputs, the camera's parameters and the particles' radius.
std::vector<ParamProblem> check_preview(const NodeCheckContext& c) {
  std::vector<ParamProblem> problems;
  const bool mesh = c.input_types.count("mesh") != 0, particles = c.input_types.count("particles") != 0;
  if (!mesh && !particles)
    problems.push_back({"", "neither 'mesh' nor 'particles' is connected: there is nothing to show",
                        "connect 'mesh' (e.g. surface.mesh of a MarchingCubes node), 'particles' (e.g. "
                        "frames.particles of a FrameAssembly node), or both"});
  for (const char* name : {"eye", "target"}) {
    const auto n = c.params.get_floats(name).size();
    if (n != 0 && n != 3)
      problems.push_back({name, "must hold 3 numbers (x, y, z), or be [] for camera auto, got " + std::to_string(n),
                          "give [x, y, z] in metres, or leave it out"});
  }
  const auto eye = optional_vec3(c.params, "eye"), target = optional_vec3(c.params, "target");
  if (c.params.get_string("camera") == "explicit") {
    for (const auto& [name, value] : {std::pair{"eye", eye}, std::pair{"target", target}})
      if (!value)
        problems.push_back({"camera", std::string("is explicit, but ") + name + " is not given",
                            std::string("give ") + name + ": [x, y, z], or set camera: auto"});
  }
  const auto up = vec3_value(c.params, "up");
  if (length(up) == 0.0) problems.push_back({"up", "is the zero vector", "give the picture's up, e.g. [0, 0, 1]"});
  if (eye && target) {
    const std::array<double, 3> d{(*target)[0] - (*eye)[0], (*target)[1] - (*eye)[1], (*target)[2] - (*eye)[2]};
    if (length(d) == 0.0)
      problems.push_back({"eye", "is at the target", "move the eye away from the target"});
    else if (length(up) > 0.0 && parallel(d, up))
      problems.push_back({"up", "is parallel to the view from eye to target",
                          "choose an up across the view direction, or move the eye"});
  } else if (!eye) {
    const auto dir = vec3_value(c.params, "view_direction");
    if (length(dir) == 0.0)
      problems.push_back({"view_direction", "is the zero vector", "give a direction, e.g. [0.55, -1, 0.7]"});
    else if (length(up) > 0.0 && parallel(dir, up))
      problems.push_back({"view_direction", "is parallel to up: the camera's roll is undefined",
                          "tilt view_direction away from up, e.g. [0.55, -1, 0.7]"});
  }
  return problems;
}

}  // namespace

class Preview final : public Node {
 public:
  explicit Preview(const Params& p) {
    settings_.width = static_cast<std::size_t>(p.get_int("width"));
    settings_.height = static_cast<std::size_t>(p.get_int("height"));
    settings_.eye = optional_vec3(p, "eye");
    settings_.target = optional_vec3(p, "target");
    settings_.view_direction = vec3_value(p, "view_direction");
    settings_.up = vec3_value(p, "up");
    settings_.fov_degrees = p.get_float("fov_degrees");
    settings_.particle_radius = p.get_float("particle_radius");
    settings_.colour = vec3_value(p, "colour");
    settings_.background = vec3_value(p, "background");
    settings_.memory_limit_mb = p.get_float("memory_limit_mb");
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Preview";
    s.version = "2";  // 2: rasterised (was OpenVDB level sets and its ray tracer)
    s.category = "preview";
    s.frames = FrameMode::Inherit;
    s.doc =
        "A picture of a mesh and/or particles, to look at a frame without a 3D package (write it with a Writer to "
        "a .png). It rasterises the geometry itself through a pinhole camera: the mesh's triangles with "
        "perspective-correct vertex normals (the mesh's own, else area-weighted face normals) and the particles as "
        "exact spheres of particle_radius (particles of weight 0 are left out), nearest surface first. "
        "Shading: one light fixed to the camera (above, left, behind it), Lambert diffuse + ambient + a small "
        "highlight in linear light, two-sided, `colour` decoded and the result encoded with gamma 2.2, clamped to "
        "8 bits; the background is a vertical gradient from `background` (top) to 0.8 x `background` (bottom). "
        "camera auto (the default) frames the content's bounding box seen from view_direction, so a graph needs "
        "no tuning; an eye or target that is given is used as given. The geometry and the camera are local to "
        "the content's origin, so far coordinates keep their precision. No content (an empty mesh, no particles) "
        "gives the background alone. The image does not depend on the number of threads. A picture whose buffers "
        "would need more than memory_limit_mb is refused with the estimate, before they are allocated.";
    s.inputs = {
        PortSpec{"mesh", Mesh::type(), "a surface to show (e.g. a MarchingCubes mesh)", true},
        PortSpec{"particles", Particles::type(), "particles to show as spheres (e.g. a FrameAssembly frame)", true}};
    s.outputs = {PortSpec{"image", Image::type(), "the picture: RGB, 8 bits a channel, top row first", false}};
    s.params = {
        int_param("width", 640, "image width, pixels", 1, 16384),
        int_param("height", 360, "image height, pixels", 1, 16384),
        enum_param("camera", "auto", {"auto", "explicit"},
                   "auto: what of eye and target is not given frames the content; explicit: eye and target are "
                   "both required"),
        optional_point("eye", "camera position (absolute); [] (not given): camera auto places it"),
        optional_point("target", "the point the camera looks at (absolute); [] (not given): the content's centre"),
        vec3_param("view_direction", std::vector<double>{0.55, -1.0, 0.7}, "",
                   "camera auto: from the target towards the eye (the default is a 3/4 view from -y, downstream "
                   "and above, for a flow along +x under gravity -z)"),
        vec3_param("up", std::vector<double>{0.0, 0.0, 1.0}, "", "the direction that is up in the picture"),
        float_param("fov_degrees", 40.0, "deg", "horizontal field of view", 1.0, 170.0),
        float_param("particle_radius", 0.01, "m",
                    "radius of the spheres drawn for particles (the SPHSolver's particle_radius)",
                    1e-4, 100.0),
        colour_param("colour", {0.13, 0.42, 0.75}, "RGB of the water, 0 to 1 (display values)"),
        colour_param("background", {0.93, 0.94, 0.96}, "RGB of the top of the background gradient, 0 to 1"),
        float_param("memory_limit_mb", 2048.0, "MB",
                    "refuse a picture whose depth buffer, image and copies of the content would need more than this", 1.0,
                    1e9),
    };
    s.check = check_preview;
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto mesh = ctx.input_as<Mesh>("mesh");
    const auto particles = ctx.input_as<Particles>("particles");
    if (!mesh && !particles)
      throw NodeError("neither 'mesh' nor 'particles' is connected", "connect a mesh, particles, or both");
    const auto t0 = std::chrono::steady_clock::now();
    PreviewResult r;
    try {
      r = render_preview(mesh.get(), particles.get(), settings_, [&ctx] { ctx.check_cancelled(); });
    } catch (const PreviewTooLarge& e) {
      throw NodeError(e.what(), e.hint);
    } catch (const std::invalid_argument& e) {
      throw NodeError(e.what(), "check the Preview parameters");
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ctx.metric("covered_pixels", static_cast<double>(r.covered_pixels));
    ctx.metric("covered_fraction",
               static_cast<double>(r.covered_pixels) / static_cast<double>(settings_.width * settings_.height));
    ctx.metric("particles_rendered", static_cast<double>(r.particles_rendered));
    ctx.metric("triangles_rendered", static_cast<double>(r.triangles_rendered));
    ctx.metric("estimated_mb", r.estimated_bytes / (1024.0 * 1024.0));
    ctx.metric("raster_seconds", r.raster_seconds);
    ctx.metric("shade_seconds", r.shade_seconds);
    ctx.metric("render_seconds", seconds);
    ctx.set_output("image", r.image);
  }

 private:
  PreviewSettings settings_;
};

SPILLWAY_REGISTER_NODE(Preview);

}  // namespace spillway::preview
