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

}  // namespace

std::shared_ptr<Table> emitters_to_table(const std::vector<EmitterSpec>& rows) {
  Writer w;
  for (const EmitterSpec& e : rows) {
    w.text("kind", e.kind);
    w.text("shape", e.shape);
    w.vec("lower", e.lower);
    w.vec("upper", e.upper);
    w.vec("center", e.center);
    w.vec("direction", e.direction);
    w.num("width", e.width);
    w.num("height", e.height);
    w.num("radius", e.radius);
    w.num("speed", e.speed);
    w.num("start", e.start);
    w.num("stop", e.stop);
    w.num("jitter", e.jitter);
    w.num("seed", static_cast<double>(e.seed & ((1ull << 53) - 1)));
  }
  return w.table();
}

std::vector<EmitterSpec> emitters_from_table(const Table& table) {
  Reader r{table, "emitters"};
  std::vector<EmitterSpec> out(table.rows());
  for (std::size_t i = 0; i < out.size(); ++i) {
    EmitterSpec& e = out[i];
    e.kind = r.texts("kind").at(i);
    e.shape = r.texts("shape").at(i);
    e.lower = r.vec("lower", i);
    e.upper = r.vec("upper", i);
    e.center = r.vec("center", i);
    e.direction = r.vec("direction", i);
    e.width = r.num("width", i);
    e.height = r.num("height", i);
    e.radius = r.num("radius", i);
    e.speed = r.num("speed", i);
    e.start = r.num("start", i);
    e.stop = r.num("stop", i);
    e.jitter = r.num("jitter", i);
    e.seed = static_cast<std::uint64_t>(r.num("seed", i));
  }
  return out;
}

std::shared_ptr<Table> boundaries_to_table(const std::vector<BoundarySpec>& rows) {
  Writer w;
  for (const BoundarySpec& b : rows) {
    w.text("shape", b.shape);
    w.text("role", b.role);
    w.vec("a", b.a);
    w.vec("b", b.b);
    w.vec("axis", b.axis);
    w.vec("start_direction", b.start_direction);
    w.num("radius", b.radius);
    w.num("bend_radius", b.bend_radius);
    w.num("angle", b.angle);
    w.num("ledge_x", b.ledge_x);
    w.num("drop", b.drop);
    w.text("path", b.path);
    w.num("scale", b.scale);
    w.vec("translate", b.translate);
  }
  return w.table();
}

std::vector<BoundarySpec> boundaries_from_table(const Table& table) {
  Reader r{table, "boundaries"};
  std::vector<BoundarySpec> out(table.rows());
  for (std::size_t i = 0; i < out.size(); ++i) {
    BoundarySpec& b = out[i];
    b.shape = r.texts("shape").at(i);
    b.role = r.texts("role").at(i);
    b.a = r.vec("a", i);
    b.b = r.vec("b", i);
    b.axis = r.vec("axis", i);
    b.start_direction = r.vec("start_direction", i);
    b.radius = r.num("radius", i);
    b.bend_radius = r.num("bend_radius", i);
    b.angle = r.num("angle", i);
    b.ledge_x = r.num("ledge_x", i);
    b.drop = r.num("drop", i);
    b.path = r.texts("path").at(i);
    b.scale = r.num("scale", i);
    b.translate = r.vec("translate", i);
  }
  return out;
}

}  // namespace spillway::sph
