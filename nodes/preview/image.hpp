// An image: what the Preview node renders and the Writer's .png holds. RGB, 8 bits per
// channel, row-major with the top row first (the order of PNG and of most viewers), no
// alpha. An empty image (0 x 0) is allowed (it cannot go to a PNG: the Writer says so).
//
// HDF5 layout (Image::save), in the value's group (docs/formats.md):
//   attribute "type"     "image"
//   attribute "width"    i64, pixels
//   attribute "height"   i64, pixels
//   dataset   "pixels"   u8 [height, width, 3], R G B of each pixel, top row first
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway::preview {

class Image final : public TypedValue<Image> {
 public:
  static constexpr const char* kTypeName = "image";
  /// An empty image (0 x 0).
  Image() = default;
  /// Takes `rgb` (width * height * 3 bytes, top row first) by move. Throws
  /// std::invalid_argument when its size does not match, or only one of width and height is 0.
  Image(std::size_t width, std::size_t height, std::vector<std::uint8_t> rgb);

  std::size_t bytes() const override { return sizeof(*this) + rgb_.size(); }
  std::optional<std::string> find_non_finite() const override { return std::nullopt; }  // bytes only
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  std::size_t width() const { return width_; }
  std::size_t height() const { return height_; }
  bool empty() const { return rgb_.empty(); }
  /// width * height * 3 bytes: R G B of pixel (x, y) at 3 * (y * width + x), y = 0 the top row.
  std::span<const std::uint8_t> rgb() const { return rgb_; }
  std::array<std::uint8_t, 3> pixel(std::size_t x, std::size_t y) const {
    const std::size_t i = 3 * (y * width_ + x);
    return {rgb_[i], rgb_[i + 1], rgb_[i + 2]};
  }

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::size_t width_ = 0, height_ = 0;
  std::vector<std::uint8_t> rgb_;
};

}  // namespace spillway::preview
