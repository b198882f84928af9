// libFuzzer target for the GroupDB loader: any bytes as a .h5 file, opened with h5::File::open
// and loaded by GroupDB::load, as the GroupDB node loads its `file` (group_db_node.cpp).
//
// Allowed outcomes: a database, or std::runtime_error (h5::Error for what HDF5 refuses, a load
// error naming the file for a wrong layout). Anything else is a finding: another exception, a
// sanitizer report, a crash (in Spillway or in the HDF5 library it calls), or an allocation past
// -malloc_limit_mb (sizes declared in the file are promised to be checked against it first).
// The HDF5 library is not instrumented: coverage is Spillway's, and memory errors inside HDF5
// show only when they crash.
//
//   SPILLWAY_FUZZ_WRITE_SEED=FILE fuzz_group_db   writes a small valid database to FILE and exits
//   (how tests/fuzz/corpus/group_db/ was made).
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <hdf5.h>

#include "fuzz_file.hpp"
#include "spillway/database/group_db.hpp"
#include "spillway/h5.hpp"

namespace db = spillway::database;

namespace {

/// A group of two particles over three frames, and a layer: every part of the layout, in a
/// file of a few KB (each HDF5 group and dataset costs hundreds of bytes of metadata).
void write_seed(const char* path) {
  std::vector<db::Group> groups;
  for (int k = 0; k < 1; ++k) {
    db::Group g;
    g.capture_frame = 1 + k;
    g.first_frame = k;
    g.ids = {static_cast<std::uint64_t>(10 * k), static_cast<std::uint64_t>(10 * k + 1)};
    g.trajectory.assign(3 * 2 * 3, 0.25f * static_cast<float>(k));
    g.alive = {1, 1, 1, 1, 0, 1};
    g.velocity_at_capture.assign(2 * 3, -1.0f);
    g.entry = {-0.5f, 0.5f};
    g.core = {1, 0};
    g.velocity.assign(3 * 2 * 3, 0.5f);
    g.duration = 1.0;
    groups.push_back(g);
  }
  db::Group layer = groups[0];
  layer.entry.clear();
  layer.core.clear();
  const db::OverlapInfo overlap{1.0, 2.0, 0, 4};
  const db::GroupDB value({0, 0, 0}, {-1, -1, -1}, {1, 1, 1}, 24.0, "seed", std::move(groups), overlap, layer);
  spillway::h5::File f = spillway::h5::File::create(path);
  value.save(f);
  f.close();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* seed = std::getenv("SPILLWAY_FUZZ_WRITE_SEED")) {
    write_seed(seed);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = spillway::fuzz::input_file("input.h5");
  spillway::fuzz::write_bytes(path, data, size);
  try {
    const spillway::h5::File f = spillway::h5::File::open(path);
    const auto loaded = db::GroupDB::load(f);
    const auto& d = static_cast<const db::GroupDB&>(*loaded);
    // What the database's users index by, without checking again.
    for (const db::Group& g : d.groups()) {
      const std::size_t n = g.size(), rows = g.frames();
      if (g.alive.size() != rows * n || g.trajectory.size() != 3 * rows * n || g.born.size() != n)
        spillway::fuzz::fail("fuzz_group_db", "a loaded group with inconsistent array sizes");
    }
    (void)d.bytes();
    (void)d.summary();
    (void)d.find_non_finite();
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).empty()) spillway::fuzz::fail("fuzz_group_db", "an error without a message");
  }
  // Whatever happened, every file, group, dataset and attribute the loader opened is closed again.
  const ssize_t open_ids = H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL);
  if (open_ids != 0) spillway::fuzz::fail("fuzz_group_db", std::to_string(open_ids) + " HDF5 object(s) left open");
  return 0;
}
