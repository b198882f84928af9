// Preview renders by rasterising (see render.hpp): triangles with a depth buffer, particles as
// exact ray-traced spheres in the same buffer, then one shading pass.
#include "render.hpp"
#include "spillway/common/text.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "spillway/progress.hpp"

namespace spillway::preview {

namespace {

using Vec3 = std::array<double, 3>;

constexpr double kGamma = 2.2;
constexpr double kAmbient = 0.25, kSpecular = 0.35, kShininess = 48.0;
constexpr double kGradientBottom = 0.8;  // the bottom row of the background, relative to the top
constexpr double kFrameFill = 0.9;       // the auto camera leaves 5% of the frame free at each side
constexpr std::size_t kMaxSide = 16384;
constexpr std::size_t kBandRows = 8;  // rows per rasterising task: a band is one task's, whole
constexpr float kNoDepth = std::numeric_limits<float>::infinity();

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
Vec3 lerp3(const Vec3& a, const Vec3& b, double t) {
  return add(a, scale(sub(b, a), t));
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
  Vec3 centre() const { return scale(add(lo, hi), 0.5); }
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
  if (!(s.particle_radius > 0.0) || !std::isfinite(s.particle_radius))
    throw std::invalid_argument("particle_radius must be positive, got " + num(s.particle_radius));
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

void poll(const std::function<void()>& check_cancelled) {
  if (check_cancelled) check_cancelled();
}

/// What is drawn, in the local frame (offsets from the render's origin, in double).
struct Content {
  std::vector<Vec3> points;    ///< the mesh's vertices
  std::vector<Vec3> normals;   ///< unit vertex normals (the mesh's own, else area-weighted face normals)
  std::vector<Vec3> centres;   ///< the drawn particles
  Box mesh_box, particle_box;
};

void add_mesh(const Mesh& mesh, const Vec3& origin, Content& c) {
  const Vec3 shift = sub(mesh.origin(), origin);
  const auto v = mesh.vertices();
  c.points.resize(mesh.vertex_count());
  for (std::size_t i = 0; i < c.points.size(); ++i)
    c.points[i] = {shift[0] + v[3 * i], shift[1] + v[3 * i + 1], shift[2] + v[3 * i + 2]};
  const auto t = mesh.triangles();
  c.normals.assign(c.points.size(), Vec3{0.0, 0.0, 0.0});
  for (std::size_t k = 0; k < t.size(); k += 3) {
    const Vec3 &a = c.points[t[k]], &b = c.points[t[k + 1]], &d = c.points[t[k + 2]];
    c.mesh_box.grow(a);
    c.mesh_box.grow(b);
    c.mesh_box.grow(d);
    const Vec3 n = cross(sub(b, a), sub(d, a));  // twice the area, along the face normal
    for (int j = 0; j < 3; ++j) c.normals[t[k + j]] = add(c.normals[t[k + j]], n);
  }
  const auto given = mesh.normals();
  for (std::size_t i = 0; i < c.normals.size(); ++i) {
    if (!given.empty()) c.normals[i] = {given[3 * i], given[3 * i + 1], given[3 * i + 2]};
    const double n = norm(c.normals[i]);
    c.normals[i] = n > 0.0 ? scale(c.normals[i], 1.0 / n) : Vec3{0.0, 0.0, 0.0};
  }
}

void add_particles(const Particles& particles, const Vec3& origin, double radius, Content& c) {
  const Vec3 shift = sub(particles.origin(), origin);
  const auto x = particles.positions();
  const auto weights = particles.weight();
  for (std::size_t i = 0; i < particles.size(); ++i) {
    if (!weights.empty() && !(weights[i] > 0.0f)) continue;  // faded out of a cross-fade
    const Vec3 p{shift[0] + x[3 * i], shift[1] + x[3 * i + 1], shift[2] + x[3 * i + 2]};
    c.centres.push_back(p);
    c.particle_box.grow(p, radius);
  }
}

/// Bytes per pixel of the depth and normal buffers and the image, and per vertex (position and
/// normal in the local frame and in camera space), triangle (its three corners in camera space
/// and its rows) and particle (its centre and its silhouette) of the copies the render makes.
constexpr double kBytesPerPixel = 4.0 + 12.0 + 3.0, kBytesPerVertex = 24.0 + 24.0 + 48.0;
constexpr double kBytesPerTriangle = 3 * 48.0 + 8.0, kBytesPerParticle = 24.0 + 56.0;

/// The memory guard, before the buffers are allocated: returns the estimate in bytes, throws
/// PreviewTooLarge when it is over memory_limit_mb.
double guard_memory(const Mesh* mesh, const Particles* particles, const PreviewSettings& settings) {
  const double pixels = static_cast<double>(settings.width) * static_cast<double>(settings.height);
  const double vertices = mesh ? static_cast<double>(mesh->vertex_count()) : 0.0;
  const double triangles = mesh ? static_cast<double>(mesh->triangles().size() / 3) : 0.0;
  const double spheres = particles ? static_cast<double>(particles->size()) : 0.0;
  const double content = vertices * kBytesPerVertex + triangles * kBytesPerTriangle + spheres * kBytesPerParticle;
  const double estimated_bytes = pixels * kBytesPerPixel + content;
  const double limit = settings.memory_limit_mb * 1024.0 * 1024.0;
  if (estimated_bytes > limit) {
    std::string hint = "raise memory_limit_mb";
    if (content < limit) {  // a smaller picture fits
      const double side = std::sqrt((limit - content) / (kBytesPerPixel * pixels));
      hint = "lower width and height to about " + num(std::floor(side * static_cast<double>(settings.width))) +
             " x " + num(std::floor(side * static_cast<double>(settings.height))) + ", or " + hint;
    }
    throw PreviewTooLarge("the preview would need about " + mb(estimated_bytes) + " (memory_limit_mb is " +
                              num(settings.memory_limit_mb) + ")",
                          hint, estimated_bytes);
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
    if (mesh != nullptr)
      for (const std::uint32_t i : mesh->triangles()) fit(c.points[i], 0.0);
    for (const Vec3& p : c.centres) fit(p, settings.particle_radius);
    const double size = norm(sub(bounds.hi, bounds.lo));
    distance = std::max(distance, nearest + 0.05 * size);
  }
  return add(target_local, scale(back, distance));
}

/// A pinhole camera: pixel (i, j)'s centre is at (i + 0.5, j + 0.5); depth is the distance
/// along the view direction.
struct Camera {
  Vec3 eye, forward, right, up;
  double focal = 1.0;  ///< pixels
  double cx = 0.0, cy = 0.0;
  double near = 0.0;  ///< triangles are clipped here

  Camera(const Vec3& eye_local, const Vec3& target_local, const Box& bounds, const PreviewSettings& s)
      : eye(eye_local) {
    forward = unit(sub(target_local, eye_local));
    right = unit(cross(forward, s.up));
    up = cross(right, forward);
    focal = 0.5 * static_cast<double>(s.width) / std::tan(s.fov_degrees * std::numbers::pi / 360.0);
    cx = 0.5 * static_cast<double>(s.width);
    cy = 0.5 * static_cast<double>(s.height);
    near = 1e-6 * (norm(sub(bounds.hi, bounds.lo)) + norm(sub(target_local, eye_local)));
  }
  Vec3 view(const Vec3& p) const { return rotate(sub(p, eye)); }  // camera coordinates: right, up, depth
  Vec3 rotate(const Vec3& v) const { return {dot(v, right), dot(v, up), dot(v, forward)}; }
  /// The unit ray through a pixel's centre, in the local frame.
  Vec3 ray(double i, double j) const {
    const double x = (i + 0.5 - cx) / focal, y = (cy - (j + 0.5)) / focal;
    return unit(add(forward, add(scale(right, x), scale(up, y))));
  }
};

/// The depth buffer: the nearest depth per pixel and the unit normal there (0: background).
struct Buffers {
  std::size_t width, height;
  std::vector<float> depth;
  std::vector<std::array<float, 3>> normal;
  Buffers(std::size_t w, std::size_t h) : width(w), height(h), depth(w * h, kNoDepth), normal(w * h) {}
  void put(std::size_t i, std::size_t j, double z, const Vec3& n) {
    const std::size_t k = j * width + i;
    if (!(z < depth[k])) return;  // strictly nearer: a tie keeps the first, in drawing order
    depth[k] = static_cast<float>(z);
    normal[k] = {static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2])};
  }
};

/// A vertex in camera space: position (right, up, depth) and normal.
struct ViewVertex {
  Vec3 p, n;
};

/// The part of a triangle in front of the near plane (0, 3 or 4 vertices: Sutherland–Hodgman).
std::vector<ViewVertex> clip_near(const std::array<ViewVertex, 3>& tri, double near) {
  std::vector<ViewVertex> out;
  for (int k = 0; k < 3; ++k) {
    const ViewVertex &a = tri[k], &b = tri[(k + 1) % 3];
    const bool in_a = a.p[2] >= near, in_b = b.p[2] >= near;
    if (in_a) out.push_back(a);
    if (in_a != in_b) {
      const double t = (near - a.p[2]) / (b.p[2] - a.p[2]);
      out.push_back({lerp3(a.p, b.p, t), lerp3(a.n, b.n, t)});
    }
  }
  return out;
}

/// Draws one triangle (in front of the near plane) into the rows [row0, row1) of `buf`, with
/// perspective-correct normals.
void draw_triangle(const Camera& cam, const ViewVertex& a, const ViewVertex& b, const ViewVertex& c,
                   std::size_t row0, std::size_t row1, Buffers& buf) {
  const ViewVertex* v[3] = {&a, &b, &c};
  double sx[3], sy[3], iz[3];
  for (int k = 0; k < 3; ++k) {
    iz[k] = 1.0 / v[k]->p[2];
    sx[k] = cam.cx + cam.focal * v[k]->p[0] * iz[k];
    sy[k] = cam.cy - cam.focal * v[k]->p[1] * iz[k];
  }
  const double area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
  if (!(std::abs(area) > 0.0)) return;  // seen edge-on
  const double lo_x = std::min({sx[0], sx[1], sx[2]}), hi_x = std::max({sx[0], sx[1], sx[2]});
  const double lo_y = std::min({sy[0], sy[1], sy[2]}), hi_y = std::max({sy[0], sy[1], sy[2]});
  const auto first = [](double lo, std::size_t floor_at) {
    return std::max<double>(static_cast<double>(floor_at), std::ceil(lo - 0.5));
  };
  const double i0 = first(lo_x, 0), j0 = first(lo_y, row0);
  const double i1 = std::min(static_cast<double>(buf.width) - 1.0, std::floor(hi_x - 0.5));
  const double j1 = std::min(static_cast<double>(row1) - 1.0, std::floor(hi_y - 0.5));
  for (double j = j0; j <= j1; ++j) {
    const double py = j + 0.5;
    for (double i = i0; i <= i1; ++i) {
      const double px = i + 0.5;
      double w[3];
      for (int k = 0; k < 3; ++k) {  // w[k]: the sub-triangle opposite vertex k, over the whole
        const int p = (k + 1) % 3, q = (k + 2) % 3;
        w[k] = ((sx[q] - sx[p]) * (py - sy[p]) - (px - sx[p]) * (sy[q] - sy[p])) / area;
      }
      if (w[0] < 0.0 || w[1] < 0.0 || w[2] < 0.0) continue;  // inclusive: shared edges have no cracks
      const double inv = w[0] * iz[0] + w[1] * iz[1] + w[2] * iz[2];
      Vec3 n{0.0, 0.0, 0.0};
      for (int k = 0; k < 3; ++k) n = add(n, scale(v[k]->n, w[k] * iz[k] / inv));
      buf.put(static_cast<std::size_t>(i), static_cast<std::size_t>(j), 1.0 / inv, n);
    }
  }
}

/// A particle's sphere seen from the camera: its centre in camera space and the pixels its
/// silhouette can cover.
struct ViewSphere {
  Vec3 centre;             ///< local frame
  double i0, i1, j0, j1;   ///< bounding pixels, inclusive (i0 > i1: not in the picture)
};

/// The screen interval [lo, hi] (pixels from the centre, along one axis) of a sphere at
/// lateral offset `x` and depth `z`: the two planes through the eye, parallel to the other
/// screen axis, that touch it. Infinite where a plane turns past the side of the view.
std::array<double, 2> silhouette(double x, double z, double radius, double focal) {
  const double d = std::sqrt(x * x + z * z), centre = std::atan2(x, z), half = std::asin(radius / d);
  const double quarter = 0.5 * std::numbers::pi;
  const double lo = centre - half <= -quarter ? -std::numeric_limits<double>::infinity() : focal * std::tan(centre - half);
  const double hi = centre + half >= quarter ? std::numeric_limits<double>::infinity() : focal * std::tan(centre + half);
  return {lo, hi};
}

ViewSphere view_sphere(const Camera& cam, const Vec3& centre, double radius, const Buffers& buf) {
  ViewSphere s{centre, 1.0, 0.0, 1.0, 0.0};
  const Vec3 q = cam.view(centre);
  if (q[2] - radius <= cam.near) return s;  // behind the eye, or around it
  const auto x = silhouette(q[0], q[2], radius, cam.focal), y = silhouette(q[1], q[2], radius, cam.focal);
  s.i0 = std::max(0.0, std::floor(cam.cx + x[0] - 0.5));
  s.i1 = std::min(static_cast<double>(buf.width) - 1.0, std::ceil(cam.cx + x[1]));
  s.j0 = std::max(0.0, std::floor(cam.cy - y[1] - 0.5));
  s.j1 = std::min(static_cast<double>(buf.height) - 1.0, std::ceil(cam.cy - y[0]));
  return s;
}

/// Draws one sphere into the rows [row0, row1): the exact ray-sphere hit per pixel of its
/// bounding pixels, the normal in camera space.
void draw_sphere(const Camera& cam, const ViewSphere& s, double radius, std::size_t row0, std::size_t row1,
                 Buffers& buf) {
  const double j0 = std::max(s.j0, static_cast<double>(row0)), j1 = std::min(s.j1, static_cast<double>(row1) - 1.0);
  const Vec3 to_centre = sub(s.centre, cam.eye);
  const double c2 = dot(to_centre, to_centre) - radius * radius;
  for (double j = j0; j <= j1; ++j)
    for (double i = s.i0; i <= s.i1; ++i) {
      const Vec3 d = cam.ray(i, j);
      const double b = dot(d, to_centre), disc = b * b - c2;
      if (disc < 0.0) continue;
      const double t = b - std::sqrt(disc);
      const Vec3 n = scale(sub(scale(d, t), to_centre), 1.0 / radius);
      buf.put(static_cast<std::size_t>(i), static_cast<std::size_t>(j), t * dot(d, cam.forward), cam.rotate(n));
    }
}

/// The mesh's triangles in camera space, clipped at the near plane, with their rows.
struct ViewTriangles {
  std::vector<ViewVertex> corners;           ///< three per triangle
  std::vector<std::array<float, 2>> rows;    ///< first and last screen row each covers
};

ViewTriangles view_triangles(const Mesh& mesh, const Content& c, const Camera& cam) {
  std::vector<ViewVertex> vertices(c.points.size());
  tbb::parallel_for(std::size_t{0}, vertices.size(), [&](std::size_t i) {
    vertices[i] = {cam.view(c.points[i]), cam.rotate(c.normals[i])};
  });
  ViewTriangles out;
  const auto t = mesh.triangles();
  const auto push = [&](const ViewVertex& a, const ViewVertex& b, const ViewVertex& d) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const ViewVertex* v : {&a, &b, &d}) {
      const double y = cam.cy - cam.focal * v->p[1] / v->p[2];
      lo = std::min(lo, y);
      hi = std::max(hi, y);
    }
    out.corners.insert(out.corners.end(), {a, b, d});
    out.rows.push_back({static_cast<float>(std::max(lo, -1.0)), static_cast<float>(std::min(hi, 1e9))});
  };
  for (std::size_t k = 0; k < t.size(); k += 3) {
    const std::array<ViewVertex, 3> tri{vertices[t[k]], vertices[t[k + 1]], vertices[t[k + 2]]};
    if (tri[0].p[2] >= cam.near && tri[1].p[2] >= cam.near && tri[2].p[2] >= cam.near) {
      push(tri[0], tri[1], tri[2]);
      continue;
    }
    const auto poly = clip_near(tri, cam.near);
    for (std::size_t m = 2; m < poly.size(); ++m) push(poly[0], poly[m - 1], poly[m]);
  }
  return out;
}

/// Rasterises the triangles, then the spheres, band by band (one task a band, each drawing in
/// the same order, so the picture does not depend on the number of threads). Counts the
/// particles whose sphere is in the picture.
void rasterise(const ViewTriangles& tris, const Content& c, const Camera& cam, const PreviewSettings& settings,
               Buffers& buf, PreviewResult& result) {
  std::vector<ViewSphere> spheres(c.centres.size());
  tbb::parallel_for(std::size_t{0}, spheres.size(), [&](std::size_t k) {
    spheres[k] = view_sphere(cam, c.centres[k], settings.particle_radius, buf);
  });
  const std::size_t bands = (settings.height + kBandRows - 1) / kBandRows;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, bands, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t band = r.begin(); band != r.end(); ++band) {
      if (cancellation::requested()) return;
      const std::size_t row0 = band * kBandRows, row1 = std::min(settings.height, row0 + kBandRows);
      const float top = static_cast<float>(row0), bottom = static_cast<float>(row1);
      for (std::size_t k = 0; k < tris.rows.size(); ++k)
        if (tris.rows[k][1] >= top && tris.rows[k][0] <= bottom)
          draw_triangle(cam, tris.corners[3 * k], tris.corners[3 * k + 1], tris.corners[3 * k + 2], row0, row1,
                        buf);
      for (const ViewSphere& s : spheres)
        if (s.i0 <= s.i1 && s.j1 >= top && s.j0 < bottom) draw_sphere(cam, s, settings.particle_radius, row0, row1, buf);
    }
  });
  result.particles_rendered = static_cast<std::size_t>(
      std::count_if(spheres.begin(), spheres.end(), [](const ViewSphere& s) { return s.i0 <= s.i1 && s.j0 <= s.j1; }));
  result.triangles_rendered = tris.rows.size();
}

/// Lambert diffuse + ambient + a Blinn-Phong highlight, one directional light fixed to the
/// camera (above, to the left and behind it), in linear light; two-sided.
void shade(const Buffers& buf, const Camera& cam, const PreviewSettings& settings, std::vector<std::uint8_t>& rgb,
           PreviewResult& result) {
  const Vec3 light = unit(Vec3{-0.35, 0.8, -0.5});  // camera space: right, up, depth
  const Vec3 colour{to_linear(settings.colour[0]), to_linear(settings.colour[1]), to_linear(settings.colour[2])};
  for (std::size_t j = 0; j < buf.height; ++j)
    for (std::size_t i = 0; i < buf.width; ++i) {
      const std::size_t k = j * buf.width + i;
      if (buf.depth[k] == kNoDepth) continue;
      ++result.covered_pixels;
      const double x = (i + 0.5 - cam.cx) / cam.focal, y = (cam.cy - (j + 0.5)) / cam.focal;
      const Vec3 to_eye = scale(unit(Vec3{x, y, 1.0}), -1.0);
      Vec3 n{buf.normal[k][0], buf.normal[k][1], buf.normal[k][2]};
      const double length = norm(n);
      n = length > 0.0 ? scale(n, 1.0 / length) : to_eye;
      if (dot(n, to_eye) < 0.0) n = scale(n, -1.0);  // the side the eye sees
      const double diffuse = std::max(0.0, dot(n, light));
      const double highlight = kSpecular * std::pow(std::max(0.0, dot(n, unit(add(light, to_eye)))), kShininess);
      std::uint8_t* out = &rgb[3 * k];
      for (int m = 0; m < 3; ++m) out[m] = encode(colour[m] * (kAmbient + (1.0 - kAmbient) * diffuse) + highlight);
    }
}

}  // namespace

PreviewResult render_preview(const Mesh* mesh, const Particles* particles, const PreviewSettings& settings,
                             const std::function<void()>& check_cancelled) {
  check_settings(settings);
  const bool has_mesh = mesh != nullptr && !mesh->empty();
  PreviewResult result;
  result.estimated_bytes = guard_memory(has_mesh ? mesh : nullptr, particles, settings);

  // The local frame: offsets from the mesh's origin (else the particles'), in double, so that
  // content far from the world's origin keeps its precision.
  const bool has_particles = particles != nullptr && particles->size() > 0;
  const Vec3 origin = has_mesh ? mesh->origin() : has_particles ? particles->origin() : Vec3{0.0, 0.0, 0.0};
  Content content;
  if (has_mesh) add_mesh(*mesh, origin, content);
  if (has_particles) add_particles(*particles, origin, settings.particle_radius, content);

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
    const Camera camera(eye_local, target_local, bounds, settings);
    const auto t0 = std::chrono::steady_clock::now();
    Buffers buffers(settings.width, settings.height);
    const ViewTriangles tris = has_mesh ? view_triangles(*mesh, content, camera) : ViewTriangles{};
    rasterise(tris, content, camera, settings, buffers, result);
    poll(check_cancelled);
    result.raster_seconds = seconds_since(t0);
    const auto t1 = std::chrono::steady_clock::now();
    shade(buffers, camera, settings, rgb, result);
    result.shade_seconds = seconds_since(t1);
  }
  result.image = std::make_shared<Image>(settings.width, settings.height, std::move(rgb));
  return result;
}

}  // namespace spillway::preview
