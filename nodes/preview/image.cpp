// The image value type (layout in image.hpp).
#include "image.hpp"

#include <stdexcept>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway::preview {

Image::Image(std::size_t width, std::size_t height, std::vector<std::uint8_t> rgb)
    : width_(width), height_(height), rgb_(std::move(rgb)) {
  if ((width == 0) != (height == 0))
    throw std::invalid_argument("image: " + std::to_string(width) + " x " + std::to_string(height) +
                                " (only one side is 0; an empty image is 0 x 0)");
  if (rgb_.size() / 3 / (width == 0 ? 1 : width) != height || rgb_.size() != 3 * width * height)
    throw std::invalid_argument("image: " + std::to_string(rgb_.size()) + " bytes for " + std::to_string(width) +
                                " x " + std::to_string(height) + " RGB pixels (expected " +
                                std::to_string(3 * width * height) + ")");
}

void Image::save_fields(h5::Group& group) const {
  group.set_attr("width", static_cast<std::int64_t>(width_));
  group.set_attr("height", static_cast<std::int64_t>(height_));
  group.write("pixels", std::span<const std::uint8_t>(rgb_), {height_, width_, 3});
}

void Image::hash_fields(Hasher& hasher) const {
  hasher.u64(width_).u64(height_).bytes(rgb_.data(), rgb_.size());
}

std::string Image::summary() const {
  return "image " + std::to_string(width_) + " x " + std::to_string(height_) + " RGB8";
}

ValuePtr Image::load(const h5::Group& group) {
  const auto bad = [&](const std::string& why) -> std::runtime_error {
    return std::runtime_error("image " + group.where() + ": " + why);
  };
  if (!group.has_attr("type") || group.attr_string("type") != type())
    throw bad("is not an image (attribute 'type' is not 'image')");
  const std::int64_t width = group.attr_int("width"), height = group.attr_int("height");
  if (width < 0 || height < 0) throw bad("negative width or height");
  const auto shape = group.shape("pixels");
  if (shape.size() != 3 || shape[0] != static_cast<std::size_t>(height) ||
      shape[1] != static_cast<std::size_t>(width) || shape[2] != 3)
    throw bad("'pixels' is not [height, width, 3] for the width and height attributes");
  auto rgb = group.read<std::uint8_t>("pixels");
  try {
    return std::make_shared<Image>(static_cast<std::size_t>(width), static_cast<std::size_t>(height), std::move(rgb));
  } catch (const std::invalid_argument& e) {
    throw bad(e.what());
  }
}

SPILLWAY_REGISTER_VALUE_TYPE(Image, "An RGB image, 8 bits per channel, top row first (Preview; the Writer's .png).");

}  // namespace spillway::preview
