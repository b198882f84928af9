// The GroupDB node: builds the particle database from a simulation and its
// captures, or loads one written before (a .h5 file from a Writer).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <unordered_map>

#include "spillway/common/param_builders.hpp"
#include "group_db.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {

using nodes::file_param;

bool has_column(const Table& t, const std::string& name) {
  return std::find(t.names().begin(), t.names().end(), name) != t.names().end();
}

const std::vector<double>& numbers(const Table& t, const std::string& name) {
  return std::get<std::vector<double>>(t.column(name));
}

/// id -> (group, index) for every group the particle is in
using Membership = std::unordered_map<std::uint64_t, std::vector<std::pair<std::uint32_t, std::uint32_t>>>;

/// The groups as the capture table lists them: their particles' ids (and with a v2 table their
/// entry times and cores), and the overlap margins.
struct CapturedGroups {
  std::vector<Group> groups;
  Membership where;
  OverlapInfo overlap;
  std::size_t layer_index = 0;  ///< the standing water's group, when has_layer
  bool has_layer = false;
};

CapturedGroups captured_groups(const Table& captures, bool v2, const std::vector<double>& group_col,
                               const std::vector<double>& frame_col, const std::vector<double>& id_col) {
  CapturedGroups c;
  std::size_t count = 0;
  for (double g : group_col) {
    if (g < 0.0) c.has_layer = true;
    else count = std::max(count, static_cast<std::size_t>(g) + 1);
  }
  // The standing water (rows of group -1) is built as one more group, recorded over [start, layer_end] only.
  c.layer_index = count;
  c.groups.resize(count + (c.has_layer ? 1 : 0));
  c.where.reserve(id_col.size());
  for (std::size_t r = 0; r < id_col.size(); ++r) {
    const auto gi = group_col[r] < 0.0 ? c.layer_index : static_cast<std::size_t>(group_col[r]);
    Group& g = c.groups[gi];
    const auto id = static_cast<std::uint64_t>(id_col[r]);
    g.capture_frame = static_cast<std::int64_t>(frame_col[r]);
    c.where[id].emplace_back(static_cast<std::uint32_t>(gi), static_cast<std::uint32_t>(g.ids.size()));
    g.ids.push_back(id);
    if (v2 && gi != c.layer_index) {
      g.entry.push_back(static_cast<float>(numbers(captures, "entry")[r]));
      g.core.push_back(numbers(captures, "core")[r] != 0.0 ? 1 : 0);
      g.duration = numbers(captures, "duration")[r];
      c.overlap = {numbers(captures, "overlap")[r], numbers(captures, "margin")[r],
                   static_cast<std::int64_t>(numbers(captures, "start")[r])};
    }
  }
  return c;
}

/// Sizes each group's record to the first and last frame its particles are in (the standing
/// water's: within [start, layer_end] only).
void size_records(const ParticleFrames& frames, const Table& captures, CapturedGroups& c) {
  std::vector<std::int64_t> first(c.groups.size(), -1), last(c.groups.size(), -1);
  std::int64_t layer_first = 0, layer_last = -1;
  if (c.has_layer) {
    layer_first = static_cast<std::int64_t>(numbers(captures, "start").front());
    layer_last = static_cast<std::int64_t>(numbers(captures, "layer_end").front());
  }
  for (std::size_t f = 0; f < frames.size(); ++f) {
    for (std::uint64_t id : frames.frame(f).ids()) {
      const auto it = c.where.find(id);
      if (it == c.where.end()) continue;
      for (const auto& [g, k] : it->second) {
        if (g == c.layer_index && (static_cast<std::int64_t>(f) < layer_first || static_cast<std::int64_t>(f) > layer_last)) continue;
        if (first[g] < 0) first[g] = static_cast<std::int64_t>(f);
        last[g] = static_cast<std::int64_t>(f);
      }
    }
  }
  for (std::size_t g = 0; g < c.groups.size(); ++g) {
    Group& grp = c.groups[g];
    if (first[g] < 0) throw NodeError("group " + std::to_string(g) + "'s particles are in none of the frames",
                                      "connect the same frames to CaptureBox and GroupDB");
    grp.first_frame = first[g];
    const std::size_t rows = static_cast<std::size_t>(last[g] - first[g] + 1);
    grp.trajectory.assign(rows * grp.size() * 3, 0.0f);
    grp.velocity.assign(rows * grp.size() * 3, 0.0f);
    grp.alive.assign(rows * grp.size(), 0);
    grp.velocity_at_capture.assign(grp.size() * 3, 0.0f);
  }
}

/// Every grouped particle's position (relative to `origin`) and velocity in each frame of its groups' records.
void record_trajectories(const ParticleFrames& frames, const Membership& where, const std::array<double, 3>& origin,
                         std::vector<Group>& groups) {
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const Particles& p = frames.frame(f);
    for (std::size_t i = 0; i < p.size(); ++i) {
      const auto it = where.find(p.ids()[i]);
      if (it == where.end()) continue;
      const auto x = p.absolute_position(i);
      const auto v = p.velocity(i);
      for (const auto& [g, k] : it->second) {
        Group& grp = groups[g];
        if (static_cast<std::int64_t>(f) < grp.first_frame || static_cast<std::int64_t>(f) > grp.last_frame()) continue;
        const std::size_t at = (f - static_cast<std::size_t>(grp.first_frame)) * grp.size() + k;
        for (int a = 0; a < 3; ++a) {
          grp.trajectory[3 * at + a] = static_cast<float>(x[a] - origin[a]);
          grp.velocity[3 * at + a] = v[a];
        }
        grp.alive[at] = 1;
        if (static_cast<std::int64_t>(f) == grp.capture_frame) {
          for (int a = 0; a < 3; ++a) grp.velocity_at_capture[3 * k + a] = v[a];
        }
      }
    }
  }
}

/// Frames before a particle's birth or after its removal hold its nearest recorded position
/// (so a reader that ignores `alive` sees no jump to 0).
void hold_unrecorded_positions(Group& grp) {
  const std::size_t n = grp.size(), rows = grp.frames();
  for (std::size_t k = 0; k < n; ++k) {
    std::size_t first_alive = rows, last_alive = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      if (grp.alive[r * n + k]) {
        first_alive = std::min(first_alive, r);
        last_alive = r;
      }
    }
    for (std::size_t r = 0; r < rows; ++r) {
      if (grp.alive[r * n + k]) continue;
      const std::size_t from = r < first_alive ? first_alive : last_alive;
      for (int a = 0; a < 3; ++a) grp.trajectory[3 * (r * n + k) + a] = grp.trajectory[3 * (from * n + k) + a];
    }
  }
}

/// Builds the database: every grouped particle's trajectory and simulated velocity over the frames in
/// which it exists, from its first to its last frame (emission to removal). A particle in the overlap
/// margin of two groups is stored in both.
std::shared_ptr<GroupDB> build(const ParticleFrames& frames, const Table& captures, const Vector& box) {
  const auto& group_col = numbers(captures, "group");
  const auto& frame_col = numbers(captures, "frame");
  const auto& id_col = numbers(captures, "id");
  const bool v2 = has_column(captures, "entry");
  if (box.values.size() != 6) throw NodeError("input 'box' must hold 6 numbers (lower xyz, upper xyz)");
  CapturedGroups c = captured_groups(captures, v2, group_col, frame_col, id_col);
  size_records(frames, captures, c);
  std::array<double, 3> origin{};
  for (int a = 0; a < 3; ++a) origin[a] = std::round(0.5 * (box.values[a] + box.values[3 + a]) * 1024.0) / 1024.0;
  record_trajectories(frames, c.where, origin, c.groups);
  for (Group& grp : c.groups) hold_unrecorded_positions(grp);
  if (v2) c.overlap.source_last_frame = static_cast<std::int64_t>(frames.size()) - 1;
  std::optional<Group> layer;
  if (c.has_layer) {
    layer = std::move(c.groups.back());
    c.groups.pop_back();
    layer->capture_frame = layer->first_frame;
  }
  Hasher h;
  frames.hash(h);
  return std::make_shared<GroupDB>(origin, std::array<double, 3>{box.values[0], box.values[1], box.values[2]},
                                   std::array<double, 3>{box.values[3], box.values[4], box.values[5]}, frames.fps(),
                                   h.hex(), std::move(c.groups), c.overlap, std::move(layer));
}

}  // namespace

class GroupDBNode final : public Node {
 public:
  explicit GroupDBNode(const Params& p) : file_(p.has("file") ? p.get_string("file") : "") {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "GroupDB";
    s.version = "3";  // 2: overlap margins, entry times, simulated velocities; 3: the source's last frame
    s.category = "database";
    s.doc =
        "The particle database: for each group its particle ids, each particle's whole trajectory from emission "
        "to the terminal boundary with the capture frame marked, velocities at capture, the capture box, the "
        "frame rate and the content hash of the simulation it came from (schema in docs/formats.md). Built from "
        "`frames` + a CaptureBox's `captures` and `box`, or loaded from `file` (a .h5 a Writer wrote from a "
        "GroupDB), so a database built once is reused by other graphs. A file of another type, schema version, "
        "or a truncated one is a clear error.";
    s.inputs = {PortSpec{"frames", ParticleFrames::type(), "the simulation", true},
                PortSpec{"captures", Table::type(), "a CaptureBox's captures", true},
                PortSpec{"box", Vector::type(), "a CaptureBox's box", true}};
    s.outputs = {PortSpec{"db", GroupDB::type(), "the database", false}};
    s.params = {file_param("file", "load the database from this .h5 instead of building it", false)};
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const bool from_file = !c.params.get_string("file").empty();
      const std::size_t wired = c.input_types.count("frames") + c.input_types.count("captures") + c.input_types.count("box");
      if (from_file && wired > 0) {
        problems.push_back({"file", "give either 'file' or the inputs frames, captures and box, not both",
                            "remove 'file' to build the database, or disconnect the inputs to load it"});
      } else if (!from_file && wired != 3) {
        problems.push_back({"", "connect frames, captures and box (from an SPHSolver and a CaptureBox), or set 'file'",
                            "e.g. inputs: {frames: sim.frames, captures: capture.captures, box: capture.box}"});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    if (!file_.empty()) {
      ValuePtr loaded;
      try {
        const h5::File f = h5::File::open(file_);
        loaded = GroupDB::load(f);
      } catch (const std::exception& e) {
        throw NodeError("cannot load the group database '" + file_ + "': " + e.what(),
                        "point 'file' at a .h5 written by a Writer from a GroupDB's db output, or rebuild it");
      }
      const auto db = std::static_pointer_cast<const GroupDB>(loaded);
      ctx.metric("groups", static_cast<double>(db->group_count()));  // not groups(): that reads them all
      ctx.set_output("db", std::const_pointer_cast<GroupDB>(db));
      return;
    }
    auto db = build(*ctx.input_as<ParticleFrames>("frames"), *ctx.input_as<Table>("captures"), *ctx.input_as<Vector>("box"));
    ctx.metric("groups", static_cast<double>(db->groups().size()));
    ctx.metric("mean_capture_interval_frames", db->mean_capture_interval());
    ctx.set_output("db", std::move(db));
  }

 private:
  std::string file_;
};

SPILLWAY_REGISTER_NODE(GroupDBNode);

}  // namespace spillway::database
