// FrameAssembly reads a lazily loaded database's rows with pread() straight at the datasets' offsets
// where they are contiguous, unfiltered float32 (no HDF5 lock, so frames read at once), and through HDF5
// otherwise. These tests hold the direct reads to HDF5's own: the same bytes, the same frames as the
// database built in memory, chunked and compressed datasets read through the library instead, and a
// file truncated after loading refused by name, never read as garbage. Hostile files written with the C API.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "spillway/database/assembly.hpp"
#include "spillway/database/group_db.hpp"
#include "spillway/database/sequence.hpp"
#include "spillway/h5.hpp"
#include "spillway/value.hpp"
#include "group_db_files.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::database::Group;
using spillway::database::GroupDB;
using spillway::testing::load_db;
using spillway::database::RowStore;
using spillway::database::Sequence;
using spillway::testing::TempDir;

/// A group of `n` particles over `frames` rows, with entry times (in index order, as GroupDB keeps them),
/// velocities, and particles born late and removed early: each row holds only some of them.
Group make_group(std::size_t n, std::size_t frames, std::int64_t first_frame, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  Group g;
  g.first_frame = first_frame;
  g.capture_frame = first_frame + static_cast<std::int64_t>(frames / 2);
  g.trajectory.resize(frames * n * 3);
  g.velocity.resize(frames * n * 3);
  g.alive.assign(frames * n, 0);
  g.velocity_at_capture.assign(3 * n, 0.5f);
  for (std::size_t i = 0; i < n; ++i) {
    g.ids.push_back(1000 * seed + i);
    g.entry.push_back(-6.0f + 12.0f * static_cast<float>(i) / static_cast<float>(n));
    g.core.push_back(1);
    // In the scene for a stretch of rows that moves with its entry time, as water passing the box does.
    const std::size_t born = (i * frames) / (2 * n) + static_cast<std::size_t>(rng() % 3);
    const std::size_t dies = std::min(frames - 1, born + frames / 2 + static_cast<std::size_t>(rng() % 5));
    for (std::size_t r = 0; r < frames; ++r) {
      float* x = &g.trajectory[3 * (r * n + i)];
      x[0] = u(rng) + 0.04f * static_cast<float>(r);
      x[1] = u(rng);
      x[2] = u(rng);
      float* v = &g.velocity[3 * (r * n + i)];
      v[0] = 1.2f + u(rng);
      v[1] = u(rng);
      v[2] = u(rng);
      g.alive[r * n + i] = r >= born && r <= dies ? 1 : 0;
    }
  }
  g.duration = 3.0;
  return g;
}

/// The eager database, and the same written to `file`. `source_last`: the source's last frame (-1:
/// unknown, so every recording fades in and out). `faint`: every fifth particle entered at the edge of the
/// cross-fade (a seam weight of about 2e-6, which a fade takes below the 1e-6 that frames keep).
std::shared_ptr<const GroupDB> write_db(const fs::path& file, std::int64_t source_last = 200, bool faint = false) {
  std::vector<Group> groups;
  for (std::size_t k = 0; k < 8; ++k) groups.push_back(make_group(60, 40, static_cast<std::int64_t>(3 * k), k + 1));
  for (Group& g : groups) {
    if (!faint) continue;
    for (std::size_t i = 0; i < g.size(); i += 5) g.entry[i] = -2.348367f;
    std::sort(g.entry.begin(), g.entry.end());  // in index order, as GroupDB keeps them
  }
  const spillway::database::OverlapInfo overlap{2.0, 6.0, 0, source_last};
  auto db = std::make_shared<const GroupDB>(std::array<double, 3>{1.5, 0.2, 0.1}, std::array<double, 3>{1.4, 0.0, 0.0},
                                            std::array<double, 3>{1.6, 0.4, 0.2}, 30.0, "test", std::move(groups),
                                            overlap);
  return spillway::testing::save_db(std::move(db), file);
}

/// Rewrites dataset `path` of `file` (float32, any shape) in chunks of one row, deflated (or, given
/// another `type`, contiguous in that type): the same numbers, in bytes only HDF5 can decode.
void rewrite_chunked(const fs::path& file, const std::string& path, hid_t type = H5T_IEEE_F32LE) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t old = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  const hid_t space = H5Dget_space(old);
  std::array<hsize_t, 3> dims{};
  const int rank = H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  std::size_t count = 1;
  for (int d = 0; d < rank; ++d) count *= dims[static_cast<std::size_t>(d)];
  std::vector<float> data(count);
  ASSERT_GE(H5Dread(old, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), 0);
  H5Dclose(old);
  ASSERT_GE(H5Ldelete(f, path.c_str(), H5P_DEFAULT), 0);
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  std::array<hsize_t, 3> chunk = dims;
  chunk[0] = 1;
  if (type == H5T_IEEE_F32LE) {  // another type is written contiguous: only its byte order differs
    H5Pset_chunk(dcpl, rank, chunk.data());
    H5Pset_deflate(dcpl, 6);
  }
  const hid_t fresh = H5Dcreate2(f, path.c_str(), type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  ASSERT_GE(fresh, 0);
  ASSERT_GE(H5Dwrite(fresh, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), 0);
  H5Dclose(fresh);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Fclose(f);
}

void expect_same(const spillway::ParticleFields& a, const spillway::ParticleFields& b, std::int64_t frame) {
  ASSERT_GT(a.ids.size(), 0u) << "frame " << frame;
  EXPECT_EQ(a.ids, b.ids) << "frame " << frame;
  EXPECT_EQ(a.positions, b.positions) << "frame " << frame;
  EXPECT_EQ(a.velocities, b.velocities) << "frame " << frame;
  EXPECT_EQ(*a.weight, *b.weight) << "frame " << frame;
}

/// Frame `frame` of `db` as FrameAssembly computes it: with the seam lists and, given one, a RowStore.
spillway::ParticleFields frame_of(const GroupDB& db, const Sequence& seq, std::int64_t frame,
                                  const std::vector<spillway::database::SeamList>& seams, const RowStore* rows) {
  spillway::database::SequenceCursor cursor(seq);
  return spillway::database::assemble_frame(db, seq, frame, 3.0, cursor, nullptr, &seams, rows);
}

const Sequence& sequence() {
  // An interval of 2.7 frames: emissions between recorded rows at every fraction, whole rows included.
  static const Sequence seq(8, std::vector<double>(64, 1.0 / 8.0), "similar", 2.7, 1, 0);
  return seq;
}

/// Frames [0, count) from `lazy` (through `rows`) against the eager database: each frame either equals
/// the eager one or is refused with a message holding every string of `must_name`. Returns how many
/// were refused.
int frames_equal_or_refused(const GroupDB& eager, const GroupDB& lazy, const Sequence& seq, std::int64_t count,
                            const std::vector<spillway::database::SeamList>& eager_seams,
                            const std::vector<spillway::database::SeamList>& seams, const RowStore& rows,
                            const std::vector<std::string>& must_name) {
  int refused = 0;
  for (std::int64_t f = 0; f < count; ++f) {
    try {
      const auto got = frame_of(lazy, seq, f, seams, &rows);
      expect_same(frame_of(eager, seq, f, eager_seams, nullptr), got, f);
    } catch (const std::runtime_error& e) {
      ++refused;
      const std::string what = e.what();
      for (const std::string& part : must_name) EXPECT_NE(what.find(part), std::string::npos) << what;
    }
  }
  return refused;
}

TEST(DirectRead, AContiguousDatasetReadsTheBytesHdf5ReadsAndOthersAreLeftToTheLibrary) {
  TempDir dir;
  std::vector<float> data(7 * 5 * 3);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = 0.25f * static_cast<float>(i) - 3.0f;
  {
    auto f = spillway::h5::File::create(dir / "t.h5");
    auto g = f.create_group("a");
    g.write("plain", std::span<const float>(data), {7, 5, 3});
    g.write("chunked", std::span<const float>(data), {7, 5, 3});
    g.write("swapped", std::span<const float>(data), {7, 5, 3});
    std::vector<double> wide(data.begin(), data.end());
    g.write("wide", std::span<const double>(wide), {7, 5, 3});
    f.close();
  }
  rewrite_chunked(dir / "t.h5", "/a/chunked");
  rewrite_chunked(dir / "t.h5", "/a/swapped", H5T_IEEE_F32BE);  // contiguous, big-endian
  const auto f = spillway::h5::File::open(dir / "t.h5");
  const auto g = f.open_group("a");
  auto raw = g.raw_file();
  ASSERT_TRUE(raw.has_value()) << "the default driver reads plain POSIX files";
  const auto extent = g.raw_extent<float>("plain");
  ASSERT_TRUE(extent.has_value());
  EXPECT_EQ(extent->dims, (std::vector<std::size_t>{7, 5, 3}));
  std::vector<float> direct(5 * 3 * 2);  // rows 3 and 4, as FrameAssembly reads them
  raw->read(extent->offset + 4 * 5 * 3 * 3, direct.data(), 4 * direct.size());
  std::vector<float> library(5 * 3 * 2);
  g.read_rows<float>("plain", 3, 2, library);
  EXPECT_EQ(direct, library);
  EXPECT_EQ(std::memcmp(direct.data(), &data[5 * 3 * 3], 4 * direct.size()), 0);
  // What the bytes in the file are not: compressed, big-endian, or another type. HDF5 reads those.
  EXPECT_FALSE(g.raw_extent<float>("chunked").has_value());
  EXPECT_FALSE(g.raw_extent<float>("swapped").has_value());
  EXPECT_FALSE(g.raw_extent<float>("wide").has_value());
  EXPECT_EQ(g.read<float>("chunked"), data);
  EXPECT_EQ(g.read<float>("swapped"), data);
}

// A file cut short after it was opened: the read is refused naming the file, never a short buffer.
TEST(DirectRead, AReadPastTheEndOfATruncatedFileIsAClearError) {
  TempDir dir;
  std::vector<float> data(1000, 1.5f);
  {
    auto f = spillway::h5::File::create(dir / "t.h5");
    f.write("x", std::span<const float>(data));
    f.close();
  }
  const auto f = spillway::h5::File::open(dir / "t.h5");
  const auto raw = f.raw_file();
  const auto extent = f.raw_extent<float>("x");
  ASSERT_TRUE(raw && extent);
  fs::resize_file(dir / "t.h5", extent->offset + 100);
  std::vector<float> out(1000, 0.0f);
  try {
    raw->read(extent->offset, out.data(), 4 * out.size());
    ADD_FAILURE() << "a read past the end succeeded";
  } catch (const spillway::h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "t.h5").string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("past its end"), std::string::npos) << e.what();
  }
}

// The frames from the direct reads (a RowStore shared by the frames) are the frames of the database
// built in memory, and of the lazy database read through HDF5 alone, bit for bit; a database whose
// trajectories and velocities are chunked and compressed gives them too, read through HDF5.
TEST(DirectRead, FramesFromDirectReadsAndFromChunkedDatasetsAreTheEagerFrames) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5");
  fs::copy_file(dir / "db.h5", dir / "chunked.h5");
  for (int k = 0; k < 8; ++k) {
    const std::string group = "/group_00000" + std::to_string(k);
    rewrite_chunked(dir / "chunked.h5", group + "/trajectory");
    rewrite_chunked(dir / "chunked.h5", group + "/velocity");
  }
  const Sequence& seq = sequence();
  const auto eager_seams = spillway::database::seam_lists(*eager, seq);
  for (const char* name : {"db.h5", "chunked.h5"}) {
    const auto lazy = load_db(dir / name);
    const auto plain = load_db(dir / name);  // the rows through GroupDB::row() alone, no RowStore
    const auto seams = spillway::database::seam_lists(*lazy, seq);
    const auto plain_seams = spillway::database::seam_lists(*plain, seq);
    const RowStore rows(*lazy, seams);
    for (std::int64_t f = 0; f < 120; f += 1) {
      const auto want = frame_of(*eager, seq, f, eager_seams, nullptr);
      expect_same(want, frame_of(*lazy, seq, f, seams, &rows), f);
      expect_same(want, frame_of(*plain, seq, f, plain_seams, nullptr), f);
    }
    EXPECT_GT(rows.bytes(), 0u);
    if (std::string(name) == "db.h5") {
      EXPECT_GT(lazy->bytes_read_raw(), 0u) << "contiguous float32 rows are read straight from the file";
      EXPECT_LT(rows.bytes(), lazy->bytes() / 2) << "only the listed particles alive in each row are kept";
    } else {
      EXPECT_EQ(lazy->bytes_read_raw(), 0u) << "compressed rows are HDF5's to read";
    }
  }
}

// FrameAssembly's fast path (compact rows, the particles alive in both rows in one loop, one schedule
// cursor per thread reused by its frames) against the particle-by-particle path of the database in
// memory with a fresh cursor per frame: the same bits, with every recording fading at both ends (the
// source's end unknown) and faint particles that the fades leave out (the fast loop's rare case: a run
// with particles left out, moved up over), over frames in an order that jumps back and forth, on a
// sequential and on a blocked schedule.
TEST(DirectRead, TheFastPathIsTheParticleByParticlePathWithFadesAndReusedCursorsInAnyOrder) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5", -1, true);
  const auto lazy = load_db(dir / "db.h5");
  const Sequence blocked(8, std::vector<double>(64, 1.0 / 8.0), "similar", 2.7, 1, 0, 0, {}, 8);
  std::vector<std::int64_t> order;
  for (std::int64_t f = 0; f < 90; ++f) order.push_back(f);
  std::mt19937_64 rng(3);
  std::shuffle(order.begin(), order.end(), rng);
  for (const Sequence* seq : {&sequence(), &blocked}) {
    const auto eager_seams = spillway::database::seam_lists(*eager, *seq);
    const auto seams = spillway::database::seam_lists(*lazy, *seq);
    std::size_t faint = 0;
    for (const auto& list : seams)
      for (double w : list.weight) faint += w < 4e-6 ? 1 : 0;
    ASSERT_GT(faint, 0u) << "the database holds faint particles";
    const RowStore rows(*lazy, seams);
    spillway::database::SequenceCursor reused(*seq);
    std::size_t faded = 0;
    for (std::int64_t f : order) {
      const auto want = frame_of(*eager, *seq, f, eager_seams, nullptr);
      const auto got = spillway::database::assemble_frame(*lazy, *seq, f, 3.0, reused, nullptr, &seams, &rows);
      expect_same(want, got, f);
      for (float w : *got.weight) faded += w > 0.0f && w < 1.0f ? 1 : 0;
    }
    EXPECT_GT(faded, 0u) << "some particles are shown part-weighted (cross-fades and fades)";
  }
}

// A database file cut short after it was loaded (and after its first frames were shown): the frames
// that need rows past the new end fail with an error naming the file and the group; the frames that do
// not are the eager frames. Never garbage, never a crash.
TEST(DirectRead, ADatabaseTruncatedAfterLoadingIsAClearErrorNeverGarbage) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5");
  const Sequence& seq = sequence();
  const auto eager_seams = spillway::database::seam_lists(*eager, seq);
  const auto lazy = load_db(dir / "db.h5");
  const auto seams = spillway::database::seam_lists(*lazy, seq);  // reads every group's outline
  const RowStore rows(*lazy, seams);
  expect_same(frame_of(*eager, seq, 0, eager_seams, nullptr), frame_of(*lazy, seq, 0, seams, &rows), 0);
  fs::resize_file(dir / "db.h5", fs::file_size(dir / "db.h5") / 2);
  const int refused = frames_equal_or_refused(*eager, *lazy, seq, 200, eager_seams, seams, rows,
                                              {(dir / "db.h5").string(), "group_0000", "past its end"});
  EXPECT_GT(refused, 0) << "rows in the half cut away were needed";
}

// A row damaged in the file after loading (non-finite numbers where positions were) is refused when a
// frame first reads it straight from the file, naming the file and the group; never shown.
TEST(DirectRead, ARowDamagedAfterLoadingIsAClearErrorWhenReadDirectly) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5");
  const Sequence& seq = sequence();
  const auto eager_seams = spillway::database::seam_lists(*eager, seq);
  const auto lazy = load_db(dir / "db.h5");
  const auto seams = spillway::database::seam_lists(*lazy, seq);
  const RowStore rows(*lazy, seams);
  std::uint64_t offset = 0;
  {
    const auto f = spillway::h5::File::open(dir / "db.h5");
    const auto extent = f.open_group("group_000002").raw_extent<float>("trajectory");
    ASSERT_TRUE(extent.has_value());
    offset = extent->offset;
  }
  {
    const std::vector<float> nans(60 * 3 * 10, std::numeric_limits<float>::quiet_NaN());  // rows 15..24
    std::fstream out(dir / "db.h5", std::ios::in | std::ios::out | std::ios::binary);  // in place: the same inode
    out.seekp(static_cast<std::streamoff>(offset + 4 * 60 * 3 * 15));
    out.write(reinterpret_cast<const char*>(nans.data()), static_cast<std::streamsize>(4 * nans.size()));
  }
  const int refused = frames_equal_or_refused(*eager, *lazy, seq, 120, eager_seams, seams, rows,
                                              {(dir / "db.h5").string(), "group_000002", "non-finite"});
  EXPECT_GT(refused, 0) << "frames showed group 2's rows 15..24";
  EXPECT_GT(lazy->bytes_read_raw(), 0u);
}

/// `file` as a schema-2 database: every group's (and the layer's) born and dies removed, the version 2.
void make_schema2(const fs::path& file) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  for (int k = 0; k < 8; ++k) {
    const std::string group = "/group_00000" + std::to_string(k);
    ASSERT_GE(H5Ldelete(f, (group + "/born").c_str(), H5P_DEFAULT), 0);
    ASSERT_GE(H5Ldelete(f, (group + "/dies").c_str(), H5P_DEFAULT), 0);
  }
  const hid_t attr = H5Aopen(f, "schema_version", H5P_DEFAULT);
  const std::int64_t two = 2;
  ASSERT_GE(H5Awrite(attr, H5T_NATIVE_INT64, &two), 0);
  H5Aclose(attr);
  H5Fclose(f);
}

/// Overwrites element i of int32 dataset `path` of `file` with `value`.
void set_int(const fs::path& file, const std::string& path, std::size_t i, std::int32_t value) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  const hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  const hid_t space = H5Dget_space(d);
  const hsize_t at = i, one = 1;
  H5Sselect_hyperslab(space, H5S_SELECT_SET, &at, nullptr, &one, nullptr);
  const hid_t mem = H5Screate_simple(1, &one, nullptr);
  ASSERT_GE(H5Dwrite(d, H5T_NATIVE_INT32, mem, space, H5P_DEFAULT, &value), 0);
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
}

// Schema 3 stores each particle's first and last row alive (born, dies), so a frame reads only the alive
// rows it shows instead of every group's whole alive array; a schema-2 file (an older cache entry) derives
// them from alive as before. Both give the eager frames, far and near, and the same hash; the schema-3 file
// reads less for one frame.
TEST(DirectRead, BornAndDiesStoredOrDerivedGiveTheSameFramesAndStoredReadsLess) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5");
  fs::copy_file(dir / "db.h5", dir / "v2.h5");
  make_schema2(dir / "v2.h5");
  {
    const auto f = spillway::h5::File::open(dir / "db.h5");
    EXPECT_EQ(f.attr_int("schema_version"), 3);
    EXPECT_TRUE(f.open_group("group_000003").has("born"));
  }
  const Sequence& seq = sequence();
  const auto eager_seams = spillway::database::seam_lists(*eager, seq);
  std::size_t read_for_one_frame[2] = {0, 0};
  int which = 0;
  for (const char* name : {"db.h5", "v2.h5"}) {
    const auto lazy = load_db(dir / name);
    ASSERT_TRUE(lazy) << name;
    const auto seams = spillway::database::seam_lists(*lazy, seq);
    const RowStore rows(*lazy, seams);
    expect_same(frame_of(*eager, seq, 1000000, eager_seams, nullptr), frame_of(*lazy, seq, 1000000, seams, &rows), 1000000);
    read_for_one_frame[which++] = lazy->bytes_read();
    for (std::int64_t f = 0; f < 120; f += 3) {
      expect_same(frame_of(*eager, seq, f, eager_seams, nullptr), frame_of(*lazy, seq, f, seams, &rows), f);
    }
    EXPECT_EQ(lazy->groups()[5].alive, eager->groups()[5].alive) << name;
    EXPECT_EQ(lazy->groups()[5].born, eager->groups()[5].born) << name;
    EXPECT_EQ(lazy->groups()[5].dies, eager->groups()[5].dies) << name;
  }
  EXPECT_LT(read_for_one_frame[0], read_for_one_frame[1]) << "born and dies stored: one frame reads fewer bytes";
}

// Born and dies that disagree with alive (a damaged or hand-made file: a particle alive at a row before its
// stored born) are refused by name when the rows that show it are read, or when the group is read whole;
// never shown with the wrong rows.
TEST(DirectRead, BornAndDiesThatDisagreeWithAliveAreAClearError) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5");
  const auto good = eager->groups()[2];
  std::size_t particle = 0;
  while (good.born[particle] + 2 > good.dies[particle]) ++particle;
  set_int(dir / "db.h5", "/group_000002/born", particle, static_cast<std::int32_t>(good.born[particle] + 1));
  const Sequence& seq = sequence();
  const auto eager_seams = spillway::database::seam_lists(*eager, seq);
  const auto lazy = load_db(dir / "db.h5");
  const auto seams = spillway::database::seam_lists(*lazy, seq);
  const RowStore rows(*lazy, seams);
  const int refused = frames_equal_or_refused(*eager, *lazy, seq, 120, eager_seams, seams, rows,
                                              {(dir / "db.h5").string(), "group_000002", "disagrees with born and dies"});
  EXPECT_GT(refused, 0) << "frames showed group 2's particle at its true first row";
  const auto whole = load_db(dir / "db.h5");
  try {
    (void)whole->groups();
    ADD_FAILURE() << "a group whose born disagrees with its alive was read whole";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("group_000002"), std::string::npos) << e.what();
  }
}

/// Replaces dataset `path` of `file` by one of `count` uint8 zeros (any array of the wrong size).
void replace_with_bytes(const fs::path& file, const std::string& path, std::size_t count) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(H5Ldelete(f, path.c_str(), H5P_DEFAULT), 0);
  const hsize_t dims = count;
  const hid_t space = H5Screate_simple(1, &dims, nullptr);
  const hid_t d = H5Dcreate2(f, path.c_str(), H5T_STD_U8LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  const std::vector<std::uint8_t> zeros(count, 0);
  ASSERT_GE(H5Dwrite(d, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros.data()), 0);
  H5Dclose(d);
  H5Sclose(space);
  H5Fclose(f);
}

// Loading reads a group's sizes from its ids and trajectory alone; every other array is checked against
// them when it is first read. An array of the wrong size (alive, entry, born, velocity_at_capture) is
// refused then, naming the file and the group, on every frame that needs it, and the other groups' frames
// are the eager ones.
TEST(DirectRead, AnArrayOfTheWrongSizeIsRefusedByNameWhenItIsRead) {
  TempDir dir;
  (void)write_db(dir / "db.h5");
  const Sequence& seq = sequence();
  for (const std::string dataset : {"alive", "entry", "born", "velocity_at_capture"}) {
    fs::copy_file(dir / "db.h5", dir / "bad.h5", fs::copy_options::overwrite_existing);
    replace_with_bytes(dir / "bad.h5", "/group_000006/" + dataset, 17);
    const auto lazy = load_db(dir / "bad.h5");
    ASSERT_TRUE(lazy) << dataset << ": the load reads only the sizes of ids and trajectory";
    try {
      (void)lazy->groups();
      ADD_FAILURE() << dataset << " of the wrong size was read whole";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("group_000006"), std::string::npos) << dataset << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.h5"), std::string::npos) << dataset << ": " << e.what();
    }
    if (dataset == "velocity_at_capture") continue;  // not on the per-frame path
    const auto fresh = load_db(dir / "bad.h5");
    try {
      (void)spillway::database::seam_lists(*fresh, seq);  // every group's outline
      ADD_FAILURE() << dataset << " of the wrong size was read for the seam lists";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("group_000006"), std::string::npos) << dataset << ": " << e.what();
    }
  }
}

}  // namespace
