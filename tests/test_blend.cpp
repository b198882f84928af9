// Blend (nodes/database/blend.hpp): straight-line trajectories make the blend
// checkable exactly: before the capture A's positions, after the window B's
// (translated), in between the linear or smoothstep mix; the partner group is
// the one of least matching cost; the smooth weight keeps the velocity continuous
// at the window's ends where the linear one jumps; the errors; and one run of
// the real program: two databases from .h5 files, blended, sequenced, assembled.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "spillway/database/blend.hpp"
#include "spillway/database/group_db.hpp"
#include "spillway/h5.hpp"
#include "spillway/value.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using namespace spillway::database;
using spillway::testing::ProcessResult;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

using Vec = std::array<double, 3>;

/// Capture positions, uniform in a 0.1 x 0.2 x 0.2 box around 0.
std::vector<Vec> random_points(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(-0.05, 0.05), u(-0.1, 0.1);
  std::vector<Vec> out(n);
  for (auto& p : out) p = {ux(rng), u(rng), u(rng)};
  return out;
}

/// A group on straight lines: particle i at at[i] + v * (r - capture_row) in row r.
Group line_group(const std::vector<Vec>& at, Vec v, std::size_t rows, std::size_t capture_row, std::int64_t first_frame,
                 std::uint64_t id_base) {
  const std::size_t n = at.size();
  Group g;
  g.first_frame = first_frame;
  g.capture_frame = first_frame + static_cast<std::int64_t>(capture_row);
  for (std::size_t i = 0; i < n; ++i) g.ids.push_back(id_base + i);
  g.trajectory.resize(rows * n * 3);
  g.alive.assign(rows * n, 1);
  g.velocity_at_capture.assign(3 * n, 0.0f);
  for (std::size_t i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) g.velocity_at_capture[3 * i + a] = static_cast<float>(v[a] * 30.0);
    for (std::size_t r = 0; r < rows; ++r) {
      const double t = static_cast<double>(r) - static_cast<double>(capture_row);
      for (int a = 0; a < 3; ++a) g.trajectory[3 * (r * n + i) + a] = static_cast<float>(at[i][a] + v[a] * t);
    }
  }
  return g;
}

/// A database whose 0.1 x 0.2 x 0.2 m box is centred at `centre`, positions offsets from `origin`.
std::shared_ptr<GroupDB> make_db(Vec origin, Vec centre, std::vector<Group> groups, double fps = 30.0,
                                 Vec half = {0.05, 0.1, 0.1}) {
  return std::make_shared<GroupDB>(origin, Vec{centre[0] - half[0], centre[1] - half[1], centre[2] - half[2]},
                                   Vec{centre[0] + half[0], centre[1] + half[1], centre[2] + half[2]}, fps, "test",
                                   std::move(groups));
}

Vec at(const Group& g, std::size_t row, std::size_t k) {
  const float* x = g.position(row, k);
  return {x[0], x[1], x[2]};
}

double dist(const Vec& a, const Vec& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

/// A: one group of 20 particles along +x, captured at row 10 of 30 (first frame 5).
/// B: two groups along +y; group 1 holds A's capture points in reverse order, moved by
/// up to 2 mm, group 0 random points. B's box is elsewhere, and B's origin is off its
/// box centre (as GroupDB's rounding to 1/1024 m leaves it), so the translation is tested.
struct Scene {
  std::vector<Vec> pa, pb1;
  Vec va{0.04, 0.0, 0.0}, vb{0.0, 0.03, 0.01};
  Vec origin_a{1.0, 2.0, 3.0}, centre_a{1.0, 2.0, 3.0};
  Vec origin_b{5.0004, 4.9997, 5.0002}, centre_b{5.0, 5.0, 5.0};
  std::shared_ptr<GroupDB> a, b;
  Scene() {
    pa = random_points(20, 1);
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> jitter(-0.001, 0.001);
    for (std::size_t i = 0; i < pa.size(); ++i) {
      Vec p = pa[pa.size() - 1 - i];
      for (int k = 0; k < 3; ++k) p[k] += jitter(rng);
      pb1.push_back(p);
    }
    // B's points are given relative to B's box centre; stored as offsets from origin_b.
    auto offsets = [&](std::vector<Vec> pts) {
      for (auto& p : pts)
        for (int k = 0; k < 3; ++k) p[k] += centre_b[k] - origin_b[k];
      return pts;
    };
    a = make_db(origin_a, centre_a, {line_group(pa, va, 30, 10, 5, 100)});
    b = make_db(origin_b, centre_b,
                {line_group(offsets(random_points(20, 2)), vb, 40, 15, 0, 500), line_group(offsets(pb1), vb, 40, 15, 7, 600)});
  }
  /// B's particle i of group 1, translated into A's frame, at time t from the capture.
  Vec b_at(std::size_t i, double t) const {
    return {pb1[i][0] + vb[0] * t, pb1[i][1] + vb[1] * t, pb1[i][2] + vb[2] * t};
  }
  Vec a_at(std::size_t i, double t) const {
    return {pa[i][0] + va[0] * t, pa[i][1] + va[1] * t, pa[i][2] + va[2] * t};
  }
};

/// `a_dies_after`: A's particles are removed that many rows after the capture (alive 0 after, the
/// position held, as GroupDB stores it); the window extrapolates A's line, so the blend is the same.
void check_exact_blend(BlendWeight weight, int a_dies_after = -1) {
  Scene s;
  if (a_dies_after >= 0) {
    Group g = s.a->groups()[0];
    const std::size_t n = g.size(), last = 10 + static_cast<std::size_t>(a_dies_after);
    for (std::size_t r = last + 1; r < g.frames(); ++r) {
      for (std::size_t k = 0; k < n; ++k) {
        g.alive[r * n + k] = 0;
        for (int i = 0; i < 3; ++i) g.trajectory[3 * (r * n + k) + i] = g.trajectory[3 * (last * n + k) + i];
      }
    }
    s.a = make_db(s.origin_a, s.centre_a, {g});
  }
  BlendOptions o;
  o.window = 8;
  o.weight = weight;
  o.path = BlendPath::Lerp;  // the paper's blend, checked exactly
  BlendStats stats;
  const auto out = blend_databases(*s.a, *s.b, o, &stats);
  ASSERT_EQ(out->groups().size(), 1u);
  ASSERT_EQ(stats.partner.size(), 1u);
  EXPECT_EQ(stats.partner[0], 1);  // the near-copy, not the random group
  EXPECT_EQ(stats.matched_groups, 1u);
  EXPECT_EQ(stats.matched_particles, 20u);
  EXPECT_EQ(stats.unmatched_particles, 0u);
  EXPECT_LT(stats.cost[0], 20 * 3 * 1e-6 + 1e-9);
  const Group& g = out->groups()[0];
  const Group& ga = s.a->groups()[0];
  EXPECT_EQ(g.ids, ga.ids);
  EXPECT_EQ(g.capture_frame, ga.capture_frame);
  EXPECT_EQ(g.first_frame, ga.first_frame);
  EXPECT_EQ(out->origin(), s.a->origin());
  EXPECT_EQ(out->box_lower(), s.a->box_lower());
  EXPECT_EQ(out->fps(), 30.0);
  // Rows: A's 10 before the capture, then B's 25 from its capture on: 35.
  ASSERT_EQ(g.frames(), 35u);
  for (std::size_t i = 0; i < 20; ++i) {
    const std::size_t partner = 19 - i;  // group 1 is A's points reversed
    for (std::size_t r = 0; r < g.frames(); ++r) {
      const double t = static_cast<double>(r) - 10.0;
      EXPECT_TRUE(g.is_alive(r, i));
      const Vec x = at(g, r, i);
      if (t <= 0) {
        EXPECT_EQ(x, at(ga, r, i)) << "row " << r;  // A's, bit for bit
        continue;
      }
      const Vec xb = s.b_at(partner, t), xa = s.a_at(i, t);
      Vec expect = xb;
      if (t < o.window) {
        const double u = t / o.window;
        const double w = weight == BlendWeight::Linear ? u : u * u * (3 - 2 * u);
        for (int k = 0; k < 3; ++k) expect[k] = (1 - w) * xa[k] + w * xb[k];
      }
      EXPECT_LT(dist(x, expect), 2e-6) << "particle " << i << " row " << r;
    }
  }
}

TEST(Blend, StraightLinesLinearWeightExactly) { check_exact_blend(BlendWeight::Linear); }
TEST(Blend, StraightLinesSmoothWeightExactly) { check_exact_blend(BlendWeight::Smooth); }
TEST(Blend, AParticlesRemovedInTheWindowGoOnAtTheirLastVelocity) {
  check_exact_blend(BlendWeight::Linear, 2);
  check_exact_blend(BlendWeight::Smooth, 1);
}

TEST(Blend, SmoothWeightKeepsTheVelocityContinuousLinearJumps) {
  const Scene s;
  const int window = 20;
  const auto run = [&](BlendWeight w) {
    BlendOptions o;
    o.window = window;
    o.weight = w;
    o.path = BlendPath::Lerp;
    return blend_databases(*s.a, *s.b, o);
  };
  const auto lin = run(BlendWeight::Linear), smo = run(BlendWeight::Smooth);
  // Outside the window the second difference is 0 (straight lines); at the window's
  // start it is w(1/W) |d(1)| with d = B - A: linear 1/W, smoothstep 3/W^2 - 2/W^3.
  double d1 = 0.0, dw = 0.0;  // max |B - A| one frame after the capture, and one frame before the window's end
  for (std::size_t i = 0; i < 20; ++i) {
    d1 = std::max(d1, dist(s.b_at(19 - i, 1), s.a_at(i, 1)));
    dw = std::max(dw, dist(s.b_at(19 - i, window - 1), s.a_at(i, window - 1)));
  }
  const double u = 1.0 / window, su = u * u * (3 - 2 * u);
  const AccelerationSpike sl = measure_acceleration_spike(*lin, window);
  const AccelerationSpike ss = measure_acceleration_spike(*smo, window);
  EXPECT_NEAR(sl.start, u * d1, 1e-5);
  EXPECT_NEAR(ss.start, su * d1, 1e-5);
  EXPECT_NEAR(sl.end, u * dw, 1e-5);   // 1 - w((W-1)/W) = 1/W
  EXPECT_NEAR(ss.end, su * dw, 1e-5);  // smoothstep is symmetric
  EXPECT_LT(ss.start, sl.start / 5);
  EXPECT_LT(ss.end, sl.end / 5);
  // The velocity jump: (x(c+1) - x(c)) - (x(c) - x(c-1)) -> 0 as the window grows for smoothstep (O(1/W^2)).
  const auto jump = [&](int w, BlendWeight kind) {
    BlendOptions o;
    o.window = w;
    o.weight = kind;
    o.path = BlendPath::Lerp;
    return measure_acceleration_spike(*blend_databases(*s.a, *s.b, o), w).start;
  };
  EXPECT_LT(jump(40, BlendWeight::Smooth) / jump(10, BlendWeight::Smooth), 0.08);  // ~ 1/16
  EXPECT_GT(jump(40, BlendWeight::Linear) / jump(10, BlendWeight::Linear), 0.2);   // ~ 1/4
}

TEST(Blend, SpikeRatioOverANoisyBaseline) {
  // Trajectories with a known wobble: every second difference elsewhere is 2 * 0.001 m.
  std::vector<Vec> p = random_points(30, 3);
  Group ga = line_group(p, {0.04, 0, 0}, 40, 20, 0, 1), gb = line_group(p, {0.04, 0.02, 0}, 40, 20, 0, 100);
  for (Group* g : {&ga, &gb}) {
    for (std::size_t r = 0; r < 40; ++r)
      for (std::size_t k = 0; k < 30; ++k) g->trajectory[3 * (r * 30 + k) + 2] += (r % 2 ? 0.0005f : -0.0005f);
  }
  const auto a = make_db({0, 0, 0}, {0, 0, 0}, {ga}), b = make_db({0, 0, 0}, {0, 0, 0}, {gb});
  BlendOptions o;
  o.window = 10;
  o.weight = BlendWeight::Linear;
  o.path = BlendPath::Lerp;
  BlendStats lin, smo;
  blend_databases(*a, *b, o, &lin);
  o.weight = BlendWeight::Smooth;
  blend_databases(*a, *b, o, &smo);
  EXPECT_NEAR(lin.spike.baseline, 0.002, 1e-6);
  EXPECT_NEAR(smo.spike.baseline, 0.002, 1e-6);
  EXPECT_GT(lin.spike.start_ratio, smo.spike.start_ratio);
  EXPECT_GT(lin.spike.end_ratio, smo.spike.end_ratio);
  EXPECT_TRUE(std::isfinite(lin.spike.start_ratio));
}

// B's water flows around a ball that lies in the blend window; A's runs straight on through where the
// ball is. The paper's blend (lerp) follows A's path into the ball; path offset follows B's around it.
TEST(Blend, OffsetPathKeepsBlendedWaterOutOfBsSolids) {
  const Vec ball{0.12, 0.0, 0.0};
  const double radius = 0.04, particle_radius = 0.01;
  std::vector<Vec> p = random_points(60, 5);
  for (auto& q : p) q[1] *= 0.3;  // a narrow stream, straight at the ball
  const std::size_t rows = 40, capture = 10;
  const Vec v{0.02, 0.0, 0.0};
  Group ga = line_group(p, v, rows, capture, 0, 1), gb = line_group(p, v, rows, capture, 0, 1000);
  // B: every position pushed out of the ball to at least radius + particle_radius from its centre.
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t k = 0; k < p.size(); ++k) {
      float* x = &gb.trajectory[3 * (r * p.size() + k)];
      Vec d{x[0] - ball[0], x[1] - ball[1], x[2] - ball[2]};
      const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      const double need = radius + particle_radius;
      if (len < need) {
        if (len < 1e-9) d = {0.0, 1.0, 0.0};
        const double scale = need / std::max(len, 1e-9);
        for (int a = 0; a < 3; ++a) x[a] = static_cast<float>(ball[a] + d[a] * (len < 1e-9 ? need : scale));
      }
    }
  }
  const auto a = make_db({0, 0, 0}, {0, 0, 0}, {ga}), b = make_db({0, 0, 0}, {0, 0, 0}, {gb});
  const auto deepest = [&](BlendPath path) {
    BlendOptions o;
    o.window = 10;
    o.path = path;
    const auto out = blend_databases(*a, *b, o);
    double worst = -1.0;
    const Group& g = out->groups()[0];
    for (std::size_t r = 0; r < g.frames(); ++r)
      for (std::size_t k = 0; k < g.size(); ++k) worst = std::max(worst, radius - dist(at(g, r, k), ball));
    return worst;  // how deep the deepest blended particle is inside the ball
  };
  EXPECT_GT(deepest(BlendPath::Lerp), 0.5 * particle_radius);  // the defect: A's path through the ball
  EXPECT_LE(deepest(BlendPath::Offset), 0.5 * particle_radius);
}

TEST(Blend, UnequalGroupSizes) {
  const std::vector<Vec> p = random_points(10, 4);
  const std::vector<Vec> first6(p.begin(), p.begin() + 6);
  // A larger than B: the 6 matched (partners 0..5, zero cost) switch to B; the other 4 keep A.
  {
    const auto a = make_db({0, 0, 0}, {0, 0, 0}, {line_group(p, {0.04, 0, 0}, 20, 5, 0, 1)});
    const auto b = make_db({0, 0, 0}, {0, 0, 0}, {line_group(first6, {0, 0.04, 0}, 30, 5, 0, 100)});
    BlendOptions o;
    o.window = 4;
    BlendStats stats;
    const auto out = blend_databases(*a, *b, o, &stats);
    EXPECT_EQ(stats.matched_particles, 6u);
    EXPECT_EQ(stats.unmatched_particles, 4u);
    EXPECT_NEAR(stats.cost[0], 0.0, 1e-12);
    const Group& g = out->groups()[0];
    const Group& ga = a->groups()[0];
    const Group& gb = b->groups()[0];
    ASSERT_EQ(g.size(), 10u);
    ASSERT_EQ(g.frames(), 30u);  // 5 + (30 - 5)
    for (std::size_t r = 0; r < 30; ++r) {
      for (std::size_t k = 0; k < 10; ++k) {
        if (k >= 6) {  // unmatched: A's trajectory, then held and not alive after A's 20 rows
          EXPECT_EQ(at(g, r, k), at(ga, std::min<std::size_t>(r, 19), k));
          EXPECT_EQ(g.is_alive(r, k), r < 20);
        } else if (r >= 9) {
          EXPECT_LT(dist(at(g, r, k), at(gb, r, k)), 1e-6);
          EXPECT_TRUE(g.is_alive(r, k));
        }
      }
    }
  }
  // B larger than A: every A particle is matched; B's extra particles are not used.
  {
    const auto a = make_db({0, 0, 0}, {0, 0, 0}, {line_group(first6, {0.04, 0, 0}, 20, 5, 0, 1)});
    const auto b = make_db({0, 0, 0}, {0, 0, 0}, {line_group(p, {0, 0.04, 0}, 30, 5, 0, 100)});
    BlendStats stats;
    const auto out = blend_databases(*a, *b, BlendOptions{}, &stats);
    EXPECT_EQ(stats.matched_particles, 6u);
    EXPECT_EQ(stats.unmatched_particles, 0u);
    EXPECT_EQ(out->groups()[0].size(), 6u);
    EXPECT_NEAR(stats.cost[0], 0.0, 1e-12);
  }
}

TEST(Blend, EveryGroupOfAGetsItsMostSimilarGroupOfB) {
  // A's groups are B's groups 2, 0, 1 moved slightly: the partners are 2, 0, 1.
  std::vector<std::vector<Vec>> pts = {random_points(15, 11), random_points(15, 12), random_points(15, 13)};
  std::vector<Group> ga, gb;
  const int order[3] = {2, 0, 1};
  for (int g = 0; g < 3; ++g) {
    gb.push_back(line_group(pts[g], {0.04, 0, 0}, 20, 10, 3 * g, 100 * g));
    auto moved = pts[order[g]];
    for (auto& q : moved) q[1] += 0.002;
    ga.push_back(line_group(moved, {0.04, 0, 0}, 20, 10, 3 * g, 1000 + 100 * g));
  }
  const auto a = make_db({0, 0, 0}, {0, 0, 0}, ga), b = make_db({0, 0, 0}, {0, 0, 0}, gb);
  BlendStats stats;
  const auto out = blend_databases(*a, *b, BlendOptions{}, &stats);
  EXPECT_EQ(stats.partner, (std::vector<std::int64_t>{2, 0, 1}));
  for (double c : stats.cost) EXPECT_NEAR(c, 15 * 0.002 * 0.002, 1e-8);
  EXPECT_EQ(stats.matched_groups, 3u);
  EXPECT_EQ(out->groups().size(), 3u);
}

std::string error_of(const GroupDB& a, const GroupDB& b, BlendOptions o = {}) {
  try {
    blend_databases(a, b, o);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Blend, ClearErrors) {
  const Scene s;
  const auto g = s.a->groups();
  EXPECT_EQ(error_of(*s.a, *make_db({0, 0, 0}, {0, 0, 0}, g, 25.0)),
            "the databases have different frame rates: a is 30 fps, b is 25 fps");
  EXPECT_EQ(error_of(*s.a, *make_db({0, 0, 0}, {0, 0, 0}, g, 30.0, {0.05, 0.1, 0.15})),
            "the capture boxes have different sizes: a's is 0.1 x 0.2 x 0.2 m, b's is 0.1 x 0.2 x 0.3 m");
  // Within 1e-6 relative is the same size.
  EXPECT_EQ(error_of(*s.a, *make_db({0, 0, 0}, {0, 0, 0}, g, 30.0, {0.05, 0.1, 0.1 * (1 + 1e-8)})), "(no error)");
  EXPECT_EQ(error_of(*s.a, *make_db({0, 0, 0}, {0, 0, 0}, {})), "database b is empty (no groups)");
  EXPECT_EQ(error_of(*make_db({0, 0, 0}, {0, 0, 0}, {}), *s.b), "database a is empty (no groups)");
  BlendOptions o;
  o.window = 0;
  EXPECT_EQ(error_of(*s.a, *s.b, o), "the blend window must be at least 1 frame, not 0");
}

void write_db(const fs::path& file, const GroupDB& db) {
  auto f = spillway::h5::File::create(file);
  db.save(f);
  f.close();
}

template <class T>
std::shared_ptr<const T> load(const fs::path& file, const std::string& type) {
  const auto f = spillway::h5::File::open(file);
  return std::dynamic_pointer_cast<const T>(spillway::load_value(type, f));
}

std::string graph(const std::string& blend_params) {
  return "spillway: 1\nframes: 0:5\nnodes:\n"
         "  a:\n    type: GroupDB\n    params: {file: a.h5}\n"
         "  b:\n    type: GroupDB\n    params: {file: b.h5}\n"
         "  blend:\n    type: Blend\n    inputs: {a: a.db, b: b.db}\n    params: {" + blend_params + "}\n"
         "  similarity:\n    type: Similarity\n    inputs: {db: blend.db}\n"
         "  sequence:\n    type: MarkovSequencer\n    inputs: {db: blend.db, similarity: similarity.similarity}\n"
         "    params: {mode: successor, seed: 3}\n"
         "  frames:\n    type: FrameAssembly\n    inputs: {db: blend.db, sequence: sequence.sequence}\n"
         "  write_db:\n    type: Writer\n    inputs: {value: blend.db}\n    params: {path: out/blended.h5}\n"
         "  write_frames:\n    type: Writer\n    inputs: {value: frames.particles}\n    params: {path: \"out/f.{frame:04d}.ply\"}\n"
         "outputs: [write_db, write_frames]\n";
}

TEST(Blend, EndToEndFromFilesThroughTheSequencer) {
  TempDir dir;
  std::vector<Group> ga, gb;
  for (int g = 0; g < 4; ++g) ga.push_back(line_group(random_points(25, 20 + g), {-0.04, 0, 0}, 30, 12, 3 * g, 1000 * g));
  for (int g = 0; g < 3; ++g) gb.push_back(line_group(random_points(30, 40 + g), {-0.04, 0.01, 0}, 36, 6, 3 * g, 1000 * g));
  write_db(dir.path() / "a.h5", *make_db({0.07, 0.5, 0.0}, {0.07, 0.5, 0.0}, ga));
  write_db(dir.path() / "b.h5", *make_db({0.95, 0.0, 0.0}, {0.95, 0.0, 0.0}, gb));
  write_text(dir.path() / "g.yaml", graph("window: 6, weight: linear"));
  ProcessResult r = run_spillway({"run", "g.yaml", "--cache", "off", "--report", "report.json"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto blended = load<GroupDB>(dir.path() / "out/blended.h5", "group_db");
  ASSERT_TRUE(blended);
  ASSERT_EQ(blended->groups().size(), 4u);
  for (int g = 0; g < 4; ++g) {
    EXPECT_EQ(blended->groups()[g].ids, ga[g].ids);
    EXPECT_EQ(blended->groups()[g].frames(), 12u + 30u);  // A's rows up to the capture, then B's from its capture
  }
  for (int f = 0; f <= 5; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "out/f.%04d.ply", f);
    EXPECT_TRUE(fs::exists(dir.path() / name)) << name;
  }
  const std::string report = spillway::testing::read_text(dir.path() / "report.json");
  EXPECT_NE(report.find("\"matched_groups\""), std::string::npos);
  EXPECT_NE(report.find("\"spike_ratio_start\""), std::string::npos);
  // The errors reach the user with the node's name.
  write_db(dir.path() / "b.h5", *make_db({0.95, 0.0, 0.0}, {0.95, 0.0, 0.0}, gb, 24.0));
  r = run_spillway({"run", "g.yaml", "--cache", "off"}, dir.path(), false);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("blend"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a is 30 fps, b is 24 fps"), std::string::npos) << r.err;
}

}  // namespace
