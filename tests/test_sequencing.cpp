// Similarity, MarkovSequencer and FrameAssembly on databases written to real
// HDF5 files and run by the real program: transition rules, the stability
// cases (identical groups, a single non-zero D, sigma -> 0 and -> infinity, a
// group of one particle, very different counts, duplicate positions, huge
// coordinates, NaN), and frames computed on their own.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <set>
#include <string>

#include "spillway/database/assembly.hpp"
#include "spillway/database/group_db.hpp"
#include "spillway/database/seam_measures.hpp"
#include "spillway/database/sequence.hpp"
#include "spillway/database/similarity.hpp"
#include "spillway/h5.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::database::Group;
using spillway::database::GroupDB;
using spillway::database::Sequence;
using spillway::database::Similarity;
using spillway::testing::ProcessResult;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

/// A group of `n` particles moving along +x for `frames` frames, captured in the middle,
/// at positions from `place(i)` (offsets from the database origin).
Group make_group(std::size_t n, std::size_t frames, const std::function<std::array<float, 3>(std::size_t)>& place,
                 std::int64_t first_frame) {
  Group g;
  g.first_frame = first_frame;
  g.capture_frame = first_frame + static_cast<std::int64_t>(frames / 2);
  for (std::size_t i = 0; i < n; ++i) g.ids.push_back(1000 * static_cast<std::uint64_t>(first_frame) + i);
  g.trajectory.resize(frames * n * 3);
  g.alive.assign(frames * n, 1);
  g.velocity_at_capture.assign(3 * n, 0.0f);
  for (std::size_t i = 0; i < n; ++i) {
    const auto p = place(i);
    for (std::size_t r = 0; r < frames; ++r) {
      float* x = &g.trajectory[3 * (r * n + i)];
      x[0] = p[0] + 0.04f * (static_cast<float>(r) - static_cast<float>(frames / 2));
      x[1] = p[1];
      x[2] = p[2];
    }
  }
  return g;
}

std::function<std::array<float, 3>(std::size_t)> random_place(std::uint64_t seed) {
  auto rng = std::make_shared<std::mt19937_64>(seed);
  return [rng](std::size_t) {
    std::uniform_real_distribution<float> u(-0.1f, 0.1f);
    return std::array<float, 3>{u(*rng), u(*rng), u(*rng)};
  };
}

void write_db(const fs::path& file, std::vector<Group> groups, std::array<double, 3> origin = {1.5, 0.2, 0.1}) {
  const GroupDB db(origin, {origin[0] - 0.1, origin[1] - 0.2, origin[2] - 0.1}, {origin[0] + 0.1, origin[1] + 0.2, origin[2] + 0.1},
                   30.0, "test", std::move(groups));
  auto f = spillway::h5::File::create(file);
  db.save(f);
  f.close();
}

/// Runs the sequencing stages on db.h5 and writes similarity.h5, sequence.h5 and frame PLYs.
ProcessResult run_sequencing(const TempDir& dir, const std::string& sequencer_params, const std::string& extra = "",
                             const std::string& similarity_params = "") {
  write_text(dir.path() / "g.yaml",
             "spillway: 1\nframes: 0:2\nnodes:\n"
             "  db:\n    type: GroupDB\n    params: {file: db.h5}\n"
             "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n    params: {" + similarity_params + "}\n"
             "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
             "    params: {" + sequencer_params + "}\n"
             "  frames:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
             "  write_similarity:\n    type: Writer\n    inputs: {value: similarity.similarity}\n    params: {path: out/similarity.h5}\n"
             "  write_sequence:\n    type: Writer\n    inputs: {value: sequence.sequence}\n    params: {path: out/sequence.h5}\n"
             "  write_frames:\n    type: Writer\n    inputs: {value: frames.particles}\n    params: {path: \"out/f.{frame:07d}.ply\"}\n"
             "outputs: [write_similarity, write_sequence, write_frames]\n");
  std::vector<std::string> args = {"run", "g.yaml", "--cache", "off"};
  if (!extra.empty()) {
    args.push_back("--frames");
    args.push_back(extra);
  }
  return run_spillway(args, dir.path(), false);
}

template <class T>
std::shared_ptr<const T> load(const fs::path& file, const std::string& type) {
  const auto f = spillway::h5::File::open(file);
  return std::dynamic_pointer_cast<const T>(spillway::load_value(type, f));
}

std::vector<Group> random_groups(std::size_t m, std::size_t n) {
  std::vector<Group> groups;
  for (std::size_t g = 0; g < m; ++g) groups.push_back(make_group(n, 30, random_place(g + 1), static_cast<std::int64_t>(3 * g)));
  return groups;
}

TEST(Sequencing, SuccessorModeFavoursTheGroupThatFollowed) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(6, 40));
  ProcessResult r = run_sequencing(dir, "mode: successor, sigma_factor: 0.1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto seq = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  const auto sim = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  ASSERT_TRUE(seq && sim);
  EXPECT_EQ(seq->interval(), 3.0);  // the mean capture interval
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(sim->d(i, i), 0.0);
    EXPECT_EQ(seq->p(i, i), 0.0);  // forbid_repeats (default)
    double sum = 0.0;
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_EQ(sim->d(i, j), sim->d(j, i));
      sum += seq->p(i, j);
    }
    EXPECT_NEAR(sum, 1.0, 1e-12);
    if (i + 1 < 6) {
      for (std::size_t j = 0; j < 6; ++j) EXPECT_LE(seq->p(i, j), seq->p(i, i + 1)) << i << " " << j;
    }
  }
  // sigma -> 0: the successor for certain; sigma -> infinity: uniform over the others.
  r = run_sequencing(dir, "mode: successor, sigma_factor: 1e-12");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto sharp = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  for (std::size_t i = 0; i + 1 < 6; ++i) EXPECT_EQ(sharp->p(i, i + 1), 1.0);
  r = run_sequencing(dir, "mode: similar, sigma_factor: 1e12");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto flat = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  for (std::size_t i = 0; i < 6; ++i)
    for (std::size_t j = 0; j < 6; ++j) EXPECT_NEAR(flat->p(i, j), i == j ? 0.0 : 0.2, 1e-9);
  // paper: P_ij = D_ij / sum_k D_ik, as printed.
  r = run_sequencing(dir, "mode: paper");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto paper = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  for (std::size_t i = 0; i < 6; ++i) {
    double row = 0.0;
    for (std::size_t j = 0; j < 6; ++j) row += sim->d(i, j);
    for (std::size_t j = 0; j < 6; ++j) EXPECT_NEAR(paper->p(i, j), sim->d(i, j) / row, 1e-12);
  }
}

TEST(Sequencing, IdenticalGroupsGiveZeroDAndAChainThatDoesNotGetStuck) {
  TempDir dir;
  std::vector<Group> groups;
  for (int g = 0; g < 4; ++g) groups.push_back(make_group(30, 20, random_place(5), 3 * g));  // the same positions
  write_db(dir.path() / "db.h5", groups);
  ProcessResult r = run_sequencing(dir, "mode: paper");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto sim = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  for (double d : sim->matrix()) EXPECT_EQ(d, 0.0);
  // Every row of D is 0: the paper's rule divides 0 by 0; the guard makes rows uniform.
  const auto seq = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j) EXPECT_NEAR(seq->p(i, j), i == j ? 0.0 : 1.0 / 3.0, 1e-12);
  const auto chain = seq->groups_until(200);
  for (std::size_t k = 1; k < chain.size(); ++k) EXPECT_NE(chain[k], chain[k - 1]);
}

TEST(Sequencing, ASingleNonZeroEntryOneParticleGroupsAndVeryDifferentCounts) {
  TempDir dir;
  // Groups 0 and 1 identical, group 2 different: D(0,2) = D(1,2) > 0, all else 0.
  std::vector<Group> groups = {make_group(20, 20, random_place(1), 0), make_group(20, 20, random_place(1), 3),
                               make_group(20, 20, random_place(2), 6)};
  write_db(dir.path() / "db.h5", groups);
  ProcessResult r = run_sequencing(dir, "mode: successor");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto sim = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  EXPECT_EQ(sim->d(0, 1), 0.0);
  EXPECT_GT(sim->d(0, 2), 0.0);
  // A group of one particle against one of 500, both equalisations.
  write_db(dir.path() / "db.h5", {make_group(1, 20, random_place(3), 0), make_group(500, 20, random_place(4), 3),
                                  make_group(500, 20, [](std::size_t) { return std::array<float, 3>{0.01f, 0.02f, 0.03f}; }, 6)});
  for (const char* equalize : {"equalize: rectangular", "equalize: kmeans"}) {
    r = run_sequencing(dir, "mode: successor", "", equalize);
    ASSERT_EQ(r.exit_code, 0) << equalize << ": " << r.err;
    sim = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
    for (double d : sim->matrix()) EXPECT_TRUE(std::isfinite(d));
    // The one particle is matched (to a particle of group 1).
    const auto partners = sim->partners(0, 1);
    ASSERT_EQ(partners.size(), 1u);
    EXPECT_GE(partners[0], 0);
    EXPECT_LT(partners[0], 500);
    // 500 duplicate positions (group 2) against 500 random ones: finite, every particle matched.
    const auto dup = sim->partners(1, 2);
    ASSERT_EQ(dup.size(), 500u);
    for (auto p : dup) EXPECT_GE(p, 0);
  }
}

TEST(Sequencing, ApproximateMethodsAgreeWithExactWhereTheyMust) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(4, 30));
  ASSERT_EQ(run_sequencing(dir, "", "", "method: exact").exit_code, 0);
  const auto exact = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  // As many representatives as particles: the centroids are the particles, D is exact.
  ASSERT_EQ(run_sequencing(dir, "", "", "method: representatives, representatives: 30").exit_code, 0);
  const auto reps = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  for (std::size_t k = 0; k < 16; ++k) EXPECT_NEAR(reps->matrix()[k], exact->matrix()[k], 1e-9 * (1 + exact->matrix()[k]));
  // Sliced: non-negative, symmetric, and 0 for identical groups.
  std::vector<Group> same;
  for (int g = 0; g < 3; ++g) same.push_back(make_group(25, 20, random_place(9), 3 * g));
  write_db(dir.path() / "db.h5", same);
  ASSERT_EQ(run_sequencing(dir, "", "", "method: sliced, directions: 8").exit_code, 0);
  const auto sliced = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  for (double d : sliced->matrix()) EXPECT_EQ(d, 0.0);
}

TEST(Sequencing, HugeCoordinatesGiveTheSameSimilarity) {
  TempDir near_dir, far_dir;
  write_db(near_dir.path() / "db.h5", random_groups(4, 50));
  write_db(far_dir.path() / "db.h5", random_groups(4, 50), {1e5 + 1.5, 1e5 + 0.2, 1e5 + 0.1});
  ASSERT_EQ(run_sequencing(near_dir, "").exit_code, 0);
  ASSERT_EQ(run_sequencing(far_dir, "").exit_code, 0);
  const auto a = load<Similarity>(near_dir.path() / "out/similarity.h5", "similarity");
  const auto b = load<Similarity>(far_dir.path() / "out/similarity.h5", "similarity");
  EXPECT_EQ(a->matrix(), b->matrix());  // costs are taken relative to the box: bit-identical
}

TEST(Sequencing, NaNPositionsAreRejected) {
  TempDir dir;
  std::vector<Group> groups = random_groups(2, 10);
  groups[1].trajectory[7] = std::numeric_limits<float>::quiet_NaN();
  write_db(dir.path() / "db.h5", groups);
  const ProcessResult r = run_sequencing(dir, "");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("non-finite"), std::string::npos) << r.err;
}

TEST(Sequencing, AnyFrameIsComputedOnItsOwnAndTheSeedReproducesIt) {
  TempDir range_dir, alone_dir, again_dir;
  for (const TempDir* d : {&range_dir, &alone_dir, &again_dir}) write_db(d->path() / "db.h5", random_groups(5, 30));
  ASSERT_EQ(run_sequencing(range_dir, "seed: 3", "999999:1000001").exit_code, 0);
  ASSERT_EQ(run_sequencing(alone_dir, "seed: 3", "1000000:1000000").exit_code, 0);
  ASSERT_EQ(run_sequencing(again_dir, "seed: 4", "1000000:1000000").exit_code, 0);
  const std::string in_range = spillway::testing::read_text(range_dir.path() / "out/f.1000000.ply");
  const std::string alone = spillway::testing::read_text(alone_dir.path() / "out/f.1000000.ply");
  EXPECT_FALSE(alone.empty());
  EXPECT_EQ(in_range, alone);
  EXPECT_NE(spillway::testing::read_text(again_dir.path() / "out/f.1000000.ply"), alone);  // another seed, another schedule
}

// The successor chain used to dead-end at the last group and then loop the database's tail (19, 18, 19, ...);
// with a near-deterministic chain (tiny sigma) it must still use every group about equally and never repeat
// a group within min_gap emissions.
TEST(Sequencing, SuccessorChainHasNoDeadEndOrShortLoop) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(20, 20));
  ASSERT_EQ(run_sequencing(dir, "mode: successor, sigma_factor: 0.000001").exit_code, 0);
  const auto seq = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  ASSERT_TRUE(seq);
  // The default: just under half the groups, as the chain is drawn in blocks (random access) and an emission at
  // a block's join must differ from min_gap emissions on either side (half, 10, with block: 0).
  EXPECT_EQ(seq->min_gap(), 9);
  EXPECT_GT(seq->block(), 0);
  const auto chain = seq->groups_until(999);
  std::vector<int> count(20, 0);
  for (std::size_t k = 0; k < chain.size(); ++k) {
    ++count[static_cast<std::size_t>(chain[k])];
    for (std::size_t back = 1; back <= 9 && back <= k; ++back) ASSERT_NE(chain[k], chain[k - back]) << "emission " << k;
  }
  for (int c : count) {
    EXPECT_GT(c, 0);                 // no group left out
    EXPECT_LE(c, 3 * 1000 / 20);     // none over 3x a fair share
  }
}

TEST(Sequencing, PaperModeIgnoresMinGapAndStaysAsPrinted) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(6, 20));
  ASSERT_EQ(run_sequencing(dir, "mode: paper, variety: 0.5").exit_code, 0);
  const auto seq = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  const auto sim = load<Similarity>(dir.path() / "out/similarity.h5", "similarity");
  EXPECT_EQ(seq->min_gap(), 0);
  for (std::size_t i = 0; i < 6; ++i) {
    double total = 0.0;
    for (std::size_t j = 0; j < 6; ++j) total += j == i ? 0.0 : sim->d(i, j);
    for (std::size_t j = 0; j < 6; ++j) EXPECT_NEAR(seq->p(i, j), j == i ? 0.0 : sim->d(i, j) / total, 1e-12);
  }
}

/// The particle data of a frame's PLY: the file without its time comment.
std::string ply_data(const fs::path& file) {
  std::string text = spillway::testing::read_text(file);
  const auto at = text.find("comment Spillway particles, time");
  if (at != std::string::npos) text.erase(at, text.find('\n', at) - at);
  return text;
}

TEST(Sequencing, ClosedLoopRepeatsExactly) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(8, 10));
  const ProcessResult r = run_sequencing(dir, "loop_frames: 60, seed: 5", "0:130");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto seq = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  ASSERT_TRUE(seq->is_loop());
  EXPECT_EQ(seq->cycle().size(), 20u);  // 60 frames / the 3-frame capture interval
  char a[32], b[32];
  for (int f = 0; f <= 70; ++f) {
    std::snprintf(a, sizeof a, "out/f.%07d.ply", f);
    std::snprintf(b, sizeof b, "out/f.%07d.ply", f + 60);
    const std::string first = ply_data(dir.path() / a);
    ASSERT_GT(first.size(), 200u);
    ASSERT_EQ(first, ply_data(dir.path() / b)) << "frame " << f << " and " << f + 60;
  }
  EXPECT_NE(ply_data(dir.path() / "out/f.0000000.ply"), ply_data(dir.path() / "out/f.0000030.ply"));
}

TEST(Sequencing, ALoopShorterThanTheWaterStaysIsAClearError) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(8, 10));
  const ProcessResult r = run_sequencing(dir, "loop_frames: 20");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("loop_frames 20 is not longer than the 30 frames"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("set loop_frames above 30"), std::string::npos) << r.err;
}

// Emissions `interval` apart, each weighting its particles by seam_weight of their entry time, must sum to 1
// at every entry time, for any overlap: the weighted density at a seam is the source's.
TEST(Sequencing, CrossFadeWeightsArePartitionOfUnity) {
  using spillway::database::seam_weight;
  for (double interval : {2.0, 3.0, 3.7}) {
    for (double overlap : {0.0, 1.5, 3.0, 6.0, 10.0}) {
      for (double u = -20.0; u <= 20.0; u += 0.173) {
        double sum = 0.0;
        for (int k = -20; k <= 20; ++k) sum += seam_weight(u - k * interval, interval, overlap);
        EXPECT_NEAR(sum, 1.0, 1e-6) << "interval " << interval << " overlap " << overlap << " entry " << u;
      }
    }
  }
}

// The standing water layer is in every frame with a total weight of 1 per particle (its two copies
// cross-fade at the loop's wrap) and unique ids.
TEST(Sequencing, StandingWaterLayerIsInEveryFrameWithFullWeight) {
  std::vector<Group> groups = random_groups(4, 10);
  Group layer = make_group(25, 60, random_place(99), 0);
  layer.capture_frame = layer.first_frame;
  const GroupDB db({1.5, 0.2, 0.1}, {1.4, 0.0, 0.0}, {1.6, 0.4, 0.2}, 30.0, "test", groups, {}, layer);
  const Sequence seq(4, std::vector<double>(16, 0.25), "similar", 3.0, 1, 0);
  spillway::database::SequenceCursor cursor(seq);
  for (std::int64_t f = 0; f < 200; ++f) {
    const auto p = spillway::database::assemble_frame(db, seq, f, 3.0, cursor);
    std::vector<double> weight(25, 0.0);
    std::set<std::uint64_t> ids(p.ids.begin(), p.ids.end());
    EXPECT_EQ(ids.size(), p.ids.size());
    for (std::size_t i = 0; i < p.ids.size(); ++i) {
      if (!(p.ids[i] & spillway::database::kLayerIds)) continue;
      weight[p.ids[i] & 0xFFFFFF] += (*p.weight)[i];
    }
    for (double w : weight) EXPECT_NEAR(w, 1.0, 1e-6) << "frame " << f;
  }
}

// The seam lists FrameAssembly works out once per run (the particles of non-zero cross-fade weight)
// give every frame bit for bit as the weights worked out per particle of every emission do.
TEST(Sequencing, SeamListsGiveTheSameFramesAsWeightsPerParticle) {
  std::vector<Group> groups = random_groups(4, 40);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> entry(-6.0f, 6.0f);
  for (Group& g : groups) {  // schema 2: entry times around the group's centre
    g.duration = 3.0;
    for (std::size_t i = 0; i < g.size(); ++i) g.entry.push_back(entry(rng));
  }
  const GroupDB db({1.5, 0.2, 0.1}, {1.4, 0.0, 0.0}, {1.6, 0.4, 0.2}, 30.0, "test", groups, {2.0, 4.0, 0, -1});
  const Sequence seq(4, std::vector<double>(16, 0.25), "similar", 3.0, 1, 0);
  const auto seams = spillway::database::seam_lists(db, seq);
  std::size_t listed = 0;
  for (const auto& s : seams) listed += s.index.size();
  EXPECT_GT(listed, 0u);
  EXPECT_LT(listed, 4u * 40u) << "the lists leave out the particles of no weight";
  spillway::database::SequenceCursor plain(seq), fast(seq);
  for (std::int64_t f = 0; f < 120; ++f) {
    const auto p = spillway::database::assemble_frame(db, seq, f, 3.0, plain);
    const auto q = spillway::database::assemble_frame(db, seq, f, 3.0, fast, nullptr, &seams);
    ASSERT_GT(p.ids.size(), 0u) << "frame " << f;
    EXPECT_EQ(p.ids, q.ids) << "frame " << f;
    EXPECT_EQ(p.positions, q.positions) << "frame " << f;
    EXPECT_EQ(p.velocities, q.velocities) << "frame " << f;
    EXPECT_EQ(*p.weight, *q.weight) << "frame " << f;
  }
}

// SequenceQuality's `along: path` coordinate on a bend: the arc length of the nearest point of the path.
TEST(Sequencing, PathCoordinateIsTheArcLengthAlongABend) {
  std::vector<std::array<double, 3>> arc;
  const double radius = 0.5, pi = 3.14159265358979323846;
  for (int i = 0; i <= 60; ++i) {
    const double a = 0.5 * pi * i / 60.0;
    arc.push_back({radius * std::cos(a), radius * std::sin(a), 0.1});
  }
  const spillway::database::PathCoordinate path(arc, 0.2);
  EXPECT_NEAR(path.length(), 0.5 * pi * radius, 1e-3);
  for (double a : {0.1, 0.5, 0.9, 1.3}) {
    for (double dr : {-0.08, 0.0, 0.08}) {
      const std::array<double, 3> x{(radius + dr) * std::cos(a), (radius + dr) * std::sin(a), 0.15};
      EXPECT_NEAR(path(x), radius * a, 2e-3) << "angle " << a << " offset " << dr;
    }
  }
  EXPECT_TRUE(std::isnan(path({0.0, 0.0, 0.1})));   // the bend's centre: farther than the reach
  EXPECT_TRUE(std::isnan(path({5.0, 5.0, 5.0})));   // outside the table
}

}  // namespace

namespace {
/// A random row-stochastic m x m matrix with a zero diagonal (no group right after itself).
std::vector<double> random_p(std::size_t m, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> p(m * m, 0.0);
  for (std::size_t i = 0; i < m; ++i) {
    double sum = 0.0;
    for (std::size_t j = 0; j < m; ++j) sum += (p[i * m + j] = i == j ? 0.0 : u(rng) * u(rng));
    for (std::size_t j = 0; j < m; ++j) p[i * m + j] /= sum;
  }
  return p;
}
}  // namespace

// Random access (issue 16): drawn in blocks, any emission comes from its own block alone, so a cursor that
// jumps to emission k gives what the chain read from emission 0 gives, emission 10^9 included, and min_gap
// holds across the blocks' joins as inside them.
TEST(Sequencing, BlockedChainGivesAnyEmissionOnItsOwnAndKeepsMinGapAcrossJoins) {
  const std::size_t m = 12;
  const std::int64_t gap = 5;
  const Sequence seq(m, random_p(m, 3), "successor", 4.0, 11, 2, gap, {}, 24);
  const auto chain = seq.groups_until(20000);
  EXPECT_EQ(chain.front(), 2);  // block 0 opens at start_group
  for (std::size_t k = 1; k < chain.size(); ++k)
    for (std::size_t back = 1; back <= static_cast<std::size_t>(gap) && back <= k; ++back)
      ASSERT_NE(chain[k], chain[k - back]) << "emission " << k << " (block " << k / 24 << ")";
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<std::int64_t> pick(0, 20000);
  for (int t = 0; t < 300; ++t) {
    const std::int64_t k = pick(rng);
    spillway::database::SequenceCursor fresh(seq);
    ASSERT_EQ(fresh.group(k), chain[static_cast<std::size_t>(k)]) << "emission " << k;
  }
  // Far out: the same from two cursors, and min_gap across the join around emission 10^9.
  spillway::database::SequenceCursor a(seq), b(seq);
  const std::int64_t far = 1000000000 - 1000000000 % 24;  // a join
  std::vector<std::int64_t> around;
  for (std::int64_t k = far - 30; k < far + 30; ++k) around.push_back(a.group(k));
  for (std::int64_t k = far + 29; k >= far - 30; --k) EXPECT_EQ(b.group(k), around[static_cast<std::size_t>(k - far + 30)]);
  for (std::size_t k = 1; k < around.size(); ++k)
    for (std::size_t back = 1; back <= static_cast<std::size_t>(gap) && back <= k; ++back) EXPECT_NE(around[k], around[k - back]);
}

// The blocks' joins bend the chain only near them: over 300,000 emissions the transitions drawn follow P
// as closely as the sequential chain's do (min_gap 0, so the draw is P's own).
TEST(Sequencing, BlockedChainFollowsTheTransitionMatrix) {
  const std::size_t m = 6;
  const auto p = random_p(m, 9);
  const Sequence blocked(m, p, "successor", 4.0, 7, 0, 0, {}, 64), sequential(m, p, "successor", 4.0, 7, 0, 0, {}, 0);
  for (const Sequence* seq : {&blocked, &sequential}) {
    const auto chain = seq->groups_until(300000);
    std::vector<double> count(m * m, 0.0), row(m, 0.0);
    for (std::size_t k = 1; k < chain.size(); ++k) {
      count[static_cast<std::size_t>(chain[k - 1]) * m + static_cast<std::size_t>(chain[k])] += 1.0;
      row[static_cast<std::size_t>(chain[k - 1])] += 1.0;
    }
    double worst = 0.0;
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = 0; j < m; ++j) worst = std::max(worst, std::abs(count[i * m + j] / row[i] - p[i * m + j]));
    std::printf("[transitions] %s: largest |P_drawn - P| %.4f\n", seq->block() ? "blocked" : "sequential", worst);
    EXPECT_LT(worst, 0.01) << (seq->block() ? "blocked" : "sequential");
  }
}

// Too long a min_gap for blocks is refused, saying what works.
TEST(Sequencing, BlockedChainRefusesAMinGapOfHalfTheGroups) {
  EXPECT_THROW(Sequence(10, random_p(10, 1), "successor", 4.0, 1, 0, 5, {}, 64), std::invalid_argument);
  EXPECT_THROW(Sequence(10, random_p(10, 1), "successor", 4.0, 1, 0, 4, {}, 8), std::invalid_argument);  // block < 4 (gap + 1)
  EXPECT_NO_THROW(Sequence(10, random_p(10, 1), "successor", 4.0, 1, 0, 4, {}, 20));
  EXPECT_NO_THROW(Sequence(10, random_p(10, 1), "successor", 4.0, 1, 0, 5, {}, 0));  // one chain: half is fine
}

// In a graph: blocks with a min_gap of half the groups are refused with what to set; left to itself
// (block: -1) the sequencer draws one chain instead, and says so in its `block` metric.
TEST(Sequencing, MarkovSequencerRefusesBlocksItCannotJoin) {
  TempDir dir;
  write_db(dir.path() / "db.h5", random_groups(20, 20));
  const ProcessResult bad = run_sequencing(dir, "block: 64, min_gap: 10");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("set min_gap to at most 9"), std::string::npos) << bad.err;
  ASSERT_EQ(run_sequencing(dir, "min_gap: 10").exit_code, 0);
  const auto seq = load<Sequence>(dir.path() / "out/sequence.h5", "sequence");
  ASSERT_TRUE(seq);
  EXPECT_EQ(seq->block(), 0);
  EXPECT_EQ(seq->min_gap(), 10);
}
