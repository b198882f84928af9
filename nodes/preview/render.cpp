// Preview renders with OpenVDB's level-set tools and ray tracer (see render.hpp). The only
// file of nodes/preview that includes OpenVDB.
#include "render.hpp"
#include "spillway/common/text.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <vector>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Composite.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/ParticlesToLevelSet.h>
#include <openvdb/tools/RayTracer.h>

#include "spillway/progress.hpp"

namespace spillway::preview {

namespace {

using openvdb::FloatGrid;
using openvdb::Vec3R;
using openvdb::tools::Film;
using Vec3 = std::array<double, 3>;

constexpr float kHalfWidth = 3.0f;     // narrow band, voxels each side (OpenVDB's default)
constexpr double kAperture = 41.2136;  // mm, PerspectiveCamera's default; only the ratio matters
constexpr double kGamma = 2.2;
constexpr double kAmbient = 0.25, kSpecular = 0.35, kShininess = 48.0;
constexpr double kGradientBottom = 0.8;  // the bottom row of the background, relative to the top
constexpr double kFrameFill = 0.9;       // the auto camera leaves 5% of the frame free at each side
constexpr std::size_t kMaxSide = 16384;

void initialise_openvdb() {
  static const bool done = [] {
    openvdb::initialize();
    return true;
  }();
  (void)done;
}

Vec3 sub(const Vec3& a, const Vec3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
Vec3 add(const Vec3& a, const Vec3& b) {
  return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
Vec3 scale(const Vec3& a, double s) {
  return {a[0] * s, a[1] * s, a[2] * s};
}
double dot(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double norm(const Vec3& a) {
  return std::sqrt(dot(a, a));
}
Vec3 unit(const Vec3& a) {
  return scale(a, 1.0 / norm(a));
}
Vec3R vdb(const Vec3& a) {
  return Vec3R(a[0], a[1], a[2]);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string mb(double bytes) { return nodes::megabytes(bytes); }
std::string num(double v) { return nodes::number(v); }

/// An axis-aligned box in the local frame.
struct Box {
  Vec3 lo{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
          std::numeric_limits<double>::infinity()};
  Vec3 hi{-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
          -std::numeric_limits<double>::infinity()};
  bool empty() const { return !(lo[0] <= hi[0]); }
  void grow(const Vec3& p, double pad = 0.0) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p[k] - pad);
      hi[k] = std::max(hi[k], p[k] + pad);
    }
  }
  void grow(const Box& b) {
    if (b.empty()) return;
    grow(b.lo);
    grow(b.hi);
  }
  /// Voxels of the box padded by `pad` voxels each side.
  double voxels(double voxel, double pad) const {
    if (empty()) return 0.0;
    double n = 1.0;
    for (int k = 0; k < 3; ++k) n *= std::floor((hi[k] - lo[k]) / voxel) + 1.0 + 2.0 * pad;
    return n;
  }
  Vec3 centre() const { return scale(add(lo, hi), 0.5); }
};

/// The particles to render, as offsets from the frame origin, for ParticlesToLevelSet.
struct ParticleList {
  using PosType = Vec3R;  // PointPartitioner needs it
  std::vector<Vec3R> positions;
  double radius = 0.0;
  std::size_t size() const { return positions.size(); }
  void getPos(std::size_t n, Vec3R& xyz) const { xyz = positions[n]; }
  void getPosRad(std::size_t n, Vec3R& xyz, openvdb::Real& r) const {
    xyz = positions[n];
    r = radius;
  }
  void getPosRadVel(std::size_t n, Vec3R& xyz, openvdb::Real& r, Vec3R& v) const {
    xyz = positions[n];
    r = radius;
    v = Vec3R(0.0);
  }
};

/// Lambert diffuse + ambient + a Blinn-Phong highlight, one directional light, linear light.
class WaterShader final : public openvdb::tools::BaseShader {
 public:
  WaterShader(const Vec3& colour_linear, const Vec3& light) : colour_(vdb(colour_linear)), light_(vdb(light)) {}
  Film::RGBA operator()(const Vec3R& /*xyz*/, const Vec3R& normal, const Vec3R& ray_dir) const override {
    Vec3R n = normal;
    const double length = n.length();
    if (!(length > 0.0))
      n = -ray_dir;
    else
      n /= length;
    const Vec3R to_eye = -ray_dir;
    if (n.dot(to_eye) < 0.0) n = -n;  // two-sided: the side the ray sees
    const double diffuse = std::max(0.0, n.dot(light_));
    Vec3R half = light_ + to_eye;
    half.normalize();
    const double highlight = kSpecular * std::pow(std::max(0.0, n.dot(half)), kShininess);
    const Vec3R c = colour_ * (kAmbient + (1.0 - kAmbient) * diffuse) + Vec3R(highlight);
    return Film::RGBA(c[0], c[1], c[2]);
  }
  openvdb::tools::BaseShader* copy() const override { return new WaterShader(*this); }

 private:
  Vec3R colour_, light_;
};

double to_linear(double display) {
  return std::pow(std::clamp(display, 0.0, 1.0), kGamma);
}
std::uint8_t to_byte(double display) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(display, 0.0, 1.0) * 255.0));
}
std::uint8_t encode(double linear) {
  return to_byte(std::pow(std::clamp(linear, 0.0, 1.0), 1.0 / kGamma));
}

std::vector<std::uint8_t> background_pixels(const PreviewSettings& s) {
  std::vector<std::uint8_t> rgb(3 * s.width * s.height);
  for (std::size_t j = 0; j < s.height; ++j) {
    const double t = s.height > 1 ? static_cast<double>(j) / static_cast<double>(s.height - 1) : 0.0;
    const double f = 1.0 - (1.0 - kGradientBottom) * t;
    const std::uint8_t row[3] = {to_byte(s.background[0] * f), to_byte(s.background[1] * f),
                                 to_byte(s.background[2] * f)};
    for (std::size_t i = 0; i < s.width; ++i)
      for (int k = 0; k < 3; ++k) rgb[3 * (j * s.width + i) + k] = row[k];
  }
  return rgb;
}

void check_settings(const PreviewSettings& s) {
  if (s.width == 0 || s.height == 0 || s.width > kMaxSide || s.height > kMaxSide)
    throw std::invalid_argument("the image must be 1 to " + std::to_string(kMaxSide) + " pixels a side, got " +
                                std::to_string(s.width) + " x " + std::to_string(s.height));
  if (!(s.voxel_size > 0.0) || !std::isfinite(s.voxel_size))
    throw std::invalid_argument("voxel_size must be positive, got " + num(s.voxel_size));
  if (!(s.fov_degrees > 0.0 && s.fov_degrees < 180.0))
    throw std::invalid_argument("fov_degrees must be in (0, 180), got " + num(s.fov_degrees));
  if (!(norm(s.up) > 0.0)) throw std::invalid_argument("up is the zero vector");
  if (!(norm(s.view_direction) > 0.0)) throw std::invalid_argument("view_direction is the zero vector");
}

/// Throws unless a camera looking along `forward` with `up` is well defined.
void check_view(const Vec3& forward, const Vec3& up, const std::string& what) {
  const double n = norm(forward);
  if (!(n > 0.0)) throw std::invalid_argument(what + ": the eye is at the target");
  if (norm(cross(scale(forward, 1.0 / n), unit(up))) < 1e-6)
    throw std::invalid_argument(what + ": the view direction is parallel to up");
}

/// Polled by OpenVDB's rasterisers, which would otherwise run a large frame to the end
/// after an interrupt; `poll` after them then stops the render.
struct Interrupter {
  void start(const char* = nullptr) {}
  void end() {}
  bool wasInterrupted(int = -1) const { return cancellation::requested(); }
};

void poll(const std::function<void()>& check_cancelled) {
  if (check_cancelled) check_cancelled();
}

/// The particles drawn: those of weight 0 are faded out of a cross-fade.
std::vector<std::size_t> drawn_particles(const Particles* particles) {
  std::vector<std::size_t> drawn;
  if (particles != nullptr) {
    const auto weights = particles->weight();
    for (std::size_t i = 0; i < particles->size(); ++i)
      if (weights.empty() || weights[i] > 0.0f) drawn.push_back(i);
  }
  return drawn;
}

/// What is drawn, in the local frame (offsets from `origin`, in double), with its bounds.
struct Content {
  std::vector<openvdb::Vec3s> points;  ///< the mesh's vertices
  ParticleList list;                   ///< the drawn particles
  Box mesh_box, particle_box;
  double area = 0.0;  ///< the mesh's surface area
};

void add_mesh(const Mesh& mesh, const Vec3& origin, Content& c) {
  const Vec3 shift = sub(mesh.origin(), origin);
  const auto v = mesh.vertices();
  c.points.resize(mesh.vertex_count());
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const Vec3 p{shift[0] + v[3 * i], shift[1] + v[3 * i + 1], shift[2] + v[3 * i + 2]};
    c.points[i] = openvdb::Vec3s(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
  }
  const auto t = mesh.triangles();
  for (std::size_t k = 0; k < t.size(); k += 3) {
    Vec3 a, b, d;
    for (int j = 0; j < 3; ++j) {
      a[j] = c.points[t[k]][j];
      b[j] = c.points[t[k + 1]][j];
      d[j] = c.points[t[k + 2]][j];
    }
    c.mesh_box.grow(a);
    c.mesh_box.grow(b);
    c.mesh_box.grow(d);
    c.area += 0.5 * norm(cross(sub(b, a), sub(d, a)));
  }
}

void add_particles(const Particles& particles, const std::vector<std::size_t>& drawn, const Vec3& origin,
                   Content& c) {
  const Vec3 shift = sub(particles.origin(), origin);
  const auto x = particles.positions();
  c.list.positions.reserve(drawn.size());
  for (std::size_t i : drawn) {
    const Vec3 p{shift[0] + x[3 * i], shift[1] + x[3 * i + 1], shift[2] + x[3 * i + 2]};
    c.list.positions.push_back(vdb(p));
    c.particle_box.grow(p, c.list.radius);
  }
}

/// The memory guard, before anything is allocated: returns the estimate in bytes, throws
/// PreviewTooLarge when it is over memory_limit_mb.
double guard_memory(const Content& c, bool has_mesh, bool has_particles, const PreviewSettings& settings) {
  const double voxel = settings.voxel_size;
  const double band_pad = kHalfWidth + 1.0;
  const double mesh_voxels =
      has_mesh ? std::min(c.mesh_box.voxels(voxel, band_pad), 1.5 * c.area / (voxel * voxel) * (2.0 * band_pad)) : 0.0;
  const double sphere_side = 2.0 * (settings.particle_radius / voxel + band_pad) + 1.0;
  const double particle_voxels =
      has_particles ? std::min(c.particle_box.voxels(voxel, band_pad),
                               static_cast<double>(c.list.size()) * sphere_side * sphere_side * sphere_side)
                    : 0.0;
  const double pixels = static_cast<double>(settings.width) * static_cast<double>(settings.height);
  const double estimated_bytes =
      (mesh_voxels + particle_voxels) * kPreviewBytesPerVoxel + pixels * (sizeof(Film::RGBA) + 3.0);
  const double limit = settings.memory_limit_mb * 1024.0 * 1024.0;
  if (estimated_bytes > limit) {
    // Voxel counts scale as voxel^-2 (a band around a surface) to voxel^-3: the cube root is safe.
    const double fit = voxel * std::cbrt(estimated_bytes / limit) * 1.05;
    throw PreviewTooLarge("the preview's level set would need about " + mb(estimated_bytes) +
                              " (memory_limit_mb is " + num(settings.memory_limit_mb) + ")",
                          "raise voxel_size to about " + num(fit) + " m, or raise memory_limit_mb", estimated_bytes);
  }
  return estimated_bytes;
}

/// Camera auto: backs off from the target along view_direction until every vertex and
/// particle (a sphere) is in the frame.
Vec3 auto_eye(const Content& c, const Box& bounds, const Mesh* mesh, const Vec3& target_local,
              const PreviewSettings& settings) {
  const double tan_h = std::tan(settings.fov_degrees * std::numbers::pi / 360.0);
  const double tan_v = tan_h * static_cast<double>(settings.height) / static_cast<double>(settings.width);
  const Vec3 back = unit(settings.view_direction);
  const Vec3 forward = scale(back, -1.0);
  check_view(forward, settings.up, "camera auto");
  const Vec3 right = unit(cross(forward, settings.up));
  const Vec3 upc = cross(right, forward);
  double distance = 1.0;
  if (!bounds.empty()) {
    distance = 0.0;
    double nearest = -std::numeric_limits<double>::infinity();
    const auto fit = [&](const Vec3& point, double pad) {
      const Vec3 p = sub(point, target_local);
      const double x = std::abs(dot(p, right)) + pad, y = std::abs(dot(p, upc)) + pad, z = dot(p, forward) - pad;
      distance = std::max({distance, x / (kFrameFill * tan_h) - z, y / (kFrameFill * tan_v) - z});
      nearest = std::max(nearest, -z);
    };
    if (mesh != nullptr) {
      for (const std::uint32_t i : mesh->triangles()) fit({c.points[i][0], c.points[i][1], c.points[i][2]}, 0.0);
    }
    for (const Vec3R& p : c.list.positions) fit({p[0], p[1], p[2]}, settings.particle_radius);
    const double size = norm(sub(bounds.hi, bounds.lo));
    distance = std::max(distance, nearest + 0.05 * size + settings.voxel_size);
  }
  return add(target_local, scale(back, distance));
}

/// The narrow-band level set of the mesh (if any) united with the particles' spheres (if
/// any); counts the particles the rasteriser drew.
FloatGrid::Ptr content_level_set(const Mesh* mesh, const Content& c, const PreviewSettings& settings,
                                 const std::function<void()>& check_cancelled, PreviewResult& result) {
  const double voxel = settings.voxel_size;
  FloatGrid::Ptr grid;
  if (mesh != nullptr) {
    const auto transform = openvdb::math::Transform::createLinearTransform(voxel);
    const auto t = mesh->triangles();
    std::vector<openvdb::Vec3I> triangles(t.size() / 3);
    for (std::size_t k = 0; k < triangles.size(); ++k)
      triangles[k] = openvdb::Vec3I(t[3 * k], t[3 * k + 1], t[3 * k + 2]);
    Interrupter interrupter;
    grid = openvdb::tools::meshToLevelSet<FloatGrid>(interrupter, *transform, c.points, triangles, kHalfWidth);
    poll(check_cancelled);
  }
  if (!c.list.positions.empty()) {
    auto spheres = openvdb::createLevelSet<FloatGrid>(voxel, kHalfWidth);
    Interrupter interrupter;
    openvdb::tools::ParticlesToLevelSet<FloatGrid, void, Interrupter> raster(*spheres, &interrupter);
    raster.setRmin(0.5);  // voxels: small spheres still show (the default 1.5 drops them)
    raster.rasterizeSpheres(c.list, settings.particle_radius);
    raster.finalize(/*prune=*/true);
    result.particles_rendered = c.list.size() - raster.getMinCount() - raster.getMaxCount();
    if (grid) {
      openvdb::tools::csgUnion(*grid, *spheres);
    } else {
      grid = spheres;
    }
    poll(check_cancelled);
  }
  return grid;
}

/// Traces `grid` from the eye into `rgb`. Unhit pixels keep the film's fill, a negative
/// value no shader returns, and so the background.
void trace(const FloatGrid& grid, const Box& bounds, const Vec3& eye_local, const Vec3& target_local,
           const PreviewSettings& settings, const std::function<void()>& check_cancelled,
           std::vector<std::uint8_t>& rgb, PreviewResult& result) {
  const Vec3 forward = sub(target_local, eye_local);
  Film film(settings.width, settings.height, Film::RGBA(-1.0f));
  const double focal = openvdb::tools::PerspectiveCamera::fieldOfViewToFocalLength(settings.fov_degrees, kAperture);
  const double extent = norm(sub(bounds.hi, bounds.lo)) + norm(forward);
  openvdb::tools::PerspectiveCamera camera(film, Vec3R(0.0), vdb(eye_local), focal, kAperture, 1e-6 * extent,
                                           std::numeric_limits<double>::max());
  camera.lookAt(vdb(target_local), vdb(settings.up));
  const Vec3 back = unit(scale(forward, -1.0));
  const Vec3 right = unit(cross(forward, settings.up));
  const Vec3 upc = cross(back, right);
  // The key light: above, to the left and behind the camera.
  const Vec3 light = unit(add(add(scale(upc, 0.8), scale(back, 0.5)), scale(right, -0.35)));
  const WaterShader shader(
      {to_linear(settings.colour[0]), to_linear(settings.colour[1]), to_linear(settings.colour[2])}, light);
  openvdb::tools::rayTrace(grid, shader, camera, /*pixelSamples=*/1, /*seed=*/0, /*threaded=*/true);
  poll(check_cancelled);
  for (std::size_t j = 0; j < settings.height; ++j)
    for (std::size_t i = 0; i < settings.width; ++i) {
      const Film::RGBA& c = film.pixel(i, j);
      if (c.r < 0.0f) continue;
      ++result.covered_pixels;
      std::uint8_t* out = &rgb[3 * (j * settings.width + i)];
      out[0] = encode(c.r);
      out[1] = encode(c.g);
      out[2] = encode(c.b);
    }
}

}  // namespace

PreviewResult render_preview(const Mesh* mesh, const Particles* particles, const PreviewSettings& settings,
                             const std::function<void()>& check_cancelled) {
  check_settings(settings);
  const double voxel = settings.voxel_size;
  const bool has_mesh = mesh != nullptr && !mesh->empty();
  const std::vector<std::size_t> drawn = drawn_particles(particles);
  const bool has_particles = !drawn.empty();
  if (has_particles && settings.particle_radius < 0.5 * voxel)
    throw std::invalid_argument("particle_radius " + num(settings.particle_radius) +
                                " m is under half a voxel (voxel_size " + num(voxel) +
                                " m): the spheres would not show");

  // The local frame: offsets from the mesh's origin (else the particles'), in double.
  const Vec3 origin = has_mesh ? mesh->origin() : has_particles ? particles->origin() : Vec3{0.0, 0.0, 0.0};

  // Bounds, surface area, and the memory guard, before anything is allocated.
  Content content;
  content.list.radius = settings.particle_radius;
  if (has_mesh) add_mesh(*mesh, origin, content);
  if (has_particles) add_particles(*particles, drawn, origin, content);
  PreviewResult result;
  result.estimated_bytes = guard_memory(content, has_mesh, has_particles, settings);

  // The camera, in the local frame.
  Box bounds = content.mesh_box;
  bounds.grow(content.particle_box);
  const bool has_content = !bounds.empty();
  const Vec3 target_local = settings.target ? sub(*settings.target, origin)
                            : has_content   ? bounds.centre()
                                            : Vec3{0.0, 0.0, 0.0};
  const Vec3 eye_local = settings.eye ? sub(*settings.eye, origin)
                                      : auto_eye(content, bounds, has_mesh ? mesh : nullptr, target_local, settings);
  result.eye = add(origin, eye_local);
  result.target = add(origin, target_local);
  check_view(sub(target_local, eye_local), settings.up, "the camera");

  std::vector<std::uint8_t> rgb = background_pixels(settings);
  if (has_content) {
    initialise_openvdb();
    const auto t0 = std::chrono::steady_clock::now();
    const FloatGrid::Ptr grid = content_level_set(has_mesh ? mesh : nullptr, content, settings, check_cancelled, result);
    result.active_voxels = static_cast<std::size_t>(grid->activeVoxelCount());
    result.level_set_seconds = seconds_since(t0);
    if (result.active_voxels > 0) {  // else degenerate triangles only: nothing to see
      const auto t1 = std::chrono::steady_clock::now();
      trace(*grid, bounds, eye_local, target_local, settings, check_cancelled, rgb, result);
      result.trace_seconds = seconds_since(t1);
    }
  }
  result.image = std::make_shared<Image>(settings.width, settings.height, std::move(rgb));
  return result;
}

}  // namespace spillway::preview
