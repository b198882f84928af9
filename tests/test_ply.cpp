// Particles to binary PLY: the file is parsed back here, header and body, and compared.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "spillway/io/ply.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"
#include "fake_context.hpp"

namespace fs = std::filesystem;
using namespace spillway;

namespace {

/// A parsed PLY file of one vertex element: property names and types, and the
/// vertices as doubles (every PLY scalar type converts to double exactly here).
struct Ply {
  std::vector<std::string> comments;
  std::vector<std::pair<std::string, std::string>> properties;  // (type, name)
  std::size_t count = 0;
  std::vector<std::map<std::string, double>> vertices;

  std::string type_of(const std::string& name) const {
    for (const auto& [type, n] : properties)
      if (n == name) return type;
    return "";
  }
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& p : properties) out.push_back(p.second);
    return out;
  }
};

template <class T>
T read_le(const std::string& bytes, std::size_t& at) {
  using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
  Bits bits = 0;
  for (std::size_t b = 0; b < sizeof(T); ++b)
    bits |= static_cast<Bits>(static_cast<unsigned char>(bytes.at(at + b))) << (8 * b);
  at += sizeof(T);
  return std::bit_cast<T>(bits);
}

Ply parse_ply(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream all;
  all << in.rdbuf();
  const std::string bytes = all.str();
  const std::string end = "end_header\n";
  const std::size_t header_end = bytes.find(end);
  if (header_end == std::string::npos) throw std::runtime_error("no end_header");
  std::istringstream header(bytes.substr(0, header_end));
  Ply ply;
  std::string line;
  std::getline(header, line);
  if (line != "ply") throw std::runtime_error("not a PLY file: " + line);
  std::getline(header, line);
  if (line != "format binary_little_endian 1.0") throw std::runtime_error("unexpected format: " + line);
  while (std::getline(header, line)) {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "comment") {
      ply.comments.push_back(line.substr(8));
    } else if (keyword == "element") {
      std::string name;
      words >> name >> ply.count;
      if (name != "vertex") throw std::runtime_error("unexpected element " + name);
    } else if (keyword == "property") {
      std::string type, name;
      words >> type >> name;
      ply.properties.emplace_back(type, name);
    } else {
      throw std::runtime_error("unexpected header line: " + line);
    }
  }
  std::size_t at = header_end + end.size();
  for (std::size_t v = 0; v < ply.count; ++v) {
    std::map<std::string, double> vertex;
    for (const auto& [type, name] : ply.properties) {
      if (type == "float") {
        vertex[name] = read_le<float>(bytes, at);
      } else if (type == "double") {
        vertex[name] = read_le<double>(bytes, at);
      } else if (type == "uint") {
        vertex[name] = read_le<std::uint32_t>(bytes, at);
      } else {
        throw std::runtime_error("unexpected property type " + type);
      }
    }
    ply.vertices.push_back(std::move(vertex));
  }
  if (at != bytes.size()) throw std::runtime_error("trailing bytes after the last vertex");
  return ply;
}

class PlyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("spillway-ply-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }
  fs::path dir_;
};

Particles small_frame(std::array<double, 3> origin, std::uint64_t first_id, bool density, bool weight) {
  ParticleFields f;
  f.origin = origin;
  f.time = 1.5;
  for (std::uint64_t i = 0; i < 5; ++i) {
    f.ids.push_back(first_id + 3 * i);
    f.positions.insert(f.positions.end(), {0.25f * static_cast<float>(i), -0.5f, 1.0f / 3.0f});
    f.velocities.insert(f.velocities.end(), {1.0f, -2.0f * static_cast<float>(i), 0.125f});
  }
  if (density) f.density = std::vector<float>{998.0f, 999.5f, 1000.0f, 1001.25f, 1002.0f};
  if (weight) f.weight = std::vector<float>{0.0f, 0.25f, 0.5f, 0.75f, 1.0f};
  return Particles(std::move(f));
}

void expect_vertices_match(const Ply& ply, const Particles& p) {
  ASSERT_EQ(ply.count, p.size());
  const bool as_double = ply.type_of("x") == "double";
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto& v = ply.vertices[i];
    const auto x = p.absolute_position(i);
    const char* axes[3] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) {
      const double expected = as_double ? x[k] : static_cast<double>(static_cast<float>(x[k]));
      EXPECT_EQ(v.at(axes[k]), expected) << i << " " << axes[k];
    }
    EXPECT_EQ(v.at("vx"), p.velocity(i)[0]);
    EXPECT_EQ(v.at("vy"), p.velocity(i)[1]);
    EXPECT_EQ(v.at("vz"), p.velocity(i)[2]);
    if (v.count("id")) {
      EXPECT_EQ(static_cast<std::uint64_t>(v.at("id")), p.ids()[i]);
    } else {
      const auto id =
          static_cast<std::uint64_t>(v.at("id_hi")) * 4294967296ull + static_cast<std::uint64_t>(v.at("id_lo"));
      EXPECT_EQ(id, p.ids()[i]);
    }
    if (p.has_density()) {
      EXPECT_EQ(v.at("density"), p.density()[i]);
    }
    if (p.has_weight()) {
      EXPECT_EQ(v.at("weight"), p.weight()[i]);
    }
  }
}

using spillway::testing::FakeContext;

const RegisteredNode& writer_node() {
  const RegisteredNode* writer = Registry::instance().find("Writer");
  if (writer == nullptr) throw std::runtime_error("Writer is not registered");
  return *writer;
}

}  // namespace

TEST_F(PlyTest, SmallFrameWithAllAttributes) {
  const Particles p = small_frame({1.0, 2.0, -3.0}, 10, true, true);
  const fs::path file = dir_ / "frame.ply";
  io::write_particles_ply(p, file);
  const Ply ply = parse_ply(file);
  EXPECT_EQ(ply.names(), (std::vector<std::string>{"x", "y", "z", "vx", "vy", "vz", "id", "density", "weight"}));
  EXPECT_EQ(ply.type_of("x"), "float");
  EXPECT_EQ(ply.type_of("id"), "uint");
  EXPECT_EQ(ply.type_of("density"), "float");
  const std::string comments = [&] {
    std::string all;
    for (const auto& c : ply.comments) all += c + "\n";
    return all;
  }();
  EXPECT_NE(comments.find("time 1.5 s"), std::string::npos) << comments;
  EXPECT_NE(comments.find("positions as float"), std::string::npos) << comments;
  expect_vertices_match(ply, p);  // parse_ply also checks the body is exactly 5 records long
}

TEST_F(PlyTest, OptionalAttributesAreLeftOut) {
  const Particles p = small_frame({0, 0, 0}, 0, false, false);
  const fs::path file = dir_ / "plain.ply";
  io::write_particles_ply(p, file);
  const Ply ply = parse_ply(file);
  EXPECT_EQ(ply.names(), (std::vector<std::string>{"x", "y", "z", "vx", "vy", "vz", "id"}));
  expect_vertices_match(ply, p);
}

TEST_F(PlyTest, FarFromTheOriginUsesDoubles) {
  // At 1e5 m a float32 steps by ~8 mm: the coordinates must be written as double.
  const Particles p = small_frame({1.0e5, -2.0e5, 50.0}, 0, true, false);
  const fs::path file = dir_ / "far.ply";
  io::write_particles_ply(p, file);
  const Ply ply = parse_ply(file);
  EXPECT_EQ(ply.type_of("x"), "double");
  EXPECT_EQ(ply.type_of("y"), "double");
  EXPECT_EQ(ply.type_of("z"), "double");
  EXPECT_EQ(ply.type_of("vx"), "float");
  bool said = false;
  for (const auto& c : ply.comments) said = said || c.find("positions as double") != std::string::npos;
  EXPECT_TRUE(said);
  expect_vertices_match(ply, p);
  // The offsets survive to the micrometre: 1e5 + 0.25 is not a float32.
  EXPECT_EQ(ply.vertices[1].at("x"), 1.0e5 + 0.25);
  EXPECT_NEAR(ply.vertices[0].at("z"), 50.0 + 1.0 / 3.0, 1e-7);
}

TEST_F(PlyTest, WideIdsAreSplitInTwo) {
  const std::uint64_t big = (std::uint64_t{7} << 32) + 12345;
  const Particles p = small_frame({0, 0, 0}, big, false, true);
  const fs::path file = dir_ / "wide.ply";
  io::write_particles_ply(p, file);
  const Ply ply = parse_ply(file);
  EXPECT_EQ(ply.names(), (std::vector<std::string>{"x", "y", "z", "vx", "vy", "vz", "id_hi", "id_lo", "weight"}));
  EXPECT_EQ(ply.vertices[0].at("id_hi"), 7.0);
  EXPECT_EQ(ply.vertices[0].at("id_lo"), 12345.0);
  expect_vertices_match(ply, p);
}

TEST_F(PlyTest, EmptyFrameIsAValidFile) {
  const Particles p{ParticleFields{}};
  const fs::path file = dir_ / "empty.ply";
  io::write_particles_ply(p, file);
  const Ply ply = parse_ply(file);
  EXPECT_EQ(ply.count, 0u);
  EXPECT_TRUE(ply.vertices.empty());
}

TEST_F(PlyTest, WriterPicksPlyForParticlesPerFrame) {
  const auto particles = std::make_shared<Particles>(small_frame({0.5, 0.5, 0.5}, 1, true, false));
  FakeContext ctx;
  ctx.params_.set("path", (dir_ / "out" / "water.{frame:04d}.ply").string());
  ctx.params_.set("format", std::string("auto"));
  ctx.inputs["value"] = particles;
  ctx.frame_number = 7;
  const auto node = writer_node().factory(ctx.params_);
  node->compute(ctx);
  const fs::path file = dir_ / "out" / "water.0007.ply";
  ASSERT_TRUE(fs::exists(file));
  expect_vertices_match(parse_ply(file), *particles);
  const auto files = std::dynamic_pointer_cast<const Table>(ctx.outputs.at("files"));
  ASSERT_TRUE(files);
  EXPECT_EQ(std::get<std::vector<std::string>>(files->column("checksum")).at(0), file_checksum64(file));
  EXPECT_EQ(std::get<std::vector<double>>(files->column("bytes")).at(0), static_cast<double>(fs::file_size(file)));
  EXPECT_TRUE(node->cached_outputs_valid(ctx.outputs));
  // Only the final file: the temporary was renamed over it.
  std::vector<std::string> listing;
  for (const auto& entry : fs::directory_iterator(dir_ / "out")) listing.push_back(entry.path().filename().string());
  EXPECT_EQ(listing, std::vector<std::string>{"water.0007.ply"});

  // An explicit format overrides the extension; a cancelled write leaves nothing.
  FakeContext cancelled = ctx;
  cancelled.params_.set("path", (dir_ / "x.dat").string());
  cancelled.params_.set("format", std::string("ply"));
  cancelled.frame_number.reset();
  cancelled.cancelled = true;
  EXPECT_THROW(writer_node().factory(cancelled.params_)->compute(cancelled), Cancelled);
  EXPECT_FALSE(fs::exists(dir_ / "x.dat"));
  cancelled.cancelled = false;
  writer_node().factory(cancelled.params_)->compute(cancelled);
  expect_vertices_match(parse_ply(dir_ / "x.dat"), *particles);
}

TEST_F(PlyTest, WriterRefusesOtherTypesAsPly) {
  auto table = std::make_shared<Table>();
  table->add("x", std::vector<double>{1.0});
  FakeContext ctx;
  ctx.params_.set("path", (dir_ / "t.ply").string());
  ctx.params_.set("format", std::string("auto"));
  ctx.inputs["value"] = table;
  try {
    writer_node().factory(ctx.params_)->compute(ctx);
    FAIL() << "a table was written as PLY";
  } catch (const NodeError& e) {
    EXPECT_NE(std::string(e.what()).find("holds only particles"), std::string::npos) << e.what();
    EXPECT_NE(e.hint.find(".csv"), std::string::npos) << e.hint;
  }
  EXPECT_FALSE(fs::exists(dir_ / "t.ply"));
}

TEST(PlyWriterCheck, LoadTimeCheckKnowsWhatPlyHolds) {
  const auto& check = writer_node().spec.check;
  ASSERT_TRUE(check);
  const auto problems_for = [&](const std::string& path, const std::string& format, const std::string& type) {
    Params params;
    params.set("path", path);
    params.set("format", format);
    return check(NodeCheckContext{params, false, {{"value", type}}});
  };
  auto problems = problems_for("/tmp/out.ply", "auto", "table");
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].param, "path");
  EXPECT_EQ(problems[0].message, "ply holds only particles, and the input is a table");
  problems = problems_for("/tmp/out.dat", "ply", "scalar");
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].param, "format");
  EXPECT_TRUE(problems_for("/tmp/out.ply", "auto", "particles").empty());
  EXPECT_TRUE(problems_for("/tmp/out.h5", "auto", "particles").empty());
  EXPECT_TRUE(problems_for("/tmp/out.ply", "auto", "any").empty());
  // Particles into CSV: the hint points at PLY.
  problems = problems_for("/tmp/out.csv", "auto", "particles");
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].message, "csv holds only tables, and the input is a particles");
  EXPECT_NE(problems[0].hint.find(".ply"), std::string::npos) << problems[0].hint;
}
