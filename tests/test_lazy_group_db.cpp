// A database loaded from a file (a cache entry, a GroupDB node's `file`) is read lazily: the
// groups' arrays when first used, and on the per-frame path only the rows a frame shows. These
// tests hold it to the eager load: the same frames byte for byte through the real program, the
// same hash and size, the same frames when many threads touch a fresh load at once, and a clear
// error naming the file for a group that turns out damaged when it is first read.
#include <gtest/gtest.h>

#include <array>
#include <barrier>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "spillway/database/assembly.hpp"
#include "spillway/database/group_db.hpp"
#include "spillway/database/sequence.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/value.hpp"
#include "group_db_files.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::database::Group;
using spillway::database::GroupDB;
using spillway::testing::load_db;
using spillway::database::Sequence;
using spillway::testing::ProcessResult;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

/// A group of `n` particles drifting along +x over `frames` rows, with entry times and velocities
/// (schema 2) unless `plain` (no entry, core or velocity: schema 1's central differences), and some
/// particles born late and removed early, so the fades and the alive checks are exercised.
Group make_group(std::size_t n, std::size_t frames, std::int64_t first_frame, std::uint64_t seed, bool plain) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f), e(-6.0f, 6.0f);
  Group g;
  g.first_frame = first_frame;
  g.capture_frame = first_frame + static_cast<std::int64_t>(frames / 2);
  g.trajectory.resize(frames * n * 3);
  g.alive.assign(frames * n, 1);
  g.velocity_at_capture.assign(3 * n, 0.5f);
  if (!plain) g.velocity.resize(frames * n * 3);
  for (std::size_t i = 0; i < n; ++i) {
    g.ids.push_back(1000 * seed + i);
    const std::array<float, 3> p{u(rng), u(rng), u(rng)};
    for (std::size_t r = 0; r < frames; ++r) {
      float* x = &g.trajectory[3 * (r * n + i)];
      x[0] = p[0] + 0.04f * (static_cast<float>(r) - static_cast<float>(frames / 2));
      x[1] = p[1] + 0.001f * static_cast<float>(r * r % 7);
      x[2] = p[2];
      if (!plain) g.velocity[3 * (r * n + i)] = 1.2f + 0.01f * static_cast<float>(i % 5);
      if ((i % 7 == 0 && r < 3) || (i % 11 == 0 && r + 4 > frames)) g.alive[r * n + i] = 0;
    }
    if (!plain) {
      g.entry.push_back(e(rng));
      g.core.push_back(i % 3 != 0 ? 1 : 0);
    }
  }
  if (!plain) g.duration = 3.0;
  return g;
}

std::vector<Group> make_groups(std::size_t m, std::size_t n, bool plain) {
  std::vector<Group> groups;
  for (std::size_t k = 0; k < m; ++k) groups.push_back(make_group(n, 30, static_cast<std::int64_t>(3 * k), k + 1, plain));
  return groups;
}

/// The eager database (built in memory) and the same written to `file`.
std::shared_ptr<const GroupDB> write_db(const fs::path& file, bool plain) {
  std::vector<Group> groups = make_groups(10, 40, plain);
  Group layer = make_group(12, 50, 0, 99, true);
  layer.capture_frame = layer.first_frame;
  const spillway::database::OverlapInfo overlap{plain ? 0.0 : 2.0, plain ? 0.0 : 6.0, 0, 200};
  auto db = std::make_shared<const GroupDB>(std::array<double, 3>{1.5, 0.2, 0.1}, std::array<double, 3>{1.4, 0.0, 0.0},
                                            std::array<double, 3>{1.6, 0.4, 0.2}, 30.0, "test", std::move(groups),
                                            overlap, std::move(layer));
  return spillway::testing::save_db(std::move(db), file);
}

std::string hash_of(const spillway::Value& v) {
  spillway::Hasher h;
  v.hash(h);
  return h.hex();
}

/// Frame `frame` of `db`, as FrameAssembly computes it (seam lists included; `rows`, a RowStore made
/// with the same seam lists, as FrameAssembly shares one between a run's frames).
spillway::ParticleFields frame_of(const GroupDB& db, const Sequence& seq, std::int64_t frame,
                                  const std::vector<spillway::database::SeamList>* seams = nullptr,
                                  const spillway::database::RowStore* rows = nullptr) {
  spillway::database::SequenceCursor cursor(seq);
  if (seams) return spillway::database::assemble_frame(db, seq, frame, 3.0, cursor, nullptr, seams, rows);
  const auto own = spillway::database::seam_lists(db, seq);
  return spillway::database::assemble_frame(db, seq, frame, 3.0, cursor, nullptr, &own);
}

void expect_same(const spillway::ParticleFields& a, const spillway::ParticleFields& b, std::int64_t frame) {
  ASSERT_GT(a.ids.size(), 0u) << "frame " << frame;
  EXPECT_EQ(a.ids, b.ids) << "frame " << frame;
  EXPECT_EQ(a.positions, b.positions) << "frame " << frame;
  EXPECT_EQ(a.velocities, b.velocities) << "frame " << frame;
  EXPECT_EQ(*a.weight, *b.weight) << "frame " << frame;
}

/// The file offset of the first occurrence of `pattern` in `file` (npos if none).
std::size_t find_bytes(const fs::path& file, const void* pattern, std::size_t size) {
  const std::string bytes = read_text(file);
  return bytes.find(std::string(static_cast<const char*>(pattern), size));
}

void overwrite_bytes(const fs::path& file, std::size_t at, const void* data, std::size_t size) {
  std::fstream out(file, std::ios::in | std::ios::out | std::ios::binary);  // in place: the same inode
  out.seekp(static_cast<std::streamoff>(at));
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
}

TEST(LazyGroupDb, ReadsNothingUpFrontThenOnlyTheRowsAFrameShowsWithTheSameHashAndSize) {
  TempDir dir;
  for (bool plain : {false, true}) {
    const auto eager = write_db(dir / "db.h5", plain);
    const auto lazy = load_db(dir / "db.h5");
    ASSERT_TRUE(lazy);
    EXPECT_EQ(lazy->bytes_read(), 0u) << "the load reads attributes and shapes only";
    EXPECT_EQ(lazy->bytes(), eager->bytes()) << "the memory budget counts the whole database, read or not";
    EXPECT_EQ(lazy->group_count(), eager->group_count());
    EXPECT_EQ(lazy->summary(), eager->summary());
    EXPECT_EQ(lazy->mean_capture_interval(), eager->mean_capture_interval());
    EXPECT_EQ(lazy->has_entry_times(), eager->has_entry_times());
    const Sequence seq(10, std::vector<double>(100, 0.1), "similar", 3.0, 1, 0);
    expect_same(frame_of(*eager, seq, 1000000), frame_of(*lazy, seq, 1000000), 1000000);
    EXPECT_GT(lazy->bytes_read(), 0u);
    EXPECT_LT(lazy->bytes_read(), lazy->bytes() / 2) << "one frame reads the rows it shows, not the groups whole";
    // Hashing reads it all and gives what the eager value gives (so values and manifests are unchanged).
    EXPECT_EQ(hash_of(*lazy), hash_of(*eager));
    for (std::int64_t f = 0; f < 90; f += 7) expect_same(frame_of(*eager, seq, f), frame_of(*lazy, seq, f), f);
    EXPECT_EQ(lazy->groups()[2].trajectory, eager->groups()[2].trajectory);
    EXPECT_EQ(lazy->layer()->alive, eager->layer()->alive);
  }
}

// TBB computes several frames at once: many threads asking a fresh load for the same groups and
// rows at the same moment, some reading whole groups meanwhile, get the frames an eager load gives.
TEST(LazyGroupDb, ManyThreadsOnAFreshLoadGetTheEagerFrames) {
  TempDir dir;
  for (bool plain : {false, true}) {
    const auto eager = write_db(dir / "db.h5", plain);
    const Sequence seq(10, std::vector<double>(100, 0.1), "similar", 3.0, 1, 0);
    for (int round = 0; round < 3; ++round) {
      const auto lazy = load_db(dir / "db.h5");
      // Rounds 0 and 2: one RowStore for every thread's frames, as FrameAssembly's frames share one (its
      // rows read once, by whichever frame asks first); round 1: none, and each thread's seam lists
      // touch the fresh load's groups at once.
      const bool shared = round != 1;
      const auto seams = shared ? spillway::database::seam_lists(*lazy, seq) : std::vector<spillway::database::SeamList>{};
      const auto rows = shared ? std::make_unique<spillway::database::RowStore>(*lazy, seams) : nullptr;
      constexpr int kThreads = 8;
      std::barrier start(kThreads);
      std::vector<std::thread> threads;
      std::vector<std::vector<spillway::ParticleFields>> got(kThreads);
      for (int t = 0; t < kThreads; ++t) {
        threads.emplace_back([&, t] {
          start.arrive_and_wait();  // all first touches at once
          // Some read whole groups meanwhile (Similarity beside FrameAssembly, say).
          if (t % 4 == 3) {
            EXPECT_EQ(lazy->groups().size(), 10u);
          }
          for (std::int64_t f = 0; f < 40; ++f) got[t].push_back(frame_of(*lazy, seq, 5000 + f + 3 * (t % 2),
                                                                 shared ? &seams : nullptr, rows.get()));
        });
      }
      for (auto& th : threads) th.join();
      for (int t = 0; t < kThreads; ++t)
        for (std::int64_t f = 0; f < 40; ++f) {
          const std::int64_t frame = 5000 + f + 3 * (t % 2);
          expect_same(frame_of(*eager, seq, frame), got[t][static_cast<std::size_t>(f)], frame);
        }
    }
  }
}

// A cache entry collected by another process (its folder renamed and removed) while a run holds
// the value: the open file stays readable on Linux, and what is read later is the data loaded.
TEST(LazyGroupDb, AFileDeletedWhileLoadedStaysReadable) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5", false);
  const auto lazy = load_db(dir / "db.h5");
  fs::remove(dir / "db.h5");
  ASSERT_FALSE(fs::exists(dir / "db.h5"));
  EXPECT_EQ(hash_of(*lazy), hash_of(*eager));
}

// A group damaged in its file (a non-finite position, as bad bytes read back) is found when the
// group is first read: an error naming the file and the group, each time it is asked for, never
// the bad numbers, while the undamaged groups stay readable.
TEST(LazyGroupDb, AGroupDamagedInItsFileIsAClearErrorWhenFirstRead) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5", false);
  const auto lazy = load_db(dir / "db.h5");  // loaded before the damage: only its first use can see it
  const std::vector<float>& trajectory = eager->groups()[3].trajectory;
  const std::size_t at = find_bytes(dir / "db.h5", trajectory.data(), 64);
  ASSERT_NE(at, std::string::npos);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  overwrite_bytes(dir / "db.h5", at + 4 * 3 * 40 * 9, &nan, sizeof nan);  // row 9 of group 3
  for (int attempt = 0; attempt < 2; ++attempt) {
    try {
      (void)lazy->row(3, 9);
      ADD_FAILURE() << "a non-finite row was read";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find((dir / "db.h5").string()), std::string::npos) << what;
      EXPECT_NE(what.find("group_000003"), std::string::npos) << what;
      EXPECT_NE(what.find("non-finite"), std::string::npos) << what;
    }
  }
  EXPECT_THROW((void)lazy->groups(), std::runtime_error);
  const auto row = lazy->row(2, 9);
  EXPECT_EQ(std::memcmp(row.trajectory, &eager->groups()[2].trajectory[3 * 40 * 9], 4 * 3 * 40), 0);
}

// The core facilities the lazy load stands on: a group opened again keeps its file readable after
// the File is closed, and read_rows reads part of a dataset, refusing rows outside it by name.
TEST(LazyGroupDb, AReopenedGroupOutlivesItsFileAndReadsRows) {
  TempDir dir;
  {
    auto f = spillway::h5::File::create(dir / "t.h5");
    auto g = f.create_group("a");
    std::vector<float> data(5 * 2 * 3);
    for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<float>(i);
    g.write("x", std::span<const float>(data), {5, 2, 3});
    f.close();
  }
  spillway::h5::Group kept;
  {
    const auto f = spillway::h5::File::open(dir / "t.h5");
    kept = f.open_group("a").reopen();
  }  // the File is closed here; the file stays open for `kept`
  std::vector<float> rows(2 * 2 * 3);
  kept.read_rows<float>("x", 3, 2, rows);
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(rows[i], static_cast<float>(3 * 6 + i));
  try {
    kept.read_rows<float>("x", 4, 2, rows);
    ADD_FAILURE() << "rows past the end were read";
  } catch (const spillway::h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.h5:/a/x"), std::string::npos) << e.what();
  }
  std::vector<float> wrong(5);
  EXPECT_THROW(kept.read_rows<float>("x", 0, 1, wrong), spillway::h5::Error);
}

// --- Through the real program

/// A small channel simulated, captured, made a database (written to out/db.h5), sequenced and
/// assembled into endless frames written as PLY (tests/test_database.cpp's pipeline, shorter).
std::string river_graph(const std::string& db_node) {
  return "spillway: 1\nframes: 1000:1011\nnodes:\n"
         "  inflow:\n    type: Emitter\n    params: {kind: inflow, center: [0.04, 0.1, 0.06], width: 0.2, height: 0.1, "
         "speed: 1.0}\n"
         "  channel:\n    type: Boundary\n    params: {shape: open_channel, a: [0, 0, 0], b: [1.0, 0.2, 0.3]}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: inflow.emitters, boundaries: channel.boundaries}\n"
         "    params: {domain_lower: [-0.2, -0.1, -0.1], domain_upper: [1.2, 0.3, 0.6], terminal: halfspace, "
         "terminal_point: [0.9, 0, 0], terminal_normal: [1, 0, 0], duration: 1.2, fps: 30}\n"
         "  capture:\n    type: CaptureBox\n    inputs: {frames: sim.frames}\n"
         "    params: {box_lower: [0.4, 0.0, 0.0], box_upper: [0.5, 0.2, 0.3], n_min: 30, groups: 5, start_time: 0.4}\n" +
         db_node +
         "  write_db:\n    type: Writer\n    inputs: {value: db.db}\n    params: {path: out/db.h5}\n"
         "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
         "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
         "    params: {seed: 3}\n"
         "  endless:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
         "  write_endless:\n    type: Writer\n    inputs: {value: endless.particles}\n"
         "    params: {path: \"out/endless.{frame:07d}.ply\"}\n"
         "outputs: [write_db, write_endless]\n";
}

std::string status_of(const nlohmann::json& report, const std::string& node) {
  for (const auto& n : report.at("nodes"))
    if (n.at("name") == node) return n.dump();
  return "";
}

// The frames from a database read lazily (from the cache, and from a file) are the frames from the
// database built in memory, byte for byte.
TEST(LazyGroupDb, FramesFromALazyLoadAreTheEagerFramesThroughTheProgram) {
  TempDir dir;
  const std::string built =
      "  db:\n    type: GroupDB\n    inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}\n";
  write_text(dir / "g.yaml", river_graph(built));
  ProcessResult r = run_spillway({"run", "g.yaml", "--quiet"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;  // the database built in memory: eager
  fs::rename(dir / "out", dir / "eager");
  // The frames again, from the database the cache holds (lazy): their own entries removed, so that
  // FrameAssembly and the Writers run again while GroupDB is a cache hit.
  fs::remove_all(dir / ".spillway/cache/FrameAssembly");
  fs::remove_all(dir / ".spillway/cache/Writer");
  r = run_spillway({"run", "g.yaml", "--quiet", "--report", "r.json"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = nlohmann::json::parse(read_text(dir / "r.json"));
  ASSERT_NE(status_of(report, "db").find("\"hit\""), std::string::npos) << status_of(report, "db");
  // And from the database file, as a GroupDB node's `file` (lazy too), without the cache.
  write_text(dir / "file.yaml", river_graph("  db:\n    type: GroupDB\n    params: {file: eager/db.h5}\n"));
  fs::rename(dir / "out", dir / "cached");
  r = run_spillway({"run", "file.yaml", "--quiet", "--cache", "off"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // And on one thread: the frames share their rows read (FrameAssembly's RowStore) whatever the order.
  fs::rename(dir / "out", dir / "file");
  r = run_spillway({"run", "file.yaml", "--quiet", "--cache", "off", "--threads", "1"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int f = 1000; f <= 1011; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "endless.%07d.ply", f);
    const std::string eager = read_text(dir / "eager" / name);
    ASSERT_GT(eager.size(), 200u) << name;
    EXPECT_EQ(read_text(dir / "cached" / name), eager) << name << " from the cache";
    EXPECT_EQ(read_text(dir / "file" / name), eager) << name << " from the file";
    EXPECT_EQ(read_text(dir / "out" / name), eager) << name << " from the file on one thread";
  }
}

// A database file whose group is damaged is refused when the group is first read, by the node
// that reads it, naming the file and the group; nothing half-written, non-zero exit.
TEST(LazyGroupDb, ADamagedGroupInADatabaseFileIsAClearErrorThroughTheProgram) {
  TempDir dir;
  const auto eager = write_db(dir / "db.h5", false);
  const std::size_t at = find_bytes(dir / "db.h5", eager->groups()[1].trajectory.data(), 64);
  ASSERT_NE(at, std::string::npos);
  const float inf = std::numeric_limits<float>::infinity();
  overwrite_bytes(dir / "db.h5", at + 4 * 3 * 40 * 20 + 4, &inf, sizeof inf);
  write_text(dir / "g.yaml",
             "spillway: 1\nframes: 0:3\nnodes:\n"
             "  db:\n    type: GroupDB\n    params: {file: db.h5}\n"
             "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
             "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
             "  endless:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
             "  write:\n    type: Writer\n    inputs: {value: endless.particles}\n    params: {path: \"out/f.{frame:04d}.ply\"}\n"
             "outputs: [write]\n");
  const ProcessResult r = run_spillway({"run", "g.yaml", "--cache", "off"}, dir.path(), false);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("db.h5"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("group_000001"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("non-finite"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out/f.0000.ply"));
}

}  // namespace
