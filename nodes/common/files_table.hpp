// The `files` output of the nodes that write files outside the cache (the Writer, FileSeries, Movie):
// a table of path, bytes and checksum (XXH3-64), and the check that the files a cache hit recorded
// are still there as written.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/value.hpp"

namespace spillway::nodes {

inline std::shared_ptr<Table> files_table(std::vector<std::string> paths, std::vector<double> bytes,
                                          std::vector<std::string> checksums) {
  auto files = std::make_shared<Table>();
  files->add("path", std::move(paths));
  files->add("bytes", std::move(bytes));
  files->add("checksum", std::move(checksums));
  return files;
}

/// The table of one file, as it is on disk now (just written).
inline std::shared_ptr<Table> file_table(const std::filesystem::path& file) {
  return files_table({file.string()}, {static_cast<double>(std::filesystem::file_size(file))},
                     {file_checksum64(file)});
}

/// The `files` table among a cached entry's outputs, or null.
inline const Table* recorded_files(const std::map<std::string, ValuePtr>& outputs) {
  const auto it = outputs.find("files");
  return it == outputs.end() ? nullptr : dynamic_cast<const Table*>(it->second.get());
}

/// Whether every file of `files` is where `where_now` says (the recorded path itself by default)
/// with its recorded size and checksum. The size check is cheap and catches most edits; the
/// checksum catches the rest. A malformed record or an unreadable file: false, write it again.
inline bool recorded_files_intact(const Table& files,
                                  const std::function<std::filesystem::path(const std::string&)>& where_now = {}) {
  namespace fs = std::filesystem;
  try {
    const auto& paths = std::get<std::vector<std::string>>(files.column("path"));
    const auto& sizes = std::get<std::vector<double>>(files.column("bytes"));
    const auto& checksums = std::get<std::vector<std::string>>(files.column("checksum"));
    for (std::size_t i = 0; i < paths.size(); ++i) {
      std::error_code ec;
      const fs::path file = where_now ? where_now(paths[i]) : fs::path(paths[i]);
      if (!fs::is_regular_file(file, ec)) return false;
      const std::uintmax_t size = fs::file_size(file, ec);
      if (ec || static_cast<double>(size) != sizes.at(i)) return false;
      if (file_checksum64(file) != checksums.at(i)) return false;
    }
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

/// recorded_files_intact for a node that writes one file (FileSeries, Movie): a `files` table of one
/// row whose file is as written.
inline bool recorded_file_intact(const std::map<std::string, ValuePtr>& outputs) {
  const Table* files = recorded_files(outputs);
  return files != nullptr && files->rows() == 1 && recorded_files_intact(*files);
}

}  // namespace spillway::nodes
