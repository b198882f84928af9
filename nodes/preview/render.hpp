// Preview renders: a mesh and/or particles, seen by a pinhole camera, shaded simply,
// into an Image. It rasterises (render.cpp): the mesh's triangles into a depth buffer with
// perspective-correct vertex normals (the mesh's own, else area-weighted face normals), and
// each particle as an exact sphere (the ray through each pixel of its silhouette meets it) in
// the same buffer; then one shading pass. What is drawn is the geometry itself, not a
// resampling of it: a triangle or a sphere of any size shows as it is.
//
// Precision. Everything is local to an origin (the mesh's, else the particles'), in double,
// and the camera is placed in that same frame (eye - origin), so content at 1e5 m renders as
// it does at 0.
//
// Shading. One directional light fixed to the camera (above, to the left and behind it:
// every visible surface faces it at least a little), Lambert diffuse plus an ambient term
// and a small white highlight (Blinn-Phong), computed in linear light, two-sided (the side the
// eye sees); `colour` is a display (sRGB-like) value, decoded with gamma 2.2 before shading
// and the result encoded with gamma 2.2, clamped to [0, 1] and rounded to 8 bits. The
// background is a vertical gradient in display values, `background` at the top row to
// 0.8 x `background` at the bottom row.
//
// Determinism. The picture is drawn in bands of rows, one task a band, each drawing every
// triangle and then every sphere in the input's order; a pixel keeps the strictly nearest
// depth (a tie keeps the first drawn), so the image does not depend on the number of threads.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "spillway/mesh.hpp"
#include "image.hpp"
#include "spillway/particles.hpp"

namespace spillway::preview {

struct PreviewSettings {
  std::size_t width = 640, height = 360;  ///< pixels
  /// Camera. Unset eye or target are chosen to frame the content (its bounding box seen from
  /// `view_direction`, filling the frame); set ones are used as given.
  std::optional<std::array<double, 3>> eye, target;       ///< absolute, metres
  std::array<double, 3> view_direction{0.55, -1.0, 0.7};  ///< from the target towards the eye (auto eye)
  std::array<double, 3> up{0.0, 0.0, 1.0};
  double fov_degrees = 40.0;                           ///< horizontal field of view
  double particle_radius = 0.01;                       ///< metres
  std::array<double, 3> colour{0.13, 0.42, 0.75};      ///< of the water, display RGB in [0, 1]
  std::array<double, 3> background{0.93, 0.94, 0.96};  ///< top of the gradient, display RGB in [0, 1]
  double memory_limit_mb = 2048;                       ///< refuse a picture whose buffers would need more
};

struct PreviewResult {
  std::shared_ptr<const Image> image;
  std::size_t covered_pixels = 0;  ///< pixels that show the water
  std::size_t particles_rendered = 0;  ///< particles whose sphere is in the picture
  std::size_t triangles_rendered = 0;  ///< triangles in front of the eye (after clipping at the near plane)
  double estimated_bytes = 0.0;  ///< the memory guard's estimate
  double raster_seconds = 0.0, shade_seconds = 0.0;
  std::array<double, 3> eye{}, target{};  ///< the camera used (absolute)
};

/// A picture whose buffers and local copies would exceed PreviewSettings::memory_limit_mb,
/// refused before they are allocated. what() gives the estimate, `hint` what to change.
class PreviewTooLarge : public std::runtime_error {
 public:
  PreviewTooLarge(const std::string& message, std::string what_to_change, double bytes)
      : std::runtime_error(message), hint(std::move(what_to_change)), estimated_bytes(bytes) {}
  std::string hint;
  double estimated_bytes;
};

/// Renders `mesh` and/or `particles` (either may be null; particles of weight 0 are left
/// out). No content (both null or empty) gives the background alone. Throws
/// PreviewTooLarge (above), std::invalid_argument on bad settings (a camera whose view
/// direction is parallel to `up`, eye at the target).
/// `check_cancelled`, if given, is called between stages (it may throw to stop).
PreviewResult render_preview(const Mesh* mesh, const Particles* particles, const PreviewSettings& settings,
                             const std::function<void()>& check_cancelled = {});

}  // namespace spillway::preview
