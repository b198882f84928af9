// A film from a sequence of images: MP4 through FFmpeg's libraries (libavformat muxes, libavcodec
// encodes, libswscale turns RGB into the encoder's YUV 4:2:0). H.264 (libx264) where this libavcodec
// has it (Debian's does), else MPEG-4 part 2, which every libavcodec has. Only movie.cpp includes the
// FFmpeg headers, and it is a module of its own (libspillway_movie.so, built only when CMake found
// FFmpeg, nodes/CMakeLists.txt) that movie_loader.cpp opens on first use: the program does not load
// FFmpeg's libraries at every start.
#pragma once

#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

#include "image.hpp"
#include "movie_settings.hpp"

namespace spillway::preview {

/// Whether this libavcodec can encode H.264 (has libx264). Loads the encoder module (throws if it cannot).
bool have_h264();

/// Writes frames into an MP4 file as they come (the encoder holds a few, not the film). Odd image
/// sizes are scaled to the next even size, which YUV 4:2:0 needs. Errors throw std::runtime_error.
class MovieEncoder {
 public:
  /// Opens `file` (MP4 whatever its name) for images of width x height.
  MovieEncoder(const std::filesystem::path& file, std::size_t width, std::size_t height, const MovieSettings& s);
  ~MovieEncoder();
  MovieEncoder(const MovieEncoder&) = delete;
  MovieEncoder& operator=(const MovieEncoder&) = delete;

  /// The next frame; its size must be the one given when opening.
  void add(const Image& image);
  /// Flushes the encoder and writes the file's index; the file is complete once this returns.
  void finish();
  /// The encoder used, e.g. "libx264".
  std::string codec_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spillway::preview
