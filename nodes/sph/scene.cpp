// Scene rows <-> tables (see scene.hpp).
#include "scene.hpp"

#include <stdexcept>
#include <variant>

#include "spillway/node.hpp"

namespace spillway::sph {

namespace {

struct Writer {
  std::vector<std::string> names;
  std::vector<Table::Column> columns;
  Table::Column& col(const std::string& name, bool text) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == name) return columns[i];
    names.push_back(name);
    columns.push_back(text ? Table::Column(std::vector<std::string>{}) : Table::Column(std::vector<double>{}));
    return columns.back();
  }
  void text(const std::string& name, const std::string& v) { std::get<std::vector<std::string>>(col(name, true)).push_back(v); }
  void num(const std::string& name, double v) { std::get<std::vector<double>>(col(name, false)).push_back(v); }
  void vec(const std::string& name, const Vec3& v) {
    for (int a = 0; a < 3; ++a) num(name + "_" + "xyz"[a], v[a]);
  }
  /// A seed as a number: its low 53 bits, which a double holds exactly.
  void seed(const std::string& name, std::uint64_t v) { num(name, static_cast<double>(v & ((1ull << 53) - 1))); }
  std::shared_ptr<Table> table() {
    auto t = std::make_shared<Table>();
    for (std::size_t i = 0; i < names.size(); ++i) t->add(names[i], std::move(columns[i]));
    return t;
  }
};

struct Reader {
  const Table& t;
  const char* what;
  const std::vector<double>& nums(const std::string& name) const {
    try {
      return std::get<std::vector<double>>(t.column(name));
    } catch (const std::exception&) {
      throw NodeError(std::string("the ") + what + " table has no number column '" + name + "'",
                      std::string("connect the output of an ") + (std::string(what) == "emitters" ? "Emitter" : "Boundary") + " node");
    }
  }
  const std::vector<std::string>& texts(const std::string& name) const {
    try {
      return std::get<std::vector<std::string>>(t.column(name));
    } catch (const std::exception&) {
      throw NodeError(std::string("the ") + what + " table has no text column '" + name + "'",
                      std::string("connect the output of an ") + (std::string(what) == "emitters" ? "Emitter" : "Boundary") + " node");
    }
  }
  double num(const std::string& name, std::size_t row) const { return nums(name).at(row); }
  Vec3 vec(const std::string& name, std::size_t row) const {
    return {num(name + "_x", row), num(name + "_y", row), num(name + "_z", row)};
  }
};

/// One row of a Reader, read into fields with the Writer's calls.
struct RowReader {
  const Reader& r;
  std::size_t row;
  void text(const std::string& name, std::string& v) const { v = r.texts(name).at(row); }
  void num(const std::string& name, double& v) const { v = r.num(name, row); }
  void vec(const std::string& name, Vec3& v) const { v = r.vec(name, row); }
  void seed(const std::string& name, std::uint64_t& v) const { v = static_cast<std::uint64_t>(r.num(name, row)); }
};

/// The columns of an emitter row, in table order: the one list that writing
/// (Io = Writer, E = const EmitterSpec) and reading (Io = RowReader) share.
template <class Io, class E>
void emitter_columns(Io& io, E& e) {
  io.text("kind", e.kind);
  io.text("shape", e.shape);
  io.vec("lower", e.lower);
  io.vec("upper", e.upper);
  io.vec("center", e.center);
  io.vec("direction", e.direction);
  io.num("width", e.width);
  io.num("height", e.height);
  io.num("radius", e.radius);
  io.num("speed", e.speed);
  io.num("start", e.start);
  io.num("stop", e.stop);
  io.num("jitter", e.jitter);
  io.seed("seed", e.seed);
}

/// The columns of a boundary row, in table order (as emitter_columns).
template <class Io, class B>
void boundary_columns(Io& io, B& b) {
  io.text("shape", b.shape);
  io.text("role", b.role);
  io.vec("a", b.a);
  io.vec("b", b.b);
  io.vec("axis", b.axis);
  io.vec("start_direction", b.start_direction);
  io.num("radius", b.radius);
  io.num("bend_radius", b.bend_radius);
  io.num("angle", b.angle);
  io.num("ledge_x", b.ledge_x);
  io.num("drop", b.drop);
  io.text("path", b.path);
  io.num("scale", b.scale);
  io.vec("translate", b.translate);
}

}  // namespace

std::shared_ptr<Table> emitters_to_table(const std::vector<EmitterSpec>& rows) {
  Writer w;
  for (const EmitterSpec& e : rows) emitter_columns(w, e);
  return w.table();
}

std::vector<EmitterSpec> emitters_from_table(const Table& table) {
  Reader r{table, "emitters"};
  std::vector<EmitterSpec> out(table.rows());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const RowReader row{r, i};
    emitter_columns(row, out[i]);
  }
  return out;
}

std::shared_ptr<Table> boundaries_to_table(const std::vector<BoundarySpec>& rows) {
  Writer w;
  for (const BoundarySpec& b : rows) boundary_columns(w, b);
  return w.table();
}

std::vector<BoundarySpec> boundaries_from_table(const Table& table) {
  Reader r{table, "boundaries"};
  std::vector<BoundarySpec> out(table.rows());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const RowReader row{r, i};
    boundary_columns(row, out[i]);
  }
  return out;
}

}  // namespace spillway::sph
