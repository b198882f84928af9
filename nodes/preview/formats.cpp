// The preview family's file format: images as 8-bit RGB PNG.
#include "image.hpp"
#include "png.hpp"
#include "spillway/format.hpp"

namespace spillway::preview {

SPILLWAY_REGISTER_FORMAT(FileFormat{
    .name = "png", .extensions = {".png"}, .types = {Image::type()}, .holds = "images",
    .doc = "8-bit RGB PNG, display values (sRGB)",
    .write = [](const Value& v, const std::filesystem::path& f) { write_png(dynamic_cast<const Image&>(v), f); },
    .refuse = [](const Value& v, const std::filesystem::path& target) -> std::optional<FormatRefusal> {
      if (!dynamic_cast<const Image&>(v).empty()) return std::nullopt;
      return FormatRefusal{"the image to write to '" + target.string() + "' is empty (0 x 0): a PNG needs a pixel",
                           "give the node that made it a width and height of at least 1, or write it to .h5"};
    },
    .read = [](const std::filesystem::path& f) -> ValuePtr { return std::make_shared<Image>(read_png(f)); }});

}  // namespace spillway::preview
