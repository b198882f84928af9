// example.MeshSummary: consumes a Mesh (a MarchingCubes surface, or any node's), and makes a value type
// of its own, `mesh_summary`, with a file format of its own, `.meshinfo`, that the built-in Writer
// writes. The whole of "a node, a value type and its format" in one file (docs/writing-plugins.md).
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string>

#include "spillway/format.hpp"
#include "spillway/hash.hpp"
#include "spillway/mesh.hpp"
#include "spillway/registry.hpp"
#include "spillway/value.hpp"

namespace {
using namespace spillway;

// ---- The value type: TypedValue gives the type name, the "type" attribute and the hash's prefix.
class MeshSummary final : public TypedValue<MeshSummary> {
 public:
  static constexpr const char* kTypeName = "mesh_summary";
  MeshSummary(double vertices, double triangles, double volume, double open_edges)
      : vertices(vertices), triangles(triangles), volume(volume), open_edges(open_edges) {}
  std::size_t bytes() const override { return sizeof(*this); }
  std::optional<std::string> find_non_finite() const override {
    if (!std::isfinite(volume)) return std::string("the volume is not finite");
    return std::nullopt;
  }
  std::string summary() const override { return "mesh_summary of " + std::to_string(triangles) + " triangles"; }
  static ValuePtr load(const h5::Group& g) {
    return std::make_shared<MeshSummary>(g.attr_double("vertices"), g.attr_double("triangles"),
                                         g.attr_double("volume"), g.attr_double("open_edges"));
  }

  const double vertices, triangles, volume, open_edges;

 private:
  void save_fields(h5::Group& g) const override {
    g.set_attr("vertices", vertices);
    g.set_attr("triangles", triangles);
    g.set_attr("volume", volume);
    g.set_attr("open_edges", open_edges);
  }
  void hash_fields(Hasher& h) const override { h.f64(vertices).f64(triangles).f64(volume).f64(open_edges); }
};
SPILLWAY_REGISTER_VALUE_TYPE(MeshSummary, "Counts and enclosed volume of a mesh (example plugin).");

// ---- Its file format: "key value" lines. The Writer picks it for a path ending in .meshinfo.
void write_meshinfo(const Value& value, const std::filesystem::path& file) {
  const auto& s = dynamic_cast<const MeshSummary&>(value);
  std::ofstream out(file, std::ios::trunc);
  out << "vertices " << s.vertices << "\ntriangles " << s.triangles << "\nvolume_m3 " << s.volume
      << "\nopen_edges " << s.open_edges << "\n";
  out.close();
  if (!out) throw std::runtime_error(std::string("cannot write: ") + std::strerror(errno));
}
SPILLWAY_REGISTER_FORMAT(FileFormat{.name = "meshinfo", .extensions = {".meshinfo"},
                                    .types = {MeshSummary::type()}, .holds = "mesh summaries",
                                    .doc = "text, one 'key value' line each (example plugin)",
                                    .write = write_meshinfo});

// ---- The node: one summary per frame of the mesh it is given.
class MeshSummaryNode final : public Node {
 public:
  explicit MeshSummaryNode(const Params&) {}
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "example.MeshSummary";
    s.version = "1";
    s.category = "example";
    s.doc = "Counts a mesh's vertices, triangles and open edges, and the volume it encloses.";
    s.frames = FrameMode::Inherit;  // per frame when the mesh is
    s.inputs = {{"mesh", Mesh::type(), "the surface to summarise"}};
    s.outputs = {{"summary", MeshSummary::type(), "vertices, triangles, volume (m^3), open edges"}};
    return s;
  }
  void compute(ComputeContext& ctx) override {
    const auto mesh = ctx.input_as<Mesh>("mesh");
    if (!mesh) throw NodeError("input 'mesh' is not connected", "connect a mesh, e.g. a MarchingCubes' mesh");
    auto summary = std::make_shared<MeshSummary>(static_cast<double>(mesh->vertex_count()),
                                                 static_cast<double>(mesh->triangle_count()),
                                                 mesh->signed_volume(), static_cast<double>(mesh->open_edges()));
    ctx.metric("volume_m3", summary->volume);
    ctx.set_output("summary", std::move(summary));
  }
};
SPILLWAY_REGISTER_NODE(MeshSummaryNode);

}  // namespace
