// libFuzzer target for the cache's verification stamps (core/src/cache_stamp.hpp): any bytes as the
// data.h5.verified beside a data file whose manifest checksum is wrong.
//
// Allowed outcome: the file's true checksum (the stamp ignored, the file read), which then does not
// match the manifest. A finding: the wrong checksum returned (a stamp the fuzzer made up was trusted:
// it would have to match the file's device, inode, size and times and its own XXH3 check), an
// exception (the data file is readable), a hang (a stamp is read with one bounded read), or a
// sanitizer report.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "cache_stamp.hpp"
#include "fuzz_file.hpp"
#include "spillway/hash.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path file = [] {
    const std::filesystem::path f = spillway::fuzz::input_file("data.h5");
    const std::uint8_t bytes[] = "the data of a cache entry";
    spillway::fuzz::write_bytes(f, bytes, sizeof bytes);
    return f;
  }();
  static const std::string truth = spillway::file_checksum64(file);
  const std::string wrong = truth == "0123456789abcdef" ? "fedcba9876543210" : "0123456789abcdef";
  spillway::fuzz::write_bytes(spillway::detail::stamp_path(file), data, size);
  // Read-only: the stamp under test is never replaced by one of the program's.
  if (spillway::detail::entry_checksum(file, wrong, false) != truth)
    spillway::fuzz::fail("fuzz_cache_stamp", "a stamp the file does not match was trusted");
  return 0;
}
