// The built-in Writer node, driven through the registry with a stand-in context.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "spillway/io/frame_path.hpp"
#include "spillway/executor.hpp"
#include "spillway/graph.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/observer.hpp"
#include "spillway/registry.hpp"
#include "spillway/value.hpp"
#include "fake_context.hpp"

namespace fs = std::filesystem;
using namespace spillway;

namespace {

using spillway::testing::FakeContext;

class WriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("spillway-writer-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  /// Builds a Writer from the registry and runs it once on `value`.
  FakeContext run(ValuePtr value, const std::string& path, std::optional<std::int64_t> frame = std::nullopt,
                  const std::string& format = "auto", bool cancelled = false) {
    FakeContext ctx;
    ctx.params_.set("path", path);
    ctx.params_.set("format", format);
    ctx.inputs["value"] = std::move(value);
    ctx.frame_number = frame;
    ctx.cancelled = cancelled;
    node_ = make_writer(ctx.params_);
    node_->compute(ctx);
    return ctx;
  }

  static std::unique_ptr<Node> make_writer(const Params& params) {
    const RegisteredNode* writer = Registry::instance().find("Writer");
    if (writer == nullptr) throw std::runtime_error("Writer is not registered");
    return writer->factory(params);
  }

  static std::string read_text(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::ostringstream out;
    out << in.rdbuf();
    return out.str();
  }

  /// Files in the test folder, recursively, as paths relative to it.
  std::vector<std::string> listing() const {
    std::vector<std::string> out;
    for (const auto& entry : fs::recursive_directory_iterator(dir_)) {
      if (entry.is_regular_file()) out.push_back(fs::relative(entry.path(), dir_).string());
    }
    std::sort(out.begin(), out.end());
    return out;
  }

  static std::shared_ptr<Table> small_table() {
    auto table = std::make_shared<Table>();
    table->add("name", std::vector<std::string>{"plain", "with, comma", "say \"hi\"", "two\nlines"});
    table->add("value", std::vector<double>{0.1, -2.0, 1e-300, 123456789.125});
    return table;
  }

  fs::path dir_;
  std::unique_ptr<Node> node_;
};

}  // namespace

TEST_F(WriterTest, SpecIsRegistered) {
  const RegisteredNode* writer = Registry::instance().find("Writer");
  ASSERT_NE(writer, nullptr);
  const NodeSpec& spec = writer->spec;
  EXPECT_EQ(spec.category, "io");
  EXPECT_EQ(spec.frames, FrameMode::Inherit);
  EXPECT_TRUE(spec.writes_files);
  EXPECT_TRUE(spec.disk_cache);
  ASSERT_EQ(spec.inputs.size(), 1u);
  EXPECT_EQ(spec.inputs[0].name, "value");
  EXPECT_EQ(spec.inputs[0].type, kAnyType);
  ASSERT_EQ(spec.outputs.size(), 1u);
  EXPECT_EQ(spec.outputs[0].name, "files");
  EXPECT_EQ(spec.outputs[0].type, "table");
  ASSERT_EQ(spec.params.size(), 4u);
  EXPECT_EQ(spec.params[0].name, "path");
  EXPECT_EQ(spec.params[0].type, ParamType::OutputPath);
  EXPECT_FALSE(spec.params[0].default_value.has_value());
  EXPECT_EQ(spec.params[1].name, "format");
  EXPECT_EQ(spec.params[1].type, ParamType::Enum);
  EXPECT_EQ(enum_choices(spec.params[1]), (std::vector<std::string>{"auto", "csv", "json", "h5", "ply", "obj", "vtp", "vdb", "png"}));
  ASSERT_TRUE(spec.params[1].default_value.has_value());
  EXPECT_EQ(std::get<std::string>(*spec.params[1].default_value), "auto");
  EXPECT_EQ(spec.params[2].name, "up_axis");
  EXPECT_EQ(enum_choices(spec.params[2]), (std::vector<std::string>{"z", "y"}));
  EXPECT_EQ(std::get<std::string>(*spec.params[2].default_value), "z");
  EXPECT_EQ(spec.params[3].name, "first_frame");
  EXPECT_EQ(std::get<std::int64_t>(*spec.params[3].default_value), 0);
}

TEST_F(WriterTest, CsvContentIsExact) {
  const fs::path file = dir_ / "sub" / "folder" / "table.csv";
  FakeContext ctx = run(small_table(), file.string());
  EXPECT_EQ(read_text(file),
            "name,value\n"
            "plain,0.1\n"
            "\"with, comma\",-2\n"
            "\"say \"\"hi\"\"\",1e-300\n"
            "\"two\nlines\",123456789.125\n");

  const auto files = std::dynamic_pointer_cast<const Table>(ctx.outputs.at("files"));
  ASSERT_TRUE(files);
  EXPECT_EQ(files->names(), (std::vector<std::string>{"path", "bytes", "checksum"}));
  ASSERT_EQ(files->rows(), 1u);
  EXPECT_EQ(std::get<std::vector<std::string>>(files->column("path")).at(0), file.string());
  EXPECT_EQ(std::get<std::vector<double>>(files->column("bytes")).at(0), static_cast<double>(fs::file_size(file)));
  EXPECT_EQ(std::get<std::vector<std::string>>(files->column("checksum")).at(0), file_checksum64(file));
  EXPECT_EQ(ctx.metrics.at("bytes_written"), static_cast<double>(fs::file_size(file)));
}

TEST_F(WriterTest, CsvDoublesRoundTrip) {
  const std::vector<double> values{1.0 / 3.0, 2.0 / 3.0, 1e308, -4.9406564584124654e-324, 0.30000000000000004};
  auto table = std::make_shared<Table>();
  table->add("v", values);
  const fs::path file = dir_ / "precise.csv";
  run(table, file.string());
  std::istringstream lines(read_text(file));
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "v");
  for (double expected : values) {
    ASSERT_TRUE(std::getline(lines, line));
    // from_chars, not stod: strtod reports ERANGE for the subnormal.
    double parsed = 0;
    std::from_chars(line.data(), line.data() + line.size(), parsed);
    EXPECT_EQ(parsed, expected) << line;
  }
}

TEST_F(WriterTest, JsonParsesBack) {
  const fs::path file = dir_ / "table.json";
  run(small_table(), file.string());
  const nlohmann::ordered_json parsed = nlohmann::ordered_json::parse(read_text(file));
  ASSERT_TRUE(parsed.is_object());
  std::vector<std::string> keys;
  for (const auto& item : parsed.items()) keys.push_back(item.key());
  EXPECT_EQ(keys, (std::vector<std::string>{"name", "value"}));
  EXPECT_EQ(parsed["name"].get<std::vector<std::string>>(),
            std::get<std::vector<std::string>>(small_table()->column("name")));
  EXPECT_EQ(parsed["value"].get<std::vector<double>>(), std::get<std::vector<double>>(small_table()->column("value")));
}

TEST_F(WriterTest, H5ReadsBackWithLoadValue) {
  const fs::path file = dir_ / "values.h5";
  std::vector<float> data{1, 2, 3, 4, 5, 6};
  run(std::make_shared<Array>(std::vector<std::size_t>{3, 2}, data), file.string());
  h5::File in = h5::File::open(file);
  ASSERT_EQ(in.attr_string("type"), "array");
  const auto array = std::dynamic_pointer_cast<const Array>(load_value(in.attr_string("type"), in));
  ASSERT_TRUE(array);
  EXPECT_EQ(array->shape(), (std::vector<std::size_t>{3, 2}));
  EXPECT_EQ(array->data(), data);
}

TEST_F(WriterTest, TableToHdf5AndExplicitFormat) {
  // An explicit format overrides the extension.
  const fs::path file = dir_ / "table.dat";
  run(small_table(), file.string(), std::nullopt, "h5");
  h5::File in = h5::File::open(file);
  const auto table = std::dynamic_pointer_cast<const Table>(load_value("table", in));
  ASSERT_TRUE(table);
  EXPECT_EQ(table->column("name"), small_table()->column("name"));

  const fs::path upper = dir_ / "UPPER.HDF5";
  run(std::make_shared<Scalar>(4.0), upper.string());
  h5::File in_upper = h5::File::open(upper);
  EXPECT_EQ(in_upper.attr_double("value"), 4.0);
}

TEST_F(WriterTest, FramePatterns) {
  const auto value = std::make_shared<Scalar>(1.0);
  run(value, (dir_ / "a.{frame:04d}.h5").string(), 12);
  run(value, (dir_ / "b.####.h5").string(), 12);
  run(value, (dir_ / "c.{frame}.h5").string(), 12);
  run(value, (dir_ / "d_{frame:02d}_##.h5").string(), 123);
  run(value, (dir_ / "e.###.h5").string(), -4);
  EXPECT_EQ(listing(), (std::vector<std::string>{"a.0012.h5", "b.0012.h5", "c.12.h5", "d_123_123.h5", "e.-04.h5"}));
}

TEST_F(WriterTest, FramePatternFunctions) {
  using io::expand_frame_pattern;
  using io::has_frame_pattern;
  EXPECT_EQ(expand_frame_pattern("out/mesh.####.ply", 12), "out/mesh.0012.ply");
  EXPECT_EQ(expand_frame_pattern("f{frame:06d}", 7), "f000007");
  EXPECT_EQ(expand_frame_pattern("f{frame}", 0), "f0");
  EXPECT_EQ(expand_frame_pattern("f####", 123456), "f123456");
  EXPECT_EQ(expand_frame_pattern("plain.csv", 3), "plain.csv");
  EXPECT_EQ(expand_frame_pattern("keep.####.{frame}", std::nullopt), "keep.####.{frame}");
  EXPECT_TRUE(has_frame_pattern("a.#.ply"));
  EXPECT_TRUE(has_frame_pattern("a.{frame:03d}.ply"));
  EXPECT_FALSE(has_frame_pattern("a.ply"));
  EXPECT_THROW(expand_frame_pattern("a.{frame:4d}.ply", 1), std::invalid_argument);
  EXPECT_THROW(expand_frame_pattern("a.{frame:04x}.ply", 1), std::invalid_argument);
  EXPECT_THROW(expand_frame_pattern("a.{frame.ply", 1), std::invalid_argument);
}

TEST_F(WriterTest, PerFrameInputWithoutPatternIsAnError) {
  try {
    run(std::make_shared<Scalar>(1.0), (dir_ / "same.h5").string(), 3);
    FAIL() << "writing a per-frame input to one file succeeded";
  } catch (const NodeError& e) {
    EXPECT_NE(e.hint.find("{frame:04d}"), std::string::npos) << e.hint;
  }
  EXPECT_TRUE(listing().empty());
}

TEST_F(WriterTest, PatternWithoutFrameIsAnError) {
  EXPECT_THROW(run(std::make_shared<Scalar>(1.0), (dir_ / "x.####.h5").string()), NodeError);
  EXPECT_THROW(run(std::make_shared<Scalar>(1.0), (dir_ / "x.{frame:4d}.h5").string(), 1), NodeError);
}

TEST_F(WriterTest, UnknownExtensionIsAnError) {
  try {
    run(small_table(), (dir_ / "table.xlsx").string());
    FAIL() << "writing an unknown format succeeded";
  } catch (const NodeError& e) {
    const std::string message = std::string(e.what()) + " " + e.hint;
    EXPECT_NE(message.find(".xlsx"), std::string::npos) << message;
    EXPECT_NE(message.find(".csv"), std::string::npos) << message;
    EXPECT_NE(message.find(".h5"), std::string::npos) << message;
  }
  EXPECT_THROW(run(small_table(), (dir_ / "no_extension").string()), NodeError);
  EXPECT_TRUE(listing().empty());
}

TEST_F(WriterTest, NonTableToCsvOrJsonIsAnError) {
  try {
    run(std::make_shared<Vector>(std::vector<double>{1, 2}), (dir_ / "v.csv").string());
    FAIL() << "writing a vector to CSV succeeded";
  } catch (const NodeError& e) {
    EXPECT_NE(e.hint.find(".h5"), std::string::npos) << e.hint;
  }
  EXPECT_THROW(run(std::make_shared<Scalar>(1.0), (dir_ / "s.json").string()), NodeError);
  EXPECT_TRUE(listing().empty());
}

// Non-finite values never reach the Writer: the executor refuses them at the output of the node that
// made them, and nothing is written (Engine.NonFiniteValueIsRejectedWhereItIsMadeNamingTheNode).

TEST_F(WriterTest, CancelledWriteLeavesNothing) {
  for (const char* name : {"table.csv", "table.json", "table.h5"}) {
    const fs::path file = dir_ / "out" / name;
    EXPECT_THROW(run(small_table(), file.string(), std::nullopt, "auto", /*cancelled=*/true), Cancelled) << name;
    EXPECT_FALSE(fs::exists(file)) << name;
  }
  for (const std::string& f : listing()) EXPECT_EQ(f.find(".tmp-"), std::string::npos) << f;
  EXPECT_TRUE(listing().empty());
}

TEST_F(WriterTest, CancelledRewriteKeepsThePreviousFile) {
  const fs::path file = dir_ / "table.csv";
  run(small_table(), file.string());
  const std::string before = read_text(file);
  auto other = std::make_shared<Table>();
  other->add("x", std::vector<double>{1});
  EXPECT_THROW(run(other, file.string(), std::nullopt, "auto", true), Cancelled);
  EXPECT_EQ(read_text(file), before);
  EXPECT_EQ(listing(), std::vector<std::string>{"table.csv"});
}

TEST_F(WriterTest, UnwritableFolderIsANodeError) {
  const fs::path blocker = dir_ / "blocker";
  std::ofstream(blocker) << "a file where a folder should be";
  EXPECT_THROW(run(small_table(), (blocker / "table.csv").string()), NodeError);
  EXPECT_EQ(listing(), std::vector<std::string>{"blocker"});
}

TEST_F(WriterTest, CachedOutputsValidUntilEditedOrDeleted) {
  const fs::path file = dir_ / "table.csv";
  FakeContext ctx = run(small_table(), file.string());
  EXPECT_TRUE(node_->cached_outputs_valid(ctx.outputs));

  // A fresh instance, as on a later run that hits the cache.
  Params params;
  params.set("path", file.string());
  const auto fresh = make_writer(params);
  EXPECT_TRUE(fresh->cached_outputs_valid(ctx.outputs));

  // Same size, one byte different: only the checksum can tell.
  std::string text = read_text(file);
  text[0] = text[0] == 'n' ? 'N' : 'n';
  std::ofstream(file, std::ios::binary | std::ios::trunc) << text;
  EXPECT_FALSE(fresh->cached_outputs_valid(ctx.outputs));

  run(small_table(), file.string());
  FakeContext rewritten = run(small_table(), file.string());
  EXPECT_TRUE(node_->cached_outputs_valid(rewritten.outputs));
  std::ofstream(file, std::ios::binary | std::ios::app) << "extra";
  EXPECT_FALSE(node_->cached_outputs_valid(rewritten.outputs));

  fs::remove(file);
  EXPECT_FALSE(node_->cached_outputs_valid(rewritten.outputs));
  EXPECT_FALSE(node_->cached_outputs_valid({}));
  EXPECT_FALSE(node_->cached_outputs_valid({{"files", std::make_shared<Scalar>(1.0)}}));
}

TEST_F(WriterTest, CachedOutputsValidForHdf5PerFrame) {
  FakeContext ctx = run(std::make_shared<Scalar>(2.0), (dir_ / "s.{frame:03d}.h5").string(), 5);
  EXPECT_TRUE(fs::exists(dir_ / "s.005.h5"));
  EXPECT_TRUE(node_->cached_outputs_valid(ctx.outputs));
  fs::remove(dir_ / "s.005.h5");
  EXPECT_FALSE(node_->cached_outputs_valid(ctx.outputs));
}

TEST_F(WriterTest, MissingInputIsANodeError) {
  EXPECT_THROW(run(nullptr, (dir_ / "x.h5").string()), NodeError);
}

// A caller's own RunObserver (RunOptions::observer) is told of every item, as the report's own
// observer is: the same outcomes, and on a rerun the cache hits.
namespace {
class CountingObserver final : public spillway::RunObserver {
 public:
  void item_planned(std::size_t, std::optional<std::int64_t>, spillway::ItemOutcome) override { ++planned; }
  void item_finished(const spillway::ItemEvent& e) override {
    std::lock_guard lock(mutex);
    ++finished[e.outcome];
  }
  std::mutex mutex;
  int planned = 0;
  std::map<spillway::ItemOutcome, int> finished;
};
}  // namespace

TEST_F(WriterTest, ACallersObserverSeesEveryItem) {
  const auto graph = spillway::parse_graph(
      "spillway: 1\nnodes:\n"
      "  block:\n    type: Emitter\n    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}\n"
      "  write:\n    type: Writer\n    inputs: {value: block.emitters}\n    params: {path: out/emitters.csv}\n"
      "outputs: [write]\n",
      dir_ / "g.yaml", spillway::Registry::instance());
  spillway::RunOptions options;
  options.cache_dir = dir_ / "cache";
  CountingObserver first;
  options.observer = &first;
  const auto report = spillway::run(graph, options);
  EXPECT_EQ(first.planned, 2);
  EXPECT_EQ(first.finished[spillway::ItemOutcome::Ran], 2);
  for (const auto& node : report.nodes) EXPECT_EQ(node.ran, 1) << node.name;
  EXPECT_TRUE(fs::exists(dir_ / "out/emitters.csv"));

  CountingObserver second;
  options.observer = &second;
  spillway::run(graph, options);
  EXPECT_EQ(second.finished[spillway::ItemOutcome::Ran], 0);
  EXPECT_EQ(second.finished[spillway::ItemOutcome::DiskHit] + second.finished[spillway::ItemOutcome::Elided], 2);
}
