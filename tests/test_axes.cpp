// The Writer's up_axis and first_frame: the real program on a small simulation, its files read back
// (HDF5 through the engine's loader, PLY and OBJ parsed here) and compared with the Z-up values.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "spillway/h5.hpp"
#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"
#include "spillway/value.hpp"
#include "test_graphs.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway;
using spillway::testing::read_text;
using spillway::testing::run_spillway;
using spillway::testing::TempDir;
using spillway::testing::write_text;

namespace {

// A block of water settling in a tank, 3 frames; every output written Z-up (out/z) and Y-up (out/y).
const std::string kGraph = spillway::testing::settling_block_graph({.surface_params = "{normals: true}"}) + R"(
  seq_z: {type: Writer, inputs: {value: sim.frames}, params: {path: out/z/sim.h5}}
  seq_y: {type: Writer, inputs: {value: sim.frames}, params: {path: out/y/sim.h5, up_axis: y}}
  ply_y:
    type: Writer
    inputs: {value: sim.frames}
    params: {path: "out/y/sim.{frame:04d}.ply", up_axis: y, first_frame: 1}
  particles_y:
    type: Writer
    inputs: {value: frame.particles}
    params: {path: "out/y/frame.{frame:04d}.h5", up_axis: y}
  mesh_z: {type: Writer, inputs: {value: surface.mesh}, params: {path: "out/z/surface.{frame:04d}.obj"}}
  mesh_y:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/y/surface.{frame:04d}.obj", up_axis: y, first_frame: 1}
  mesh_h5_z: {type: Writer, inputs: {value: surface.mesh}, params: {path: "out/z/surface.{frame:04d}.h5"}}
  mesh_h5_y:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/y/surface.{frame:04d}.h5", up_axis: y}
outputs: [seq_z, seq_y, ply_y, particles_y, mesh_z, mesh_y, mesh_h5_z, mesh_h5_y]
)";

template <class T>
std::shared_ptr<const T> load(const fs::path& file) {
  h5::File in = h5::File::open(file);
  auto value = std::dynamic_pointer_cast<const T>(load_value(in.attr_string("type"), in));
  if (!value) throw std::runtime_error(file.string() + " does not hold a " + T::type());
  return value;
}

/// (x, y, z) -> (x, z, -y): what up_axis y promises.
template <class V>
V y_up(const V& v) {
  return {v[0], v[2], -v[1]};
}

void expect_y_up_of(const Particles& y, const Particles& z) {
  ASSERT_EQ(y.size(), z.size());
  EXPECT_EQ(y.time(), z.time());
  EXPECT_TRUE(std::equal(y.ids().begin(), y.ids().end(), z.ids().begin()));
  for (std::size_t i = 0; i < z.size(); ++i) {
    // Swapped and negated only: exact, in double as in float.
    ASSERT_EQ(y.absolute_position(i), y_up(z.absolute_position(i))) << "particle " << i;
    ASSERT_EQ(y.velocity(i), y_up(z.velocity(i))) << "particle " << i;
  }
}

/// The vertex element of a binary little-endian PLY: property name -> one value per vertex.
std::map<std::string, std::vector<double>> ply_vertices(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string line, format;
  std::vector<std::pair<std::string, std::string>> properties;  // (type, name) of the vertex element
  std::size_t count = 0;
  bool in_vertex = false;
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream words(line);
    std::string key, a, b;
    words >> key >> a >> b;
    if (key == "format") format = a;
    if (key == "element") {
      in_vertex = a == "vertex";
      if (in_vertex) count = std::stoul(b);
    }
    if (key == "property" && in_vertex) properties.emplace_back(a, b);
  }
  EXPECT_EQ(format, "binary_little_endian") << file;
  std::map<std::string, std::vector<double>> columns;
  for (std::size_t i = 0; i < count; ++i)
    for (const auto& [type, name] : properties) {
      const std::size_t size = type == "double" ? 8 : 4;  // float, uint, int: 4 bytes
      char bytes[8];
      in.read(bytes, static_cast<std::streamsize>(size));
      double v = 0;
      if (type == "double") std::memcpy(&v, bytes, 8);
      float f = 0;
      std::uint32_t u = 0;
      std::memcpy(&f, bytes, 4);
      std::memcpy(&u, bytes, 4);
      if (type == "float") v = f;
      if (type == "uint") v = u;
      columns[name].push_back(v);
    }
  EXPECT_TRUE(in) << file << " ends early";
  return columns;
}

/// The lines of an OBJ file starting with `tag` ("v", "vn", "f"), as their words after the tag.
std::vector<std::vector<std::string>> obj_lines(const fs::path& file, const std::string& tag) {
  std::vector<std::vector<std::string>> out;
  std::istringstream text(read_text(file));
  std::string line;
  while (std::getline(text, line)) {
    std::istringstream words(line);
    std::string first, w;
    words >> first;
    if (first != tag) continue;
    out.emplace_back();
    while (words >> w) out.back().push_back(w);
  }
  return out;
}

class AxesTest : public ::testing::Test {
 protected:
  void SetUp() override { write_text(dir_ / "axes.yaml", kGraph); }
  fs::path out(const std::string& name) const { return dir_ / "out" / name; }
  TempDir dir_;
};

TEST_F(AxesTest, UpAxisYTurnsParticlesAndSequencesAndFirstFrameShiftsTheNames) {
  const auto r = run_spillway({"run", "axes.yaml", "--quiet"}, dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto z = load<ParticleFrames>(out("z/sim.h5"));
  const auto y = load<ParticleFrames>(out("y/sim.h5"));
  ASSERT_EQ(z->size(), 3u);
  ASSERT_EQ(y->size(), 3u);
  EXPECT_EQ(y->fps(), z->fps());
  // The HDF5 files say which way is up in them.
  EXPECT_EQ(h5::File::open(out("y/sim.h5")).attr_string("up_axis"), "y");
  EXPECT_EQ(h5::File::open(out("z/sim.h5")).attr_string("up_axis"), "z");
  EXPECT_EQ(h5::File::open(out("y/frame.0001.h5")).attr_string("up_axis"), "y");
  for (std::size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    expect_y_up_of(y->frame(k), z->frame(k));
    expect_y_up_of(*load<Particles>(out("y/frame.000" + std::to_string(k) + ".h5")), z->frame(k));
    // The PLY of sequence frame k is numbered k + 1, and holds the same turned particles.
    const auto ply = ply_vertices(out("y/sim.000" + std::to_string(k + 1) + ".ply"));
    const Particles& frame = z->frame(k);
    ASSERT_EQ(ply.at("x").size(), frame.size());
    for (std::size_t i = 0; i < frame.size(); ++i) {
      const auto p = y_up(frame.absolute_position(i));
      const auto v = y_up(frame.velocity(i));
      ASSERT_EQ(ply.at("x")[i], static_cast<float>(p[0])) << i;
      ASSERT_EQ(ply.at("y")[i], static_cast<float>(p[1])) << i;
      ASSERT_EQ(ply.at("z")[i], static_cast<float>(p[2])) << i;
      ASSERT_EQ(ply.at("vy")[i], v[1]) << i;
      ASSERT_EQ(ply.at("vz")[i], v[2]) << i;
    }
  }
  EXPECT_FALSE(fs::exists(out("y/sim.0000.ply")));
  EXPECT_TRUE(fs::exists(out("y/sim.0003.ply")));
}

TEST_F(AxesTest, UpAxisYTurnsMeshVerticesAndNormalsAndKeepsTheWinding) {
  const auto r = run_spillway({"run", "axes.yaml", "--quiet"}, dir_.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    const auto z = load<Mesh>(out("z/surface.000" + std::to_string(k) + ".h5"));
    const auto y = load<Mesh>(out("y/surface.000" + std::to_string(k) + ".h5"));
    ASSERT_GT(z->triangle_count(), 100u);
    ASSERT_EQ(y->vertex_count(), z->vertex_count());
    ASSERT_TRUE(y->has_normals());
    EXPECT_TRUE(std::equal(y->triangles().begin(), y->triangles().end(), z->triangles().begin()));
    for (std::size_t i = 0; i < z->vertex_count(); ++i) {
      ASSERT_EQ(y->absolute_vertex(i), y_up(z->absolute_vertex(i))) << i;
      const auto n = z->normals().subspan(3 * i, 3);
      const auto m = y->normals().subspan(3 * i, 3);
      ASSERT_EQ((std::array<float, 3>{m[0], m[1], m[2]}), y_up(std::array<float, 3>{n[0], n[1], n[2]})) << i;
    }
    // A rotation, not a mirror: the surface still faces out and encloses the same water.
    EXPECT_DOUBLE_EQ(y->signed_volume(), z->signed_volume());
    EXPECT_GT(y->signed_volume(), 0.0);

    // The OBJ files: frame k's Y-up file is numbered k + 1; its v lines are the Z-up ones turned.
    const auto vz = obj_lines(out("z/surface.000" + std::to_string(k) + ".obj"), "v");
    const auto vy = obj_lines(out("y/surface.000" + std::to_string(k + 1) + ".obj"), "v");
    ASSERT_EQ(vy.size(), vz.size());
    for (std::size_t i = 0; i < vz.size(); ++i) {
      ASSERT_EQ(std::stod(vy[i][0]), std::stod(vz[i][0])) << i;
      ASSERT_EQ(std::stod(vy[i][1]), std::stod(vz[i][2])) << i;
      ASSERT_EQ(std::stod(vy[i][2]), -std::stod(vz[i][1])) << i;
    }
    EXPECT_EQ(obj_lines(out("y/surface.000" + std::to_string(k + 1) + ".obj"), "f"),
              obj_lines(out("z/surface.000" + std::to_string(k) + ".obj"), "f"));
  }
  EXPECT_FALSE(fs::exists(out("y/surface.0000.obj")));
}

TEST_F(AxesTest, UpAxisOnAValueWithoutAxesOrFirstFrameWithoutNumbersIsAnErrorAtLoad) {
  write_text(dir_ / "bad.yaml", R"(spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}
  table:
    type: Writer
    inputs: {value: water.emitters}
    params: {path: out/emitters.csv, up_axis: y}
  once:
    type: Writer
    inputs: {value: water.emitters}
    params: {path: out/emitters.h5, first_frame: 1}
outputs: [table, once]
)");
  const auto r = run_spillway({"validate", "bad.yaml"}, dir_.path());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("bad.yaml:9:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("parameter 'up_axis' of node 'table' (Writer): up_axis y turns particles and meshes, and "
                       "the input is a table"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("bad.yaml:13:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("parameter 'first_frame' of node 'once' (Writer)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("nothing was run"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

}  // namespace
