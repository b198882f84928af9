// The film encoder proper (movie.cpp, the module libspillway_movie.so, linked to FFmpeg's libraries)
// and the C interface through which the preview family's movie_loader.cpp reaches it. Only these two
// files include this header; everything else uses movie.hpp.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "movie_settings.hpp"

/// Raised when the interface below changes in a way the loader must check.
#define SPILLWAY_MOVIE_ABI 1
#define SPILLWAY_MOVIE_API __attribute__((visibility("default")))

namespace spillway::preview {

/// MovieEncoder's implementation: frames as RGB bytes (width * height * 3, top row first).
class FfmpegMovie {
 public:
  FfmpegMovie(const std::filesystem::path& file, std::size_t width, std::size_t height, const MovieSettings& s);
  ~FfmpegMovie();
  FfmpegMovie(const FfmpegMovie&) = delete;
  FfmpegMovie& operator=(const FfmpegMovie&) = delete;

  void add(const std::uint8_t* rgb, std::size_t width, std::size_t height);
  void finish();
  std::string codec_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spillway::preview

// Every call but close returns 0 (or a pointer) on success and -1 (or null) on failure, with the
// reason in spillway_movie_error() for the calling thread. Names: movie_loader.cpp's table.
extern "C" {
int spillway_movie_abi(void);
int spillway_movie_have_h264(void);
void* spillway_movie_open(const char* path, size_t width, size_t height, double fps, const char* codec, int crf);
int spillway_movie_add(void* movie, const unsigned char* rgb, size_t width, size_t height);
int spillway_movie_finish(void* movie);
int spillway_movie_codec(void* movie, char* name, size_t size);
void spillway_movie_close(void* movie);
const char* spillway_movie_error(void);
}
