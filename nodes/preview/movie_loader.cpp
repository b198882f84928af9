// MovieEncoder (movie.hpp) through the encoder module libspillway_movie.so (movie_ffmpeg.hpp), opened
// on first use from the folder this library lies in, so that FFmpeg's libraries are loaded only by a
// run that writes a film.
#include "movie.hpp"

#include <dlfcn.h>

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>

namespace spillway::preview {

namespace {

/// The module's entry points (their C declarations: movie_ffmpeg.hpp).
struct Module {
  int (*abi)() = nullptr;
  int (*have_h264)() = nullptr;
  void* (*open)(const char*, std::size_t, std::size_t, double, const char*, int) = nullptr;
  int (*add)(void*, const unsigned char*, std::size_t, std::size_t) = nullptr;
  int (*finish)(void*) = nullptr;
  int (*codec)(void*, char*, std::size_t) = nullptr;
  void (*close)(void*) = nullptr;
  const char* (*error)() = nullptr;
};

constexpr int kAbi = 1;  // SPILLWAY_MOVIE_ABI of the module built with this library
constexpr const char* kModuleName = "libspillway_movie.so";

/// The folder of the library this function is in (the preview family's).
std::filesystem::path own_folder() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_folder), &info) == 0 || info.dli_fname == nullptr) return {};
  return std::filesystem::path(info.dli_fname).parent_path();
}

template <class F>
void bind(void* handle, const char* name, F& slot, const std::filesystem::path& file) {
  slot = reinterpret_cast<F>(dlsym(handle, name));
  if (!slot) throw std::runtime_error("the film encoder module " + file.string() + " lacks " + name +
                                      ": it is from another build of spillway; rebuild or reinstall it");
}

Module open_module() {
  const std::filesystem::path file = own_folder() / kModuleName;
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);  // never closed: the process keeps it
  if (!handle) {
    const char* why = dlerror();
    throw std::runtime_error("cannot load the film encoder module " + file.string() + " (" +
                             (why ? why : "unknown reason") +
                             "): it is built beside the preview family when FFmpeg's libraries are found; "
                             "rebuild, or reinstall FFmpeg's libraries (Debian: libavcodec59, libavformat59, "
                             "libswscale6)");
  }
  Module m;
  bind(handle, "spillway_movie_abi", m.abi, file);
  if (m.abi() != kAbi)
    throw std::runtime_error("the film encoder module " + file.string() + " has interface " +
                             std::to_string(m.abi()) + ", this program needs " + std::to_string(kAbi) +
                             ": rebuild or reinstall spillway");
  bind(handle, "spillway_movie_have_h264", m.have_h264, file);
  bind(handle, "spillway_movie_open", m.open, file);
  bind(handle, "spillway_movie_add", m.add, file);
  bind(handle, "spillway_movie_finish", m.finish, file);
  bind(handle, "spillway_movie_codec", m.codec, file);
  bind(handle, "spillway_movie_close", m.close, file);
  bind(handle, "spillway_movie_error", m.error, file);
  return m;
}

/// The module, opened once per process; a failure to open is thrown at every use.
const Module& module() {
  static std::once_flag once;
  static Module loaded;
  static std::string failure;
  std::call_once(once, [] {
    try {
      loaded = open_module();
    } catch (const std::exception& e) {
      failure = e.what();
    }
  });
  if (!failure.empty()) throw std::runtime_error(failure);
  return loaded;
}

void check(int code) {
  if (code != 0) throw std::runtime_error(module().error());
}

}  // namespace

bool have_h264() { return module().have_h264() != 0; }

struct MovieEncoder::Impl {
  void* movie = nullptr;
  ~Impl() {
    if (movie) module().close(movie);
  }
};

MovieEncoder::MovieEncoder(const std::filesystem::path& file, std::size_t width, std::size_t height,
                           const MovieSettings& s)
    : impl_(std::make_unique<Impl>()) {
  const Module& m = module();
  impl_->movie = m.open(file.c_str(), width, height, s.fps, s.codec.c_str(), s.crf);
  if (!impl_->movie) throw std::runtime_error(m.error());
}

MovieEncoder::~MovieEncoder() = default;

void MovieEncoder::add(const Image& image) {
  check(module().add(impl_->movie, image.rgb().data(), image.width(), image.height()));
}

void MovieEncoder::finish() { check(module().finish(impl_->movie)); }

std::string MovieEncoder::codec_name() const {
  char name[64] = {};
  check(module().codec(impl_->movie, name, sizeof name));
  return name;
}

}  // namespace spillway::preview
