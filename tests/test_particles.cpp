// The particle-frame value type: construction checks, HDF5 round trips, precision far from the origin.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"

namespace fs = std::filesystem;
using namespace spillway;

namespace {

class ParticlesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("spillway-particles-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  std::shared_ptr<const Particles> round_trip(const Particles& value, const std::string& name = "p.h5") {
    const fs::path file = dir_ / name;
    {
      h5::File out = h5::File::create(file);
      value.save(out);
      out.close();
    }
    h5::File in = h5::File::open(file);
    EXPECT_EQ(in.attr_string("type"), "particles");
    return std::dynamic_pointer_cast<const Particles>(load_value("particles", in));
  }

  fs::path dir_;
};

std::string hash_of(const Value& value) {
  Hasher hasher;
  value.hash(hasher);
  return hasher.hex();
}

ParticleFields sample_fields(std::size_t n, bool density, bool weight) {
  ParticleFields f;
  f.origin = {1.5, -2.0, 100.25};
  f.time = 0.125;
  for (std::size_t i = 0; i < n; ++i) {
    f.ids.push_back(1000 + 7 * i);
    for (int k = 0; k < 3; ++k) {
      f.positions.push_back(0.01f * static_cast<float>(i) + static_cast<float>(k));
      f.velocities.push_back(-0.5f * static_cast<float>(k) + 0.001f * static_cast<float>(i));
    }
  }
  if (density) f.density = std::vector<float>(n, 1000.0f);
  if (weight) {
    f.weight = std::vector<float>(n);
    for (std::size_t i = 0; i < n; ++i) (*f.weight)[i] = static_cast<float>(i) / static_cast<float>(n);
  }
  return f;
}

void expect_same(const Particles& a, const Particles& b) {
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(a.origin(), b.origin());
  EXPECT_EQ(a.time(), b.time());
  EXPECT_TRUE(std::equal(a.ids().begin(), a.ids().end(), b.ids().begin(), b.ids().end()));
  EXPECT_TRUE(std::equal(a.positions().begin(), a.positions().end(), b.positions().begin(), b.positions().end()));
  EXPECT_TRUE(std::equal(a.velocities().begin(), a.velocities().end(), b.velocities().begin(), b.velocities().end()));
  EXPECT_EQ(a.has_density(), b.has_density());
  EXPECT_EQ(a.has_weight(), b.has_weight());
  EXPECT_TRUE(std::equal(a.density().begin(), a.density().end(), b.density().begin(), b.density().end()));
  EXPECT_TRUE(std::equal(a.weight().begin(), a.weight().end(), b.weight().begin(), b.weight().end()));
  EXPECT_EQ(hash_of(a), hash_of(b));
}

}  // namespace

TEST(ParticlesType, IsRegisteredWithTheCoreTypes) {
  const TypeInfo* info = TypeRegistry::instance().find("particles");
  ASSERT_NE(info, nullptr);
  EXPECT_FALSE(info->doc.empty());
}

TEST(ParticlesType, ColumnsAreMovedInNotCopied) {
  ParticleFields f = sample_fields(100, true, true);
  const float* positions = f.positions.data();
  const std::uint64_t* ids = f.ids.data();
  const float* density = f.density->data();
  const Particles p(std::move(f));
  EXPECT_EQ(p.positions().data(), positions);
  EXPECT_EQ(p.ids().data(), ids);
  EXPECT_EQ(p.density().data(), density);
  EXPECT_EQ(p.bytes(), 100 * (8 + 12 + 12 + 4 + 4));
}

TEST(ParticlesType, Accessors) {
  const Particles p(sample_fields(3, false, false));
  EXPECT_EQ(p.size(), 3u);
  EXPECT_FALSE(p.has_density());
  EXPECT_TRUE(p.density().empty());
  EXPECT_EQ(p.positions().size(), 9u);
  const auto x = p.absolute_position(2);
  EXPECT_DOUBLE_EQ(x[0], 1.5 + static_cast<double>(0.02f));
  EXPECT_DOUBLE_EQ(x[2], 100.25 + static_cast<double>(0.02f + 2.0f));
  EXPECT_EQ(p.velocity(1)[1], -0.5f + 0.001f);
  EXPECT_NE(p.summary().find("particles 3"), std::string::npos) << p.summary();
}

TEST(ParticlesType, SizeMismatchesNameTheColumn) {
  const auto expect_message = [](ParticleFields f, const std::string& part) {
    try {
      Particles p(std::move(f));
      ADD_FAILURE() << "accepted fields that should fail with '" << part << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  ParticleFields f = sample_fields(4, true, true);
  f.positions.pop_back();
  expect_message(std::move(f), "positions has 11 values, expected 12");
  f = sample_fields(4, true, true);
  f.velocities.push_back(0.0f);
  expect_message(std::move(f), "velocities has 13 values, expected 12");
  f = sample_fields(4, true, true);
  f.density->pop_back();
  expect_message(std::move(f), "density has 3 values, expected 4");
  f = sample_fields(4, true, true);
  f.weight->push_back(1.0f);
  expect_message(std::move(f), "weight has 5 values, expected 4");
  f = sample_fields(4, false, false);
  f.ids.pop_back();
  expect_message(std::move(f), "positions has 12 values, expected 9");
}

TEST(ParticlesType, DuplicateIdsAreRefused) {
  ParticleFields f = sample_fields(5, false, false);
  f.ids = {9, 3, 7, 3, 1};
  try {
    Particles p(std::move(f));
    FAIL() << "duplicate ids accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("duplicate id 3 (particles 1 and 3)"), std::string::npos) << e.what();
  }
  // Unsorted but unique is fine.
  f = sample_fields(5, false, false);
  f.ids = {9, 3, 7, 4, 1};
  EXPECT_NO_THROW(Particles(std::move(f)));
}

// Ids in a few increasing runs (FrameAssembly's at a closed loop's wrap and at the standing water's
// cross-fade) are checked by merging the runs, not sorting them: a duplicate between two runs is still
// refused and named as the sort names it, and so is one among many runs, which are still sorted.
TEST(ParticlesType, DuplicateIdsAcrossIncreasingRunsAreRefused) {
  const auto expect_refused = [](std::vector<std::uint64_t> ids, const std::string& part) {
    ParticleFields f = sample_fields(ids.size(), false, false);
    f.ids = std::move(ids);
    try {
      Particles p(std::move(f));
      ADD_FAILURE() << "duplicate accepted; expected '" << part << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  const auto accepted = [](std::vector<std::uint64_t> ids) {
    ParticleFields f = sample_fields(ids.size(), false, false);
    f.ids = std::move(ids);
    return Particles(std::move(f)).size();
  };
  // Two runs that interleave: the odd ids, then the even ones.
  std::vector<std::uint64_t> two;
  for (std::uint64_t i = 0; i < 600; ++i) two.push_back(2 * i + 1);
  for (std::uint64_t i = 0; i < 600; ++i) two.push_back(2 * i);
  EXPECT_EQ(accepted(two), 1200u);
  auto dup = two;
  dup[900] = 601;  // in place of 600, so the second run still increases; 601 is particle 300
  expect_refused(dup, "duplicate id 601 (particles 300 and 900)");
  // Eight runs (the most that are merged), run r holding 8 i + r.
  std::vector<std::uint64_t> eight;
  for (std::uint64_t r = 0; r < 8; ++r)
    for (std::uint64_t i = 0; i < 100; ++i) eight.push_back(8 * i + r);
  EXPECT_EQ(accepted(eight), 800u);
  dup = eight;
  dup[540] = 322;  // run 5's 325 becomes run 2's 322 (particle 240): run 5 still increases
  expect_refused(dup, "duplicate id 322 (particles 240 and 540)");
  // Many runs (falling ids): sorted.
  std::vector<std::uint64_t> falling;
  for (std::uint64_t i = 0; i < 1000; ++i) falling.push_back(5000 - 3 * i);
  EXPECT_EQ(accepted(falling), 1000u);
  dup = falling;
  dup[5] = falling[700];
  expect_refused(dup, "duplicate id " + std::to_string(falling[700]) + " (particles 5 and 700)");
}

TEST(ParticlesType, NonFiniteNumbersAreFoundAndNamed) {
  EXPECT_EQ(Particles(sample_fields(4, true, true)).find_non_finite(), std::nullopt);

  ParticleFields f = sample_fields(4, true, true);
  f.positions[3 * 2 + 1] = std::numeric_limits<float>::quiet_NaN();
  auto bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(*bad, "position of particle 2 (id 1014) y is NaN");

  f = sample_fields(4, true, true);
  f.velocities[3 * 3 + 2] = -std::numeric_limits<float>::infinity();
  bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(*bad, "velocity of particle 3 (id 1021) z is -inf");

  f = sample_fields(4, true, true);
  (*f.density)[0] = std::numeric_limits<float>::infinity();
  bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(*bad, "density of particle 0 (id 1000) is +inf");

  f = sample_fields(4, true, true);
  (*f.weight)[1] = std::numeric_limits<float>::quiet_NaN();
  bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(*bad, "weight of particle 1 (id 1007) is NaN");

  // Many particles (the check runs in blocks of 16 floats): every place of a block, the tail after the
  // last whole block, and the first of two bad values is the one named.
  for (std::size_t at : {0u, 15u, 16u, 47u, 160u, 299u}) {
    f = sample_fields(100, true, true);
    f.positions[at] = std::numeric_limits<float>::infinity();
    if (at + 20 < f.positions.size()) f.positions[at + 20] = std::numeric_limits<float>::quiet_NaN();
    bad = Particles(std::move(f)).find_non_finite();
    ASSERT_TRUE(bad) << at;
    const std::string axis(1, "xyz"[at % 3]);
    EXPECT_EQ(bad->rfind("position of particle " + std::to_string(at / 3) + " ", 0), 0u) << *bad;
    EXPECT_NE(bad->find(") " + axis + " is +inf"), std::string::npos) << *bad;
  }
  f = sample_fields(100, true, true);
  (*f.density)[99] = std::numeric_limits<float>::quiet_NaN();  // the last value, past 6 whole blocks
  bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->rfind("density of particle 99 ", 0), 0u) << *bad;

  f = sample_fields(4, false, false);
  f.origin[0] = std::nan("");
  bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(*bad, "origin x is NaN");

  f = sample_fields(4, false, false);
  f.time = std::numeric_limits<double>::infinity();
  bad = Particles(std::move(f)).find_non_finite();
  ASSERT_TRUE(bad);
  EXPECT_EQ(*bad, "time is +inf");
}

TEST_F(ParticlesTest, RoundTripThroughHdf5) {
  for (int variant = 0; variant < 4; ++variant) {
    const Particles p(sample_fields(257, variant & 1, variant & 2));
    const auto loaded = round_trip(p, "v" + std::to_string(variant) + ".h5");
    ASSERT_TRUE(loaded) << variant;
    expect_same(p, *loaded);
  }
}

TEST_F(ParticlesTest, HdfLayoutIsTheDocumentedOne) {
  const Particles p(sample_fields(5, true, false));
  const fs::path file = dir_ / "layout.h5";
  {
    h5::File out = h5::File::create(file);
    p.save(out);
    out.close();
  }
  h5::File in = h5::File::open(file);
  EXPECT_EQ(in.shape("ids"), std::vector<std::size_t>{5});
  EXPECT_EQ(in.shape("positions"), (std::vector<std::size_t>{5, 3}));
  EXPECT_EQ(in.shape("velocities"), (std::vector<std::size_t>{5, 3}));
  EXPECT_EQ(in.shape("density"), std::vector<std::size_t>{5});
  EXPECT_FALSE(in.has("weight"));
  EXPECT_EQ(in.read<double>("origin"), (std::vector<double>{1.5, -2.0, 100.25}));
  EXPECT_EQ(in.attr_double("time"), 0.125);
  EXPECT_EQ(in.read<std::uint64_t>("ids")[4], 1028u);
}

TEST_F(ParticlesTest, EmptyFrameRoundTrips) {
  ParticleFields f;
  f.time = 2.0;
  f.density = std::vector<float>{};
  const Particles p(std::move(f));
  const auto loaded = round_trip(p);
  ASSERT_TRUE(loaded);
  EXPECT_TRUE(loaded->empty());
  EXPECT_TRUE(loaded->has_density());
  EXPECT_FALSE(loaded->has_weight());
  expect_same(p, *loaded);
}

TEST_F(ParticlesTest, CorruptFilesAreHdf5Errors) {
  const fs::path file = dir_ / "corrupt.h5";
  {
    h5::File out = h5::File::create(file);
    out.set_attr("type", std::string("particles"));
    out.set_attr("time", 0.0);
    const std::vector<double> origin{0, 0, 0};
    out.write("origin", std::span<const double>(origin));
    const std::vector<std::uint64_t> ids{1, 1};
    out.write("ids", std::span<const std::uint64_t>(ids));
    const std::vector<float> xyz(6, 0.0f);
    out.write("positions", std::span<const float>(xyz), {2, 3});
    out.write("velocities", std::span<const float>(xyz), {2, 3});
    out.close();
  }
  h5::File in = h5::File::open(file);
  try {
    load_value("particles", in);
    FAIL() << "duplicate ids loaded";
  } catch (const h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find("duplicate id 1"), std::string::npos) << e.what();
  }
}

TEST_F(ParticlesTest, FarFromTheOriginKeepsSubMillimetrePrecision) {
  // A 10 m block of water 1e5 m away: float32 absolute coordinates would step by
  // ~8 mm there; float offsets from a double origin keep micrometres.
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  const std::array<double, 3> far{1.0e5, -2.5e5, 1.0e5};
  std::vector<std::array<double, 3>> truth;
  ParticlesBuilder builder;
  for (std::uint64_t id = 0; id < 1000; ++id) {
    const std::array<double, 3> x{far[0] + u(rng), far[1] + u(rng), far[2] + u(rng)};
    truth.push_back(x);
    builder.add(id, x, {1.0, 0.0, -1.0});
  }
  builder.time(3.0);
  const Particles p = std::move(builder).build();
  EXPECT_NEAR(p.origin()[0], far[0] + 5.0, 5.0);
  const auto loaded = round_trip(p);
  ASSERT_TRUE(loaded);
  double worst = 0.0;
  double worst_float32 = 0.0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const auto x = loaded->absolute_position(i);
    for (int k = 0; k < 3; ++k) {
      worst = std::max(worst, std::fabs(x[k] - truth[i][k]));
      worst_float32 =
          std::max(worst_float32, std::fabs(static_cast<double>(static_cast<float>(truth[i][k])) - truth[i][k]));
    }
  }
  EXPECT_LT(worst, 1e-6);          // 5 m offsets in float32: ~0.5 micrometre
  EXPECT_GT(worst_float32, 1e-3);  // what absolute float32 would have cost
  EXPECT_EQ(loaded->time(), 3.0);
}

TEST(ParticlesBuilderTest, OriginAndOptionalColumns) {
  ParticlesBuilder b;
  b.origin({10.0, 20.0, 30.0});
  b.add(1, {11.0, 20.0, 30.0}, {0, 0, 0}, 999.0f, 0.5f);
  b.add(2, {10.0, 21.0, 29.0}, {0, 1, 0}, 1001.0f, 1.0f);
  const Particles p = std::move(b).build();
  EXPECT_EQ(p.origin(), (std::array<double, 3>{10.0, 20.0, 30.0}));
  EXPECT_EQ(p.positions()[0], 1.0f);
  EXPECT_EQ(p.positions()[5], -1.0f);
  EXPECT_EQ(p.density()[1], 1001.0f);
  EXPECT_EQ(p.weight()[0], 0.5f);

  ParticlesBuilder partial;
  partial.add(1, {0, 0, 0}, {0, 0, 0}, 1000.0f);
  partial.add(2, {0, 0, 1}, {0, 0, 0});
  EXPECT_THROW(std::move(partial).build(), std::invalid_argument);

  ParticlesBuilder duplicate;
  duplicate.add(5, {0, 0, 0}, {0, 0, 0}).add(5, {1, 0, 0}, {0, 0, 0});
  EXPECT_THROW(std::move(duplicate).build(), std::invalid_argument);
}

TEST(ParticlesHash, DependsOnEveryColumn) {
  const std::string base = hash_of(Particles(sample_fields(10, true, true)));
  EXPECT_EQ(base, hash_of(Particles(sample_fields(10, true, true))));
  ParticleFields f = sample_fields(10, true, true);
  f.ids[3] = 1;
  EXPECT_NE(base, hash_of(Particles(std::move(f))));
  f = sample_fields(10, true, true);
  f.origin[2] += 1e-9;
  EXPECT_NE(base, hash_of(Particles(std::move(f))));
  f = sample_fields(10, true, true);
  f.time = 0.5;
  EXPECT_NE(base, hash_of(Particles(std::move(f))));
  f = sample_fields(10, true, true);
  (*f.weight)[9] = 0.25f;
  EXPECT_NE(base, hash_of(Particles(std::move(f))));
  EXPECT_NE(base, hash_of(Particles(sample_fields(10, true, false))));
  // Absent and empty optional columns differ.
  ParticleFields a;
  ParticleFields b;
  b.weight = std::vector<float>{};
  EXPECT_NE(hash_of(Particles(std::move(a))), hash_of(Particles(std::move(b))));
}
