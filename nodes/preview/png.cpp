// PNG through libpng's simplified API (png_image_*): no setjmp, errors come back as
// a return value and a message in the png_image.
#include "png.hpp"

#include <png.h>

#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace spillway::preview {

void write_png(const Image& image, const std::filesystem::path& file) {
  if (image.empty()) throw std::invalid_argument("the image is empty (0 x 0), and a PNG needs at least one pixel");
  if (image.width() > std::numeric_limits<png_uint_32>::max() / 3 ||
      image.height() > std::numeric_limits<png_uint_32>::max())
    throw std::invalid_argument("the image is too large for PNG");
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(image.width());
  png.height = static_cast<png_uint_32>(image.height());
  png.format = PNG_FORMAT_RGB;
  const auto stride = static_cast<png_int_32>(3 * image.width());
  const int ok = png_image_write_to_file(&png, file.c_str(), /*convert_to_8bit=*/0, image.rgb().data(), stride,
                                         /*colormap=*/nullptr);
  const std::string message = png.message;
  png_image_free(&png);
  if (ok == 0) throw std::runtime_error("libpng cannot write '" + file.string() + "': " + message);
}

Image read_png(const std::filesystem::path& file) {
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  if (png_image_begin_read_from_file(&png, file.c_str()) == 0) {
    const std::string message = png.message;
    png_image_free(&png);
    throw std::runtime_error("libpng cannot read '" + file.string() + "': " + message);
  }
  png.format = PNG_FORMAT_RGB;
  std::vector<std::uint8_t> rgb(PNG_IMAGE_SIZE(png));
  if (png_image_finish_read(&png, /*background=*/nullptr, rgb.data(), /*row_stride=*/0, /*colormap=*/nullptr) == 0) {
    const std::string message = png.message;
    png_image_free(&png);
    throw std::runtime_error("libpng cannot read '" + file.string() + "': " + message);
  }
  return Image(png.width, png.height, std::move(rgb));
}

}  // namespace spillway::preview
