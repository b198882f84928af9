// A GroupDB written to a real HDF5 file and loaded back lazily, as the GroupDB node's `file` and a cache
// entry load it: shared by the tests of the lazy database and of its direct reads.
#pragma once

#include <filesystem>
#include <memory>

#include "spillway/database/group_db.hpp"
#include "spillway/h5.hpp"
#include "spillway/value.hpp"

namespace spillway::testing {

/// Writes `db` to `file` (a new HDF5 file) and returns it.
inline std::shared_ptr<const database::GroupDB> save_db(std::shared_ptr<const database::GroupDB> db,
                                                        const std::filesystem::path& file) {
  auto f = h5::File::create(file);
  db->save(f);
  f.close();
  return db;
}

/// The database in `file`, loaded through the value registry (lazily: the file stays open).
inline std::shared_ptr<const database::GroupDB> load_db(const std::filesystem::path& file) {
  const auto f = h5::File::open(file);
  return std::dynamic_pointer_cast<const database::GroupDB>(load_value("group_db", f));
}

}  // namespace spillway::testing
