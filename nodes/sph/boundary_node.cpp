// The Boundary and MeshBoundary nodes: what the water flows against. They only
// describe geometry; the SPHSolver samples it as boundary particles at its own
// spacing (shapes.hpp, mesh_boundary.hpp).
#include <cmath>

#include "spillway/common/param_builders.hpp"
#include "scene.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace spillway::sph {

namespace {

using nodes::enum_param;
using nodes::file_param;
using nodes::float_param;
using nodes::vec3_param;

Vec3 vec3(const Params& p, const std::string& name) { return nodes::vec3_value(p, name); }

double norm(const std::vector<double>& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

void emit(ComputeContext& ctx, const BoundarySpec& spec) {
  std::vector<BoundarySpec> rows;
  if (auto previous = ctx.input_as<Table>("append")) rows = boundaries_from_table(*previous);
  rows.push_back(spec);
  ctx.set_output("boundaries", boundaries_to_table(rows));
}

}  // namespace

/// A primitive boundary.
class Boundary final : public Node {
 public:
  explicit Boundary(const Params& p) {
    spec_.shape = p.get_string("shape");
    spec_.role = spec_.shape == "box" || spec_.shape == "sphere" || spec_.shape == "cylinder" ? "obstacle" : "container";
    spec_.a = vec3(p, "a");
    spec_.b = vec3(p, "b");
    spec_.axis = vec3(p, "axis");
    spec_.start_direction = vec3(p, "start_direction");
    spec_.radius = p.get_float("radius");
    spec_.bend_radius = p.get_float("bend_radius");
    spec_.angle = p.get_float("angle");
    spec_.ledge_x = p.get_float("ledge_x");
    spec_.drop = p.get_float("drop");
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Boundary";
    s.category = "sph";
    s.doc =
        "A primitive the water flows against, sampled by the SPHSolver as boundary particles (Akinci et al. 2012) "
        "in a shell two spacings thick. Containers (fluid inside): `box_container` (floor and four walls around "
        "the box [a, b], open top), `open_channel` (floor and side walls at y = a.y and b.y, open at both x ends "
        "and the top; flow along +x), `ledge` (an open channel whose floor drops by `drop` at x = `ledge_x`: a "
        "waterfall), `pipe` (a straight pipe from a to b of `radius`, open ends), `curved_pipe` (a pipe of "
        "`radius` along a circular arc of `bend_radius` around centre a, in the plane normal to `axis`, starting "
        "towards `start_direction`, sweeping `angle` degrees). Obstacles (solid inside): `box` [a, b], `sphere` "
        "(centre a, `radius`; sampled at half the spacing, so that a ball a few spacings across has no gaps the "
        "water can enter), `cylinder` (from a to b, `radius`). Several chain through `append`.";
    s.inputs = {PortSpec{"append", Table::type(), "boundaries to add this one to (another boundary node's output)", true}};
    s.outputs = {PortSpec{"boundaries", Table::type(), "the boundaries, one row each (append's rows first)", false}};
    s.params = {
        enum_param("shape", "box_container",
                   {"box_container", "open_channel", "ledge", "pipe", "curved_pipe", "box", "sphere", "cylinder"},
                   "which primitive"),
        vec3_param("a", std::vector<double>{0, 0, 0}, "m", "lower corner, first end point, or centre"),
        vec3_param("b", std::vector<double>{1, 1, 1}, "m", "upper corner or second end point"),
        float_param("radius", 0.1, "m", "pipe, sphere or cylinder radius", 0.0),
        float_param("bend_radius", 0.5, "m", "curved_pipe: radius of the arc the pipe's axis follows", 0.0),
        float_param("angle", 90.0, "degrees", "curved_pipe: angle swept", 1.0, 360.0),
        vec3_param("axis", std::vector<double>{0, 0, 1}, "", "curved_pipe: normal of the arc's plane"),
        vec3_param("start_direction", std::vector<double>{1, 0, 0}, "", "curved_pipe: from centre to the arc's start"),
        float_param("ledge_x", 0.5, "m", "ledge: x of the drop", std::nullopt),
        float_param("drop", 0.3, "m", "ledge: height of the drop", 0.0),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& p = c.params;
      const std::string shape = p.get_string("shape");
      const auto& a = p.get_floats("a");
      const auto& b = p.get_floats("b");
      const bool box_like = shape == "box_container" || shape == "open_channel" || shape == "ledge" || shape == "box";
      if (box_like) {
        for (int k = 0; k < 3; ++k) {
          if (!(b[k] > a[k])) {
            problems.push_back({"b", shape + " needs b > a on every axis (axis " + std::string(1, "xyz"[k]) + ")",
                                "set 'a' to the lower and 'b' to the upper corner"});
            break;
          }
        }
      }
      if ((shape == "pipe" || shape == "cylinder") && norm({b[0] - a[0], b[1] - a[1], b[2] - a[2]}) <= 0.0) {
        problems.push_back({"b", shape + " needs two different end points a and b", "set 'b' to the other end"});
      }
      if ((shape == "pipe" || shape == "cylinder" || shape == "sphere" || shape == "curved_pipe") &&
          p.get_float("radius") <= 0.0) {
        problems.push_back({"radius", shape + " needs radius > 0", "set 'radius' in metres"});
      }
      if (shape == "curved_pipe") {
        if (p.get_float("bend_radius") <= p.get_float("radius")) {
          problems.push_back({"bend_radius", "bend_radius must be larger than the pipe's radius",
                              "raise 'bend_radius' or lower 'radius'"});
        }
        if (norm(p.get_floats("axis")) <= 0.0 || norm(p.get_floats("start_direction")) <= 0.0) {
          problems.push_back({"axis", "axis and start_direction must be non-zero", "set both to directions"});
        }
      }
      if (shape == "ledge" && (p.get_float("ledge_x") <= a[0] || p.get_float("ledge_x") >= b[0])) {
        problems.push_back({"ledge_x", "ledge_x must lie between a.x and b.x", "move the drop inside the channel"});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override { emit(ctx, spec_); }

 private:
  BoundarySpec spec_;
};

SPILLWAY_REGISTER_NODE(Boundary);

/// A triangle mesh boundary (OBJ, PLY or OFF).
class MeshBoundary final : public Node {
 public:
  explicit MeshBoundary(const Params& p) {
    spec_.shape = "mesh";
    spec_.role = p.get_string("role");
    spec_.path = p.get_string("file");
    spec_.scale = p.get_float("scale");
    spec_.translate = vec3(p, "translate");
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "MeshBoundary";
    s.category = "sph";
    s.doc =
        "A closed triangle mesh (OBJ, PLY or plain OFF, read with CGAL) as an `obstacle` (solid inside the mesh) or a "
        "`container` (water inside, solid in a shell outside), scaled then translated. The SPHSolver samples it "
        "as boundary particles in a shell two spacings thick. A missing, empty, open or non-manifold mesh, or one "
        "far outside the solver's domain, is a clear error. The file's content enters the cache key.";
    s.inputs = {PortSpec{"append", Table::type(), "boundaries to add this one to", true}};
    s.outputs = {PortSpec{"boundaries", Table::type(), "the boundaries, one row each (append's rows first)", false}};
    s.params = {
        file_param("file", "the mesh file (.obj, .ply or .off), relative to the graph file"),
        enum_param("role", "obstacle", {"obstacle", "container"}, "solid inside the mesh, or water inside it"),
        float_param("scale", 1.0, "", "uniform scale applied first", 1e-9),
        vec3_param("translate", std::vector<double>{0, 0, 0}, "m", "translation applied after the scale"),
    };
    return s;
  }

  void compute(ComputeContext& ctx) override { emit(ctx, spec_); }

 private:
  BoundarySpec spec_;
};

SPILLWAY_REGISTER_NODE(MeshBoundary);

}  // namespace spillway::sph
