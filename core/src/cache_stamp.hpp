// Verification stamps of cache entries: a small file beside an entry's data.h5 that says "this file,
// as identified by its device, inode, size and change times, was read whole and had this checksum",
// so that a later load of the same, untouched file skips reading it all again (as git's index and
// make trust a file's stat data). Any change to the file through the file system changes one of
// those; what changes none (media bit rot, a write to the raw device) is caught only by a full
// verification (`spillway cache verify`). docs/formats.md, "Verification stamps".
#pragma once

#include <filesystem>
#include <string>

namespace spillway::detail {

/// XXH3-64 of `data` (16 hex digits), taken from its stamp where the stamp vouches for the file as it
/// is now and for the checksum `expected` (the manifest's), else by reading the whole file. When the
/// file was read and matched `expected`, and `write_stamp`, the stamp is (re)written, atomically (a
/// new file renamed over the old); failing to write it is ignored (the next load reads the file).
/// A stamp that is torn, edited, of another file or of another checksum is ignored: it costs a read.
/// Throws as file_checksum64 does when the file cannot be read.
std::string entry_checksum(const std::filesystem::path& data, const std::string& expected, bool write_stamp);

/// As entry_checksum, but always reads the whole file (a stamp is never trusted, only written). An
/// empty `expected` takes any checksum as the right one (an entry being stored: it is the checksum).
std::string entry_checksum_fully(const std::filesystem::path& data, const std::string& expected, bool write_stamp);

/// The stamp file of `data` (beside it; removed with the entry).
std::filesystem::path stamp_path(const std::filesystem::path& data);

}  // namespace spillway::detail
