// PNG files of images (libpng's simplified API): 8-bit RGB, no alpha, no gamma chunk
// beyond what libpng writes by default (the pixels are display values, sRGB).
#pragma once

#include <filesystem>

#include "image.hpp"

namespace spillway::preview {

/// Writes `image` to `file` as an 8-bit RGB PNG. Not atomic (the Writer writes a
/// temporary and renames). Throws std::invalid_argument for an empty (0 x 0) image,
/// which PNG cannot hold, and std::runtime_error with libpng's message on failure.
void write_png(const Image& image, const std::filesystem::path& file);

/// Reads any PNG libpng reads, converted to 8-bit RGB (alpha is composited onto black,
/// 16-bit channels are reduced). Throws std::runtime_error naming the file on failure.
Image read_png(const std::filesystem::path& file);

}  // namespace spillway::preview
