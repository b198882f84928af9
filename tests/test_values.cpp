// Core value types through real HDF5 files, hashing and checksums.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/value.hpp"

namespace fs = std::filesystem;
using namespace spillway;

namespace {

/// A fresh folder per test, removed afterwards, so tests never see each other's files.
class ValuesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("spillway-values-" + std::to_string(::getpid()) + "-" + info->test_suite_name() + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  /// Saves `value` into a file's root group and loads it back by type name.
  ValuePtr round_trip(const Value& value, const std::string& name = "value.h5") {
    const fs::path file = dir_ / name;
    {
      h5::File out = h5::File::create(file);
      value.save(out);
      out.close();
    }
    h5::File in = h5::File::open(file);
    EXPECT_EQ(in.attr_string("type"), value.type_name());
    return load_value(value.type_name(), in);
  }

  fs::path dir_;
};

std::string hash_of(const Value& value) {
  Hasher hasher;
  value.hash(hasher);
  return hasher.hex();
}

Table sample_table() {
  Table table;
  table.add("x", std::vector<double>{1.5, -2.0, 1e300});
  table.add("name", std::vector<std::string>{"a", "b, with comma", "ünïcödé"});
  return table;
}

}  // namespace

// ---- Round trips through files on disk

TEST_F(ValuesTest, ScalarRoundTrip) {
  const auto loaded = std::dynamic_pointer_cast<const Scalar>(round_trip(Scalar(-3.25)));
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->value, -3.25);
}

TEST_F(ValuesTest, VectorRoundTrip) {
  const std::vector<double> values{0.0, 1.0 / 3.0, -1e-310, std::numeric_limits<double>::max()};
  const auto loaded = std::dynamic_pointer_cast<const Vector>(round_trip(Vector(values)));
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->values, values);
}

TEST_F(ValuesTest, EmptyVectorRoundTrip) {
  const auto loaded = std::dynamic_pointer_cast<const Vector>(round_trip(Vector({})));
  ASSERT_TRUE(loaded);
  EXPECT_TRUE(loaded->values.empty());
}

TEST_F(ValuesTest, ArrayRoundTripKeepsShape) {
  std::vector<float> data(2 * 3 * 4);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<float>(i) * 0.5f - 3.0f;
  const Array array({2, 3, 4}, data);
  const auto loaded = std::dynamic_pointer_cast<const Array>(round_trip(array));
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->shape(), (std::vector<std::size_t>{2, 3, 4}));
  EXPECT_EQ(loaded->data(), data);
  EXPECT_EQ(hash_of(*loaded), hash_of(array));
}

TEST_F(ValuesTest, ArrayRoundTripRankZeroAndEmpty) {
  const auto scalar_like = std::dynamic_pointer_cast<const Array>(round_trip(Array({}, {7.0f}), "rank0.h5"));
  ASSERT_TRUE(scalar_like);
  EXPECT_TRUE(scalar_like->shape().empty());
  EXPECT_EQ(scalar_like->data(), std::vector<float>{7.0f});

  const auto empty = std::dynamic_pointer_cast<const Array>(round_trip(Array({0, 3}, {}), "empty.h5"));
  ASSERT_TRUE(empty);
  EXPECT_EQ(empty->shape(), (std::vector<std::size_t>{0, 3}));
  EXPECT_EQ(empty->size(), 0u);
}

TEST_F(ValuesTest, TableRoundTripKeepsColumnOrderAndKinds) {
  Table table = sample_table();
  // Names HDF5 could not use as link names directly.
  table.add("a/b", std::vector<double>{1, 2, 3});
  table.add(".", std::vector<std::string>{"", "", "x"});
  table.add("100%", std::vector<double>{0, 0, 0});
  const auto loaded = std::dynamic_pointer_cast<const Table>(round_trip(table));
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->names(), table.names());
  EXPECT_EQ(loaded->rows(), 3u);
  for (const std::string& name : table.names()) EXPECT_EQ(loaded->column(name), table.column(name)) << name;
  EXPECT_EQ(hash_of(*loaded), hash_of(table));
}

TEST_F(ValuesTest, EmptyTableRoundTrip) {
  const auto loaded = std::dynamic_pointer_cast<const Table>(round_trip(Table()));
  ASSERT_TRUE(loaded);
  EXPECT_EQ(loaded->rows(), 0u);
  EXPECT_TRUE(loaded->names().empty());

  Table no_rows;
  no_rows.add("a", std::vector<double>{}).add("b", std::vector<std::string>{});
  const auto loaded_no_rows = std::dynamic_pointer_cast<const Table>(round_trip(no_rows, "no_rows.h5"));
  ASSERT_TRUE(loaded_no_rows);
  EXPECT_EQ(loaded_no_rows->names(), no_rows.names());
  EXPECT_TRUE(std::holds_alternative<std::vector<std::string>>(loaded_no_rows->column("b")));
}

TEST_F(ValuesTest, ValuesNestInSubgroups) {
  const fs::path file = dir_ / "nested.h5";
  {
    h5::File out = h5::File::create(file);
    h5::Group a = out.create_group("a");
    Scalar(1.0).save(a);
    h5::Group b = out.create_group("outputs/b");
    Vector({1, 2}).save(b);
    out.close();
  }
  h5::File in = h5::File::open(file);
  EXPECT_EQ(in.children(), (std::vector<std::string>{"a", "outputs"}));
  EXPECT_TRUE(in.has("outputs/b"));
  EXPECT_FALSE(in.has("outputs/c"));
  EXPECT_FALSE(in.has("missing/c"));
  const auto b = std::dynamic_pointer_cast<const Vector>(load_value("vector", in.open_group("outputs/b")));
  ASSERT_TRUE(b);
  EXPECT_EQ(b->values, (std::vector<double>{1, 2}));
  EXPECT_EQ(in.open_group("outputs/b").where(), file.string() + ":/outputs/b");
}

// ---- The h5 layer directly

TEST_F(ValuesTest, GroupDatasetsAndAttributes) {
  const fs::path file = dir_ / "raw.h5";
  {
    h5::File out = h5::File::create(file);
    out.write("i32", std::vector<std::int32_t>{-1, 2, 3});
    out.write("u8", std::vector<std::uint8_t>{0, 255});
    out.write("u64", std::vector<std::uint64_t>{std::numeric_limits<std::uint64_t>::max()});
    out.write("grid", std::vector<std::int64_t>{1, 2, 3, 4, 5, 6}, {2, 3});
    out.write_strings("words", {"", "two words", "ß"});
    out.set_attr("count", std::int64_t{42});
    out.set_attr("ratio", 0.25);
    out.set_attr("note", std::string("first"));
    out.set_attr("note", std::string("replaced"));
    EXPECT_THROW(out.write("bad", std::vector<float>{1, 2, 3}, {2, 2}), std::invalid_argument);
    EXPECT_THROW(out.write_strings("nul", {std::string("a\0b", 3)}), std::invalid_argument);
    out.close();
  }
  const h5::File in = h5::File::open(file);
  EXPECT_EQ(in.read<std::int32_t>("i32"), (std::vector<std::int32_t>{-1, 2, 3}));
  // HDF5 converts on read where it can.
  EXPECT_EQ(in.read<double>("i32"), (std::vector<double>{-1, 2, 3}));
  EXPECT_EQ(in.read<std::uint8_t>("u8"), (std::vector<std::uint8_t>{0, 255}));
  EXPECT_EQ(in.read<std::uint64_t>("u64").at(0), std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(in.shape("grid"), (std::vector<std::size_t>{2, 3}));
  std::vector<std::int64_t> grid(6);
  in.read_into<std::int64_t>("grid", grid);
  EXPECT_EQ(grid, (std::vector<std::int64_t>{1, 2, 3, 4, 5, 6}));
  std::vector<std::int64_t> too_small(5);
  EXPECT_THROW(in.read_into<std::int64_t>("grid", too_small), h5::Error);
  EXPECT_EQ(in.read_strings("words"), (std::vector<std::string>{"", "two words", "ß"}));
  EXPECT_EQ(in.attr_int("count"), 42);
  EXPECT_EQ(in.attr_double("ratio"), 0.25);
  EXPECT_EQ(in.attr_string("note"), "replaced");
  EXPECT_FALSE(in.has_attr("absent"));
  EXPECT_THROW(in.attr_int("absent"), h5::Error);
  EXPECT_THROW(in.read<float>("absent"), h5::Error);
  EXPECT_THROW(in.read_strings("i32"), h5::Error);
  EXPECT_THROW(in.open_group("absent"), h5::Error);
}

TEST_F(ValuesTest, MovedFileClosesOnce) {
  const fs::path file = dir_ / "moved.h5";
  h5::File a = h5::File::create(file);
  a.set_attr("x", std::int64_t{1});
  h5::File b = std::move(a);
  h5::File c;
  c = std::move(b);
  c.close();
  h5::File in = h5::File::open(file);
  EXPECT_EQ(in.attr_int("x"), 1);
}

TEST_F(ValuesTest, ErrorsNameTheFile) {
  const fs::path missing = dir_ / "missing.h5";
  try {
    h5::File::open(missing);
    FAIL() << "opening a missing file succeeded";
  } catch (const h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
  }
  const fs::path text = dir_ / "text.h5";
  std::ofstream(text) << "not an HDF5 file\n";
  try {
    h5::File::open(text);
    FAIL() << "opening a text file succeeded";
  } catch (const h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find(text.string()), std::string::npos) << e.what();
  }
}

TEST_F(ValuesTest, FailuresInAnyThreadPrintNothing) {
  // HDF5's error printer is per thread; a worker thread's failure must not spray stderr.
  ::testing::internal::CaptureStderr();
  std::thread worker([&] { EXPECT_THROW(h5::File::open(dir_ / "missing.h5"), h5::Error); });
  worker.join();
  const fs::path text = dir_ / "text.h5";
  std::ofstream(text) << "not HDF5";
  std::thread other([&] { EXPECT_THROW(h5::File::open(text), h5::Error); });
  other.join();
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

TEST_F(ValuesTest, ConcurrentFilesFromManyThreads) {
  std::vector<std::thread> threads;
  std::vector<int> ok(8, 0);
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      std::vector<float> data(10000, static_cast<float>(t));
      const Array array({100, 100}, data);
      const fs::path file = dir_ / ("thread" + std::to_string(t) + ".h5");
      for (int repeat = 0; repeat < 5; ++repeat) {
        {
          h5::File out = h5::File::create(file);
          array.save(out);
          out.close();
        }
        h5::File in = h5::File::open(file);
        const auto loaded = std::dynamic_pointer_cast<const Array>(load_value("array", in));
        if (!loaded || loaded->data() != data) return;
      }
      ok[static_cast<std::size_t>(t)] = 1;
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(ok, std::vector<int>(8, 1));
}

TEST_F(ValuesTest, TruncatedFileThrows) {
  const fs::path file = dir_ / "truncated.h5";
  {
    std::vector<float> data(100000, 1.0f);
    h5::File out = h5::File::create(file);
    Array({data.size()}, data).save(out);
    out.close();
  }
  fs::resize_file(file, fs::file_size(file) / 2);
  EXPECT_THROW(
      {
        h5::File in = h5::File::open(file);
        load_value("array", in);
      },
      h5::Error);
}

TEST_F(ValuesTest, UnknownOrMismatchedTypeThrows) {
  const fs::path file = dir_ / "scalar.h5";
  {
    h5::File out = h5::File::create(file);
    Scalar(1.0).save(out);
    out.close();
  }
  h5::File in = h5::File::open(file);
  EXPECT_THROW(load_value("no-such-type", in), std::runtime_error);
  // A stored scalar asked for as a vector is a corrupt entry, not a crash.
  EXPECT_THROW(load_value("vector", in), h5::Error);
}

// ---- Registry

TEST(TypeRegistryTest, CoreTypesAreRegistered) {
  auto& registry = TypeRegistry::instance();
  for (const char* name : {"scalar", "vector", "array", "table"}) {
    ASSERT_NE(registry.find(name), nullptr) << name;
    EXPECT_FALSE(registry.find(name)->doc.empty());
  }
  EXPECT_EQ(registry.find(kAnyType), nullptr);
  EXPECT_EQ(registry.find("nonsense"), nullptr);
  const auto names = registry.names();
  EXPECT_TRUE(std::is_sorted(names.begin(), names.end()));
}

TEST(TypeRegistryTest, FirstRegistrationWins) {
  auto& registry = TypeRegistry::instance();
  EXPECT_FALSE(registry.add({"scalar", "impostor", [](const h5::Group&) -> ValuePtr { return nullptr; }}));
  EXPECT_EQ(registry.find("scalar")->doc, "One double.");
  EXPECT_FALSE(registry.add({kAnyType, "wildcard", [](const h5::Group&) -> ValuePtr { return nullptr; }}));
}

// ---- Hashing

TEST(HashTest, EqualValuesHashEqual) {
  EXPECT_EQ(hash_of(Scalar(1.0)), hash_of(Scalar(1.0)));
  EXPECT_EQ(hash_of(Vector({1, 2, 3})), hash_of(Vector({1, 2, 3})));
  EXPECT_EQ(hash_of(Array({2, 2}, {1, 2, 3, 4})), hash_of(Array({2, 2}, {1, 2, 3, 4})));
  EXPECT_EQ(hash_of(sample_table()), hash_of(sample_table()));
  EXPECT_EQ(hash_of(Scalar(0.0)).size(), 32u);
}

TEST(HashTest, DifferentValuesHashDifferent) {
  EXPECT_NE(hash_of(Scalar(1.0)), hash_of(Scalar(1.0000000000000002)));
  EXPECT_NE(hash_of(Vector({1, 2, 3})), hash_of(Vector({1, 2})));
  // Same numbers, different type or shape.
  EXPECT_NE(hash_of(Scalar(1.0)), hash_of(Vector({1.0})));
  EXPECT_NE(hash_of(Array({2, 2}, {1, 2, 3, 4})), hash_of(Array({4}, {1, 2, 3, 4})));
  EXPECT_NE(hash_of(Array({2, 2}, {1, 2, 3, 4})), hash_of(Array({1, 4}, {1, 2, 3, 4})));

  Table renamed;
  renamed.add("y", std::vector<double>{1.5, -2.0, 1e300});
  renamed.add("name", std::vector<std::string>{"a", "b, with comma", "ünïcödé"});
  EXPECT_NE(hash_of(sample_table()), hash_of(renamed));

  Table as_strings;
  as_strings.add("x", std::vector<std::string>{"1"});
  Table as_doubles;
  as_doubles.add("x", std::vector<double>{1});
  EXPECT_NE(hash_of(as_strings), hash_of(as_doubles));
}

TEST(HashTest, LargeArraysHashEveryElement) {
  std::vector<float> data(100000, 1.0f);
  const std::string before = hash_of(Array({data.size()}, data));
  data[99999] = 2.0f;  // past the first hashing chunk
  EXPECT_NE(hash_of(Array({data.size()}, data)), before);
}

TEST(HashTest, FieldsAreLengthPrefixed) {
  Hasher ab_c;
  ab_c.str("ab").str("c");
  Hasher a_bc;
  a_bc.str("a").str("bc");
  EXPECT_NE(ab_c.hex(), a_bc.hex());

  Hasher empty_then_x;
  empty_then_x.str("").str("x");
  Hasher x_then_empty;
  x_then_empty.str("x").str("");
  EXPECT_NE(empty_then_x.hex(), x_then_empty.hex());

  // A u64 is not the same field as 8 bytes that spell it.
  Hasher as_number;
  as_number.u64(0x0102030405060708ull);
  const unsigned char spelled[8] = {8, 7, 6, 5, 4, 3, 2, 1};
  Hasher as_bytes;
  as_bytes.bytes(spelled, sizeof spelled);
  EXPECT_NE(as_number.hex(), as_bytes.hex());
}

TEST(HashTest, NegativeZeroAndNaNsNormalised) {
  Hasher plus_zero;
  plus_zero.f64(0.0);
  Hasher minus_zero;
  minus_zero.f64(-0.0);
  EXPECT_EQ(plus_zero.hex(), minus_zero.hex());

  Hasher quiet;
  quiet.f64(std::numeric_limits<double>::quiet_NaN());
  Hasher negative_payload;
  negative_payload.f64(-std::nan("123"));
  EXPECT_EQ(quiet.hex(), negative_payload.hex());

  EXPECT_EQ(hash_of(Vector({-0.0, std::nan("7")})), hash_of(Vector({0.0, std::nan("")})));
  EXPECT_EQ(hash_of(Array({1}, {-0.0f})), hash_of(Array({1}, {0.0f})));
  EXPECT_NE(plus_zero.hex(), quiet.hex());
}

TEST(HashTest, HexIsStableAcrossCalls) {
  Hasher h;
  h.str("spillway").i64(-1).f64(2.5);
  const std::string first = h.hex();
  EXPECT_EQ(h.hex(), first);
  EXPECT_EQ(first.find_first_not_of("0123456789abcdef"), std::string::npos);
}

TEST(ChecksumTest, Checksum64Format) {
  const std::string text = "hello";
  const std::string sum = checksum64(std::as_bytes(std::span(text.data(), text.size())));
  EXPECT_EQ(sum.size(), 16u);
  EXPECT_EQ(sum.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_NE(sum, checksum64({}));
}

TEST_F(ValuesTest, FileChecksumChangesWithOneByte) {
  const fs::path file = dir_ / "bytes.bin";
  // Larger than the 4 MiB read buffer, so the chunked path is exercised.
  std::string content(5 * 1024 * 1024 + 17, 'a');
  for (std::size_t i = 0; i < content.size(); i += 997) content[i] = static_cast<char>('a' + i % 26);
  { std::ofstream(file, std::ios::binary) << content; }
  const std::string before = file_checksum64(file);
  EXPECT_EQ(before, checksum64(std::as_bytes(std::span(content.data(), content.size()))));
  const std::string hash_before = file_hash128(file);
  EXPECT_EQ(hash_before.size(), 32u);

  {
    std::fstream edit(file, std::ios::in | std::ios::out | std::ios::binary);
    edit.seekp(static_cast<std::streamoff>(content.size() - 3));
    edit.put('#');
  }
  EXPECT_NE(file_checksum64(file), before);
  EXPECT_NE(file_hash128(file), hash_before);
}

TEST_F(ValuesTest, FileChecksumOfMissingFileNamesIt) {
  const fs::path file = dir_ / "nope.bin";
  try {
    file_checksum64(file);
    FAIL() << "checksum of a missing file succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
  }
  EXPECT_THROW(file_hash128(file), std::runtime_error);
  EXPECT_THROW(file_checksum64(dir_), std::runtime_error);  // a folder is not a file
}

// ---- Non-finite detection

TEST(NonFiniteTest, FindsFirstNonFinite) {
  EXPECT_FALSE(Scalar(1.0).find_non_finite());
  EXPECT_EQ(Scalar(std::nan("")).find_non_finite(), "value is NaN");
  EXPECT_EQ(Vector({1, 2, -INFINITY, NAN}).find_non_finite(), "element 2 is -inf");
  EXPECT_FALSE(Vector({}).find_non_finite());

  std::vector<float> data(6, 0.0f);
  data[4] = INFINITY;
  EXPECT_EQ(Array({2, 3}, data).find_non_finite(), "element 4 [1,1] is +inf");
  EXPECT_FALSE(Array({2, 3}, std::vector<float>(6, 1.0f)).find_non_finite());

  Table table;
  table.add("label", std::vector<std::string>{"nan", "inf"});
  table.add("ok", std::vector<double>{1, 2});
  EXPECT_FALSE(table.find_non_finite());
  table.add("bad", std::vector<double>{0, NAN});
  EXPECT_EQ(table.find_non_finite(), "column 'bad' row 1 is NaN");
}

// ---- Validation and summaries

TEST(TableTest, AddValidates) {
  Table table;
  table.add("a", std::vector<double>{1, 2});
  EXPECT_THROW(table.add("a", std::vector<double>{3, 4}), std::invalid_argument);
  EXPECT_THROW(table.add("b", std::vector<double>{1}), std::invalid_argument);
  EXPECT_THROW(table.add("c", std::vector<std::string>{"x", "y", "z"}), std::invalid_argument);
  EXPECT_THROW(table.add("", std::vector<double>{1, 2}), std::invalid_argument);
  table.add("d", std::vector<std::string>{"x", "y"});
  EXPECT_EQ(table.names(), (std::vector<std::string>{"a", "d"}));
  EXPECT_EQ(table.rows(), 2u);
  EXPECT_THROW(table.column("missing"), std::out_of_range);
  EXPECT_GE(table.bytes(), 2 * sizeof(double));
}

TEST(ArrayTest, ShapeMustMatchData) {
  EXPECT_THROW(Array({2, 3}, std::vector<float>(5)), std::invalid_argument);
  EXPECT_THROW(Array({}, std::vector<float>{}), std::invalid_argument);
  EXPECT_NO_THROW(Array({2, 0}, std::vector<float>{}));
  const std::size_t huge = std::size_t{1} << 40;
  EXPECT_THROW(Array({huge, huge}, std::vector<float>{}), std::invalid_argument);
  EXPECT_EQ(Array({2, 3}, std::vector<float>(6)).bytes(), 6 * sizeof(float));
}

TEST(SummaryTest, OneLineEach) {
  EXPECT_EQ(Scalar(2.5).summary(), "scalar 2.5");
  EXPECT_EQ(Vector({1, 2, 3}).summary(), "vector float64[3]");
  EXPECT_EQ(Array({1000, 3}, std::vector<float>(3000)).summary(), "array float32[1000,3]");
  EXPECT_EQ(sample_table().summary(), "table 3 rows x 2 columns (x, name)");
}
