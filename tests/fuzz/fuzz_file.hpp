// What the file-reader fuzz targets share: the input written to a file the reader opens by
// path, as its node does, and a failure that libFuzzer records with the input that caused it.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace spillway::fuzz {

/// A broken promise of the reader (not an error it reports): abort, so libFuzzer keeps the input.
[[noreturn]] inline void fail(const char* target, const std::string& what) {
  std::fprintf(stderr, "%s: %s\n", target, what.c_str());
  std::abort();
}

/// One file per process, rewritten for every input (a fuzzer runs inputs one at a time);
/// removed when the process exits normally. `name` carries the extension the reader expects.
inline std::filesystem::path input_file(const std::string& name) {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("spillway-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(std::filesystem::temp_directory_path() / ("spillway-fuzz-" + std::to_string(getpid())), ec);
    });
    return d;
  }();
  return dir / name;
}

inline void write_bytes(const std::filesystem::path& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) fail("fuzz", "cannot write the input to " + path.string());
}

}  // namespace spillway::fuzz
