// Boundary particles from triangle meshes (see mesh_boundary.hpp). The only file
// that includes CGAL: its headers are heavy, and this keeps them in one place.
#include "mesh_boundary.hpp"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OBJ.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/IO/PLY.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace spillway::sph {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Side = CGAL::Side_of_triangle_mesh<Mesh, K>;
using Tree = Side::AABB_tree;
using Polygon = std::vector<std::size_t>;
namespace PMP = CGAL::Polygon_mesh_processing;

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

std::string vec(const std::array<double, 3>& v) {
  return "(" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + ")";
}

std::string box_text(const Aabb& b) { return vec(b.lower) + " - " + vec(b.upper); }

/// Errors about the mesh file: "mesh '<path>': <msg>".
[[noreturn]] void fail(const MeshBoundaryOptions& o, const std::string& msg) {
  throw std::invalid_argument("mesh '" + o.path + "': " + msg);
}

/// The polygon soup of a file, placed, with the checks that do not need connectivity.
struct Soup {
  std::vector<Point> points;
  std::vector<Polygon> polygons;
  Aabb bounds;
};

/// Edge statistics of a soup: border edges (one face) and non-manifold edges (> 2 faces).
struct EdgeReport {
  std::size_t border = 0, non_manifold = 0;
  std::pair<std::size_t, std::size_t> border_example{0, 0}, non_manifold_example{0, 0};
  std::size_t pinched_vertices = 0;  ///< vertices orient_polygon_soup had to duplicate
  bool closed() const { return border == 0 && non_manifold == 0 && pinched_vertices == 0; }
};

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void check_placement(const MeshBoundaryOptions& o) {
  if (!(o.scale > 0.0) || !std::isfinite(o.scale)) fail(o, "scale must be positive and finite (got " + num(o.scale) + ")");
  for (double t : o.translate) {
    if (!std::isfinite(t)) fail(o, "translate must be finite (got " + vec(o.translate) + ")");
  }
  if (o.domain) {
    for (int a = 0; a < 3; ++a) {
      if (!std::isfinite(o.domain->lower[a]) || !std::isfinite(o.domain->upper[a]) ||
          !(o.domain->upper[a] > o.domain->lower[a])) {
        fail(o, "the domain must be finite with upper > lower on every axis (got " + box_text(*o.domain) + ")");
      }
    }
  }
}

/// Checks that the mesh file exists, has a known extension and is not empty; returns its extension (lower case).
std::string check_mesh_file(const MeshBoundaryOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (o.path.empty()) fail(o, "no mesh file given; set the path to an .obj, .ply or .off file");
  if (!fs::exists(o.path, ec)) fail(o, "file not found; check the path (relative paths are from the working directory)");
  if (!fs::is_regular_file(o.path, ec)) fail(o, "is not a regular file; give the path of an .obj, .ply or .off file");
  const std::string ext = lower_extension(o.path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off") {
    fail(o, "unknown extension '" + ext + "'; supported mesh formats are .obj, .ply (ASCII or binary) and .off");
  }
  std::ifstream in(o.path, std::ios::binary);
  if (!in) fail(o, "cannot be opened for reading; check its permissions");
  // Empty: nothing but blank lines and '#' comments.
  std::string line;
  bool any = false;
  while (!any && std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t\r\f\v");
    any = first != std::string::npos && line[first] != '#';
  }
  if (!any) fail(o, "has no faces: the file is empty (no vertices, no faces); export the mesh again");
  return ext;
}

/// Reads the points and polygons of an .obj, .ply or .off file; a file without faces is an error.
void read_soup(const MeshBoundaryOptions& o, const std::string& ext, Soup& s) {
  bool ok = false;
  const std::string format = ext == ".obj" ? "OBJ" : ext == ".ply" ? "PLY" : "OFF";
  try {
    if (ext == ".obj") {
      ok = CGAL::IO::read_OBJ(o.path, s.points, s.polygons);
    } else if (ext == ".ply") {
      ok = CGAL::IO::read_PLY(o.path, s.points, s.polygons);
    } else {
      ok = CGAL::IO::read_OFF(o.path, s.points, s.polygons);
    }
  } catch (const std::exception& e) {
    fail(o, "could not be parsed as " + format + " (" + e.what() + "); check that the file is a valid " + format +
                " mesh");
  }
  if (!ok || s.polygons.empty()) {
    if (!s.points.empty() && s.polygons.empty()) {
      fail(o, "has no faces (" + std::to_string(s.points.size()) +
                  " vertices, 0 faces); boundary sampling needs a closed surface mesh, not a point cloud");
    }
    if (ok) fail(o, "has no faces (0 vertices, 0 faces); export the mesh again");
    fail(o, "could not be parsed as " + format + "; check that the file is a valid " + format + " mesh" +
                (format == "PLY" ? " (a 'vertex' element with x, y, z and a 'face' element with vertex_indices)" : ""));
  }
}

/// Every face has at least 3 vertices, all of them in the file.
void check_faces(const MeshBoundaryOptions& o, const Soup& s) {
  for (std::size_t f = 0; f < s.polygons.size(); ++f) {
    const Polygon& poly = s.polygons[f];
    if (poly.size() < 3) {
      fail(o, "face " + std::to_string(f) + " has " + std::to_string(poly.size()) +
                  " vertices; every face needs at least 3");
    }
    for (std::size_t v : poly) {
      if (v >= s.points.size()) {
        fail(o, "face " + std::to_string(f) + " refers to vertex " + std::to_string(v) + " but the file has only " +
                    std::to_string(s.points.size()) + " vertices (indices from 0)");
      }
    }
  }
}

/// Scales and translates the vertices, checks them, and sets the soup's bounds (checked against the domain).
void place_vertices(const MeshBoundaryOptions& o, Soup& s) {
  for (int a = 0; a < 3; ++a) {
    s.bounds.lower[a] = std::numeric_limits<double>::infinity();
    s.bounds.upper[a] = -std::numeric_limits<double>::infinity();
  }
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    const Point& p = s.points[i];
    const std::array<double, 3> q{p.x() * o.scale + o.translate[0], p.y() * o.scale + o.translate[1],
                                  p.z() * o.scale + o.translate[2]};
    if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2])) {
      fail(o, "vertex " + std::to_string(i) + " is not finite after scale and translate (got " + vec(q) +
                  " from " + vec({p.x(), p.y(), p.z()}) + "); fix the file or use a smaller scale");
    }
    s.points[i] = Point(q[0], q[1], q[2]);
    for (int a = 0; a < 3; ++a) {
      s.bounds.lower[a] = std::min(s.bounds.lower[a], q[a]);
      s.bounds.upper[a] = std::max(s.bounds.upper[a], q[a]);
    }
  }
  if (o.domain) {
    const Aabb& d = *o.domain;
    for (int a = 0; a < 3; ++a) {
      if (s.bounds.upper[a] < d.lower[a] || s.bounds.lower[a] > d.upper[a]) {
        fail(o, "lies far outside the domain: the mesh's bounding box is " + box_text(s.bounds) + ", the domain is " +
                    box_text(d) + "; check scale (" + num(o.scale) + "; 0.001 for a mesh in millimetres) and translate " +
                    vec(o.translate));
      }
    }
  }
}

Soup load_soup(const MeshBoundaryOptions& o) {
  check_placement(o);
  const std::string ext = check_mesh_file(o);
  Soup s;
  read_soup(o, ext, s);
  check_faces(o, s);
  place_vertices(o, s);
  // Merge duplicate vertices (files that repeat a vertex per face), drop degenerate
  // and duplicate faces.
  PMP::repair_polygon_soup(s.points, s.polygons);
  if (s.polygons.empty()) fail(o, "has no faces left after removing degenerate (zero-area) faces");
  return s;
}

/// Counts border and non-manifold edges, and pinched vertices (where separate sheets touch).
EdgeReport check_edges(Soup& s) {
  EdgeReport r;
  std::map<std::pair<std::size_t, std::size_t>, std::size_t> edges;
  for (const Polygon& poly : s.polygons) {
    for (std::size_t i = 0; i < poly.size(); ++i) {
      std::size_t a = poly[i], b = poly[(i + 1) % poly.size()];
      if (a > b) std::swap(a, b);
      ++edges[{a, b}];
    }
  }
  for (const auto& [e, n] : edges) {
    if (n == 1) {
      if (r.border++ == 0) r.border_example = e;
    } else if (n > 2) {
      if (r.non_manifold++ == 0) r.non_manifold_example = e;
    }
  }
  if (r.border == 0 && r.non_manifold == 0) {
    const std::size_t before = s.points.size();
    // Orients the faces consistently; returns false where it had to duplicate vertices.
    const bool oriented = PMP::orient_polygon_soup(s.points, s.polygons);
    r.pinched_vertices = s.points.size() - before;
    if (!oriented && r.pinched_vertices == 0) r.pinched_vertices = 1;
  }
  return r;
}

std::string edge_text(const std::pair<std::size_t, std::size_t>& e, const Soup& s) {
  const Point& a = s.points[e.first];
  const Point& b = s.points[e.second];
  return "vertices " + std::to_string(e.first) + " " + vec({a.x(), a.y(), a.z()}) + " and " +
         std::to_string(e.second) + " " + vec({b.x(), b.y(), b.z()});
}

void require_closed(const MeshBoundaryOptions& o, const EdgeReport& r, const Soup& s) {
  const char* why = "inside and outside must be defined to sample a boundary shell";
  if (r.border > 0) {
    fail(o, "is not closed: " + std::to_string(r.border) + " border edge" + (r.border == 1 ? "" : "s") +
                " (edges of only one face), e.g. between " + edge_text(r.border_example, s) + "; " + why +
                ", so close the holes (e.g. the missing face of a box) and export again");
  }
  if (r.non_manifold > 0) {
    fail(o, "is not 2-manifold: " + std::to_string(r.non_manifold) + " non-manifold edge" +
                (r.non_manifold == 1 ? "" : "s") + " (shared by more than two faces), e.g. between " +
                edge_text(r.non_manifold_example, s) + "; " + why + ", so separate the parts that share edges");
  }
  if (r.pinched_vertices > 0) {
    fail(o, "is not 2-manifold: " + std::to_string(r.pinched_vertices) +
                (r.pinched_vertices == 1 ? " vertex" : " vertices") +
                " where separate sheets of the surface touch, or the faces cannot be oriented consistently; " +
                why + ", so separate the parts that share vertices");
  }
}

/// The soup of a mesh file that must be closed and 2-manifold (else an error naming an edge or vertex).
Soup load_closed_soup(const MeshBoundaryOptions& o) {
  Soup s = load_soup(o);
  const EdgeReport edges = check_edges(s);
  require_closed(o, edges, s);
  return s;
}

/// The closed soup as a triangulated surface mesh.
Mesh closed_mesh(const MeshBoundaryOptions& o, Soup& s) {
  Mesh mesh;
  PMP::polygon_soup_to_polygon_mesh(s.points, s.polygons, mesh);
  PMP::triangulate_faces(mesh);
  if (!CGAL::is_closed(mesh)) fail(o, "is not closed after conversion to a surface mesh; repair it and export again");
  return mesh;
}

/// The side of the surface that is solid: inside an obstacle, outside a container.
CGAL::Bounded_side solid_side(const MeshBoundaryOptions& o) {
  return o.role == MeshRole::obstacle ? CGAL::ON_BOUNDED_SIDE : CGAL::ON_UNBOUNDED_SIDE;
}

}  // namespace

MeshInfo inspect_mesh(const MeshBoundaryOptions& options) {
  Soup s = load_soup(options);
  MeshInfo info;
  info.vertices = s.points.size();
  info.faces = s.polygons.size();
  info.bounds = s.bounds;
  info.closed = check_edges(s).closed();
  return info;
}

std::vector<double> sample_mesh_boundary(const MeshBoundaryOptions& options) {
  const MeshBoundaryOptions& o = options;
  const char* what = o.role == MeshRole::obstacle ? "mesh obstacle" : "mesh container";
  try {
    detail::check_lattice(o.lattice, what);
  } catch (const std::invalid_argument& e) {
    fail(o, e.what());
  }
  Soup s = load_closed_soup(o);

  const LatticeSpec& lattice = o.lattice;
  const double d = lattice.spacing;
  const double band = lattice.layers * d;

  // Estimate before sampling: the band holds about area * band / d^3 points.
  double area = 0.0;
  for (const Polygon& poly : s.polygons) {
    const Point& p0 = s.points[poly[0]];
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
      area += 0.5 * std::sqrt(CGAL::cross_product(s.points[poly[i]] - p0, s.points[poly[i + 1]] - p0).squared_length());
    }
  }
  const double estimate = area * lattice.layers / (d * d);
  if (estimate > 2.0 * static_cast<double>(lattice.max_particles)) {
    fail(o, "more than max_particles = " + std::to_string(lattice.max_particles) + ": about " + num(estimate) +
                " boundary particles (surface area " + num(area) + " m^2 x " + std::to_string(lattice.layers) +
                " layers / spacing^2); increase the spacing, use fewer layers or raise max_particles");
  }

  const Mesh mesh = closed_mesh(o, s);
  Tree tree(faces(mesh).first, faces(mesh).second, mesh);
  tree.build();
  tree.accelerate_distance_queries();
  const Side side(tree);
  const CGAL::Bounded_side solid = solid_side(o);
  const double tol = 1e-9 * d;

  const Aabb bounds{{s.bounds.lower[0] - band, s.bounds.lower[1] - band, s.bounds.lower[2] - band},
                    {s.bounds.upper[0] + band, s.bounds.upper[1] + band, s.bounds.upper[2] + band}};
  try {
    const detail::LatticeBox box = detail::lattice_box(bounds, lattice, what);
    return detail::sample_lattice_filtered(
        box, lattice,
        [&](const std::array<double, 3>& p) {
          const Point q(p[0], p[1], p[2]);
          const double d2 = CGAL::to_double(tree.squared_distance(q));
          if (!(d2 > 0.0) || std::sqrt(d2) > band) return false;
          return side(q) == solid;
        },
        [&](const std::array<double, 3>& c, double half_diagonal) {
          const Point q(c[0], c[1], c[2]);
          const double dist = std::sqrt(CGAL::to_double(tree.squared_distance(q)));
          if (dist - half_diagonal > band + tol) return false;  // the block is farther than the band from the surface
          if (dist > half_diagonal + tol) return side(q) == solid;  // the block is on one side: keep it if solid
          return true;
        },
        what);
  } catch (const std::invalid_argument& e) {
    fail(o, e.what());
  }
}

std::vector<std::uint8_t> mesh_solid_contains(const MeshBoundaryOptions& options, std::span<const double> points) {
  const MeshBoundaryOptions& o = options;
  if (points.size() % 3 != 0) fail(o, "points must be N*3 coordinates");
  Soup s = load_closed_soup(o);
  const Mesh mesh = closed_mesh(o, s);
  Tree tree(faces(mesh).first, faces(mesh).second, mesh);
  tree.build();
  const Side side(tree);
  const CGAL::Bounded_side solid = solid_side(o);
  std::vector<std::uint8_t> out(points.size() / 3, 0);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Point q(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    out[i] = side(q) == solid ? 1 : 0;
  }
  return out;
}

}  // namespace spillway::sph
