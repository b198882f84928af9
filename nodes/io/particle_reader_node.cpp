// The ParticleReader node: a sequence of particle frames simulated elsewhere (Houdini, Blender,
// RealFlow, SPlisHSPlasH, PySPH, or an earlier Spillway run) read from files named by a frame
// pattern, so that a graph can go outside simulation -> CaptureBox -> database -> endless.
//
// What a file may hold is decided per file, not trusted from the first one: every frame is
// checked (counts against file sizes, finite values, unique ids), and every file's content enters
// the cache key through the path parameter's files_from, so an edited frame recomputes.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "frame_path.hpp"
#include "ply_read.hpp"
#include "spillway/common/param_builders.hpp"
#include "spillway/h5.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::io {

namespace {

namespace fs = std::filesystem;
using nodes::enum_param;
using nodes::float_param;
using nodes::int_param;

/// More files than this in one sequence is a typo in the range, not a simulation.
constexpr std::int64_t kMaxFiles = 1000000;
/// `last`'s default: no range given.
constexpr std::int64_t kNoLast = -1;

// The names other programs give the columns, tried in this order ("auto").
const std::vector<std::vector<std::string>> kPositionNames = {
    {"x", "y", "z"}, {"px", "py", "pz"}, {"position_x", "position_y", "position_z"}, {"pos_x", "pos_y", "pos_z"}};
const std::vector<std::vector<std::string>> kVelocityNames = {
    {"vx", "vy", "vz"},          {"velocity_x", "velocity_y", "velocity_z"}, {"v_x", "v_y", "v_z"},
    {"vel_x", "vel_y", "vel_z"}, {"velx", "vely", "velz"},                   {"u", "v", "w"}};
const std::vector<std::string> kIdNames = {"id", "ids", "index", "particle_id", "particleid", "pid", "ID", "Id"};
const std::vector<std::string> kDensityNames = {"density", "rho", "dens"};

bool is_h5(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".h5" || ext == ".hdf5";
}

std::string joined(const std::vector<std::string>& names, const char* sep = " ") {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : sep) + n;
  return out;
}

/// The files `value` names: one per frame first..last of its pattern, or the one file it is.
std::vector<std::string> frame_files(const std::string& value, const Params& params) {
  if (!has_frame_pattern(value)) return {value};
  const std::int64_t first = params.get_int("first"), last = params.get_int("last");
  if (last < first) return {};  // the spec's check says what to set
  if (last - first >= kMaxFiles)
    throw std::invalid_argument("frames " + std::to_string(first) + ".." + std::to_string(last) + " are more than " +
                                std::to_string(kMaxFiles) + " files");
  std::vector<std::string> files;
  for (std::int64_t f = first; f <= last; ++f) files.push_back(expand_frame_pattern(value, f));
  return files;
}

/// The property names of a `velocity` value such as "u v w" or "u,v,w".
std::vector<std::string> velocity_names(std::string text) {
  std::replace(text.begin(), text.end(), ',', ' ');
  std::vector<std::string> names;
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t end = std::min(text.find(' ', i), text.size());
    if (end > i) names.push_back(text.substr(i, end - i));
    i = end + 1;
  }
  return names;
}

/// One frame as read, in the file's own axes and units; velocities empty until known.
struct RawFrame {
  std::string file;
  std::vector<std::uint64_t> ids;
  std::vector<double> xyz;
  std::vector<double> velocity;
  std::optional<std::vector<float>> density, weight;
  std::size_t size() const { return xyz.size() / 3; }
};

struct Options {
  std::string ids, velocity, density;
};

/// A reading problem: what is wrong with which file, blaming the parameter that would fix it.
[[noreturn]] void bad_file(const std::string& file, const std::string& param, const std::string& why,
                           const std::string& hint) {
  throw NodeError("parameter '" + param + "': '" + file + "' " + why, hint);
}

/// The first triple of `candidates` that the file has all three of.
std::optional<std::vector<std::string>> find_triple(const PlyVertices& v,
                                                     const std::vector<std::vector<std::string>>& candidates) {
  for (const auto& names : candidates)
    if (v.column(names[0]) && v.column(names[1]) && v.column(names[2])) return names;
  return std::nullopt;
}

/// Copies a column, refusing a non-finite value with the file, property and vertex that hold it.
void check_finite(const RawFrame& f, const std::string& name, const std::vector<double>& column) {
  for (std::size_t i = 0; i < column.size(); ++i)
    if (!std::isfinite(column[i]))
      bad_file(f.file, "path", "holds a non-finite value (" + std::to_string(column[i]) + ") in property '" + name +
                                   "' of vertex " + std::to_string(i),
               "fix or re-export the frame; a simulation that blew up cannot be captured");
}

std::vector<double> interleave(const PlyVertices& v, const std::vector<std::string>& names, RawFrame& f) {
  std::vector<double> out(3 * v.count);
  for (std::size_t k = 0; k < 3; ++k) {
    const std::vector<double>& c = *v.column(names[k]);
    check_finite(f, names[k], c);
    for (std::size_t i = 0; i < v.count; ++i) out[3 * i + k] = c[i];
  }
  return out;
}

/// Ids from one column (or the id_hi/id_lo pair this project's Writer uses above 2^32): whole, >= 0.
void read_ids(const PlyVertices& v, const Options& o, RawFrame& f) {
  if (o.ids == "order") return;  // numbered later, once every frame's count is known
  std::vector<std::string> names;
  if (o.ids != "auto") names = {o.ids};
  else if (v.column("id_hi") && v.column("id_lo")) names = {"id_hi", "id_lo"};
  else
    for (const auto& n : kIdNames)
      if (v.column(n)) {
        names = {n};
        break;
      }
  if (names.empty() || !v.column(names[0]))
    bad_file(f.file, "ids",
             o.ids == "auto" ? "has no particle ids (none of the properties " + joined(kIdNames, ", ") + "); it has " +
                                   v.describe_properties()
                             : "has no property '" + o.ids + "'; it has " + v.describe_properties(),
             "set ids: to the property that holds stable particle ids (CaptureBox follows each particle by its id), "
             "or ids: order if particle i is the same particle in every frame (then every frame must have the same count)");
  f.ids.resize(v.count);
  for (std::size_t i = 0; i < v.count; ++i) {
    std::uint64_t id = 0;
    for (const auto& n : names) {
      const double d = (*v.column(n))[i];
      if (!(d >= 0.0 && d < 9007199254740992.0 && d == std::floor(d)))
        bad_file(f.file, "ids", "property '" + n + "' of vertex " + std::to_string(i) + " is " + std::to_string(d) +
                                    ", not a whole number >= 0",
                 "set ids: to the property that holds the particle ids, or ids: order");
      id = names.size() == 2 && n == "id_hi" ? static_cast<std::uint64_t>(d) << 32 : id + static_cast<std::uint64_t>(d);
    }
    f.ids[i] = id;
  }
}

/// Velocity from named columns or the common names; left empty for "zero" and "difference".
void read_velocity(const PlyVertices& v, const Options& o, RawFrame& f) {
  if (o.velocity == "zero" || o.velocity == "difference") return;
  std::optional<std::vector<std::string>> names;
  if (o.velocity == "auto") {
    names = find_triple(v, kVelocityNames);
  } else {
    const std::vector<std::string> given = velocity_names(o.velocity);
    if (given.size() == 3 && find_triple(v, {given})) names = given;
  }
  if (!names) {
    std::string common;
    for (const auto& t : kVelocityNames) common += (common.empty() ? "" : ", ") + joined(t);
    bad_file(f.file, "velocity",
             o.velocity == "auto" ? "has no velocity (none of " + common + "); it has " + v.describe_properties()
                                  : "has no properties '" + o.velocity + "'; it has " + v.describe_properties(),
             "set velocity: to its three velocity properties (e.g. velocity: \"u v w\"), velocity: difference to "
             "take it from the positions of neighbouring frames, or velocity: zero");
  }
  f.velocity = interleave(v, *names, f);
}

RawFrame frame_from_ply(const std::string& file, const Options& o) {
  PlyVertices v;
  try {
    v = read_ply_vertices(file);
  } catch (const std::runtime_error& e) {
    bad_file(file, "path", std::string("is not a PLY file Spillway can read: ") + e.what(),
             "re-export the frame as PLY (ASCII or binary) with one vertex per particle");
  }
  RawFrame f;
  f.file = file;
  const auto xyz = find_triple(v, kPositionNames);
  if (!xyz)
    bad_file(file, "path", "has no positions (x y z); it has " + v.describe_properties(),
             "export the particles' positions as properties x, y and z");
  f.xyz = interleave(v, *xyz, f);
  read_ids(v, o, f);
  read_velocity(v, o, f);
  std::vector<std::string> density = o.density == "auto" ? kDensityNames : std::vector<std::string>{o.density};
  if (o.density == "none") density.clear();
  for (const auto& n : density) {
    if (const auto* c = v.column(n)) {
      check_finite(f, n, *c);
      f.density = std::vector<float>(c->begin(), c->end());
      break;
    }
  }
  if (!f.density && o.density != "auto" && o.density != "none")
    bad_file(file, "density", "has no property '" + o.density + "'; it has " + v.describe_properties(),
             "set density: to the property that holds it, or density: none");
  return f;
}

RawFrame frame_from_particles(const std::string& file, const Particles& p) {
  RawFrame f;
  f.file = file;
  f.ids.assign(p.ids().begin(), p.ids().end());
  f.xyz.resize(3 * p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto a = p.absolute_position(i);
    std::copy(a.begin(), a.end(), f.xyz.begin() + static_cast<std::ptrdiff_t>(3 * i));
  }
  f.velocity.assign(p.velocities().begin(), p.velocities().end());
  if (p.has_density()) f.density = std::vector<float>(p.density().begin(), p.density().end());
  if (p.has_weight()) f.weight = std::vector<float>(p.weight().begin(), p.weight().end());
  return f;
}

/// This project's HDF5: a `particles` file (one frame), or, when `whole` is allowed, a
/// `particle_frames` file (a sequence, whose fps is returned through `fps`).
std::vector<RawFrame> frames_from_h5(const std::string& file, bool whole, double& fps) {
  try {
    const h5::File in = h5::File::open(file);
    const std::string type = in.has_attr("type") ? in.attr_string("type") : std::string("(none)");
    if (type == Particles::type()) return {frame_from_particles(file, static_cast<const Particles&>(*Particles::load(in)))};
    if (type != ParticleFrames::type() || !whole)
      bad_file(file, "path", "holds a value of type '" + type + "', not " + (whole ? "particles or particle_frames" : "particles"),
               whole ? "read a file a Writer wrote from particles or particle frames"
                     : "a frame pattern names one particles file per frame; read a particle_frames file without a pattern");
    const auto seq = std::static_pointer_cast<const ParticleFrames>(ParticleFrames::load(in));
    fps = seq->fps();
    std::vector<RawFrame> out;
    for (std::size_t k = 0; k < seq->size(); ++k) out.push_back(frame_from_particles(file, seq->frame(k)));
    return out;
  } catch (const h5::Error& e) {
    bad_file(file, "path", std::string("is not an HDF5 particle file Spillway can read: ") + e.what(),
             "write it with a Writer from particles (one file per frame) or particle frames (one file)");
  } catch (const std::invalid_argument& e) {
    bad_file(file, "path", std::string("is damaged: ") + e.what(), "write it again");
  }
}

/// The spec's check: the range, the rate and the id/velocity sources, before anything is read.
std::vector<ParamProblem> check_reader(const NodeCheckContext& c) {
  std::vector<ParamProblem> problems;
  const std::string& file = c.params.get_string("path");
  const bool pattern = has_frame_pattern(file);
  const std::int64_t first = c.params.get_int("first"), last = c.params.get_int("last");
  if (pattern && last == kNoLast)
    problems.push_back({"last", "the path has a frame pattern but no last frame",
                        "set last: to the number of the last file (first is " + std::to_string(first) + ")"});
  else if (pattern && last < first)
    problems.push_back({"last", "last (" + std::to_string(last) + ") is before first (" + std::to_string(first) + ")",
                        "set last >= first"});
  if (!pattern && (last != kNoLast || first != 0))
    problems.push_back({"path", "first or last is set but the path has no frame pattern",
                        "add {frame:04d} (or ####) to the path where the frame number is, e.g. \"in/frame.{frame:04d}.ply\""});
  if (c.params.get_float("fps") == 0.0 && (pattern || !is_h5(file)))
    problems.push_back({"fps", "the frame rate of the files is not known",
                        "set fps: to the rate they were written at (e.g. 24 or 30)"});
  const std::string& v = c.params.get_string("velocity");
  if (v != "auto" && v != "zero" && v != "difference" && velocity_names(v).size() != 3)
    problems.push_back({"velocity", "'" + v + "' is not auto, zero, difference or three property names",
                        "write e.g. velocity: \"vx vy vz\", or velocity: difference to take it from the positions"});
  if (is_h5(file))
    for (const char* name : {"ids", "velocity", "density"})
      if (c.params.get_string(name) != "auto")
        problems.push_back({name, "HDF5 particle files hold their own ids, velocity and density",
                            std::string("leave ") + name + " at auto for .h5 files"});
  return problems;
}

}  // namespace

/// Reads particle frames written by another program (PLY) or an earlier run (HDF5).
class ParticleReader final : public Node {
 public:
  explicit ParticleReader(const Params& p)
      : params_(p),
        path_(p.get_string("path")),
        fps_(p.get_float("fps")),
        scale_(p.get_float("scale")),
        y_up_(p.get_string("up_axis") == "y"),
        options_{p.get_string("ids"), p.get_string("velocity"), p.get_string("density")} {}

  static NodeSpec spec();

  void compute(ComputeContext& ctx) override {
    const std::vector<std::string> files = frame_files(path_, params_);
    if (files.empty()) throw NodeError("parameter 'last': no frames to read", "set last >= first");
    std::vector<RawFrame> raw;
    double file_fps = 0.0;
    for (std::size_t k = 0; k < files.size(); ++k) {
      if (is_h5(files[k])) {
        for (auto& f : frames_from_h5(files[k], files.size() == 1 && !has_frame_pattern(path_), file_fps))
          raw.push_back(std::move(f));
      } else {
        raw.push_back(frame_from_ply(files[k], options_));
      }
      ctx.progress(0.8 * static_cast<double>(k + 1) / static_cast<double>(files.size()));
    }
    const double fps = fps_ > 0.0 ? fps_ : file_fps;
    if (!(fps > 0.0))
      throw NodeError("parameter 'fps': the frames' rate is not known ('" + files.front() + "' does not record it)",
                      "set fps: to the rate the frames were written at (e.g. 24 or 30)");
    if (options_.ids == "order") number_by_order(raw);
    if (options_.velocity == "zero")
      for (auto& f : raw) f.velocity.assign(f.xyz.size(), 0.0);
    if (options_.velocity == "difference") differentiate(raw, fps);
    std::vector<ParticleFrames::FramePtr> frames;
    std::size_t most = 0;
    for (std::size_t k = 0; k < raw.size(); ++k) {
      frames.push_back(build(raw[k], static_cast<double>(k) / fps));
      most = std::max(most, raw[k].size());
      raw[k] = RawFrame{};  // the built frame holds it now: keep one copy in memory
    }
    ctx.metric("frames", static_cast<double>(frames.size()));
    ctx.metric("most_particles", static_cast<double>(most));
    ctx.set_output("frames", std::make_shared<ParticleFrames>(fps, 0.0, std::move(frames)));
  }

 private:
  /// ids: order — particle i of every frame is the same particle, which only holds with one count.
  static void number_by_order(std::vector<RawFrame>& raw) {
    for (const auto& f : raw)
      if (f.size() != raw.front().size())
        bad_file(f.file, "ids",
                 "has " + std::to_string(f.size()) + " particles and '" + raw.front().file + "' has " +
                     std::to_string(raw.front().size()) + ": ids: order needs the same particles in every frame",
                 "export stable particle ids (an id attribute) and set ids: to its name");
    for (auto& f : raw) {
      f.ids.resize(f.size());
      for (std::size_t i = 0; i < f.size(); ++i) f.ids[i] = i;
    }
  }

  /// velocity: difference — by id, central where a particle is in both neighbouring frames, else one-sided.
  static void differentiate(std::vector<RawFrame>& raw, double fps) {
    std::vector<std::unordered_map<std::uint64_t, std::size_t>> index(raw.size());
    for (std::size_t k = 0; k < raw.size(); ++k)
      for (std::size_t i = 0; i < raw[k].ids.size(); ++i) index[k].emplace(raw[k].ids[i], i);
    for (std::size_t k = 0; k < raw.size(); ++k) {
      RawFrame& f = raw[k];
      f.velocity.assign(f.xyz.size(), 0.0);
      for (std::size_t i = 0; i < f.size(); ++i) {
        const double* here = &f.xyz[3 * i];
        const double* before = here;
        const double* after = here;
        if (k > 0)
          if (auto it = index[k - 1].find(f.ids[i]); it != index[k - 1].end()) before = &raw[k - 1].xyz[3 * it->second];
        if (k + 1 < raw.size())
          if (auto it = index[k + 1].find(f.ids[i]); it != index[k + 1].end()) after = &raw[k + 1].xyz[3 * it->second];
        const double frames = (before != here ? 1.0 : 0.0) + (after != here ? 1.0 : 0.0);
        if (frames == 0.0) continue;
        for (std::size_t a = 0; a < 3; ++a) f.velocity[3 * i + a] = (after[a] - before[a]) * fps / frames;
      }
    }
  }

  /// The file's axes and units to Spillway's (metres, Z-up): scale, then Y-up turned so +y becomes +z.
  std::array<double, 3> to_spillway(const double* v) const {
    const std::array<double, 3> s{scale_ * v[0], scale_ * v[1], scale_ * v[2]};
    return y_up_ ? std::array<double, 3>{s[0], -s[2], s[1]} : s;
  }

  ParticleFrames::FramePtr build(const RawFrame& f, double time) const {
    ParticlesBuilder b;
    b.reserve(f.size()).time(time);
    for (std::size_t i = 0; i < f.size(); ++i)
      b.add(f.ids[i], to_spillway(&f.xyz[3 * i]), to_spillway(&f.velocity[3 * i]),
            f.density ? std::optional<float>((*f.density)[i]) : std::nullopt,
            f.weight ? std::optional<float>((*f.weight)[i]) : std::nullopt);
    try {
      return std::make_shared<const Particles>(std::move(b).build());
    } catch (const std::invalid_argument& e) {
      std::string why = e.what();
      if (why.rfind("particles: ", 0) == 0) why.erase(0, 11);
      bad_file(f.file, "ids", "has a " + why,
               "ids must be unique within a frame: set ids: to the property that holds unique particle ids");
    }
  }

  Params params_;
  std::string path_;
  double fps_;
  double scale_;
  bool y_up_;
  Options options_;
};

NodeSpec ParticleReader::spec() {
  NodeSpec s;
  s.type = "ParticleReader";
  s.version = "1";
  s.category = "io";
  s.doc =
      "Reads a sequence of particle frames simulated elsewhere, one file per frame named by a frame pattern "
      "(`path: \"in/fluid.{frame:04d}.ply\"` with `first` and `last`), so that a graph can go from an outside "
      "simulation to CaptureBox, GroupDB and endless frames. PLY files (ASCII or binary of either byte order, as "
      "Houdini, Blender, SPlisHSPlasH or PySPH write them) may hold their properties in any order and of any "
      "scalar type; positions are x y z, velocity is found under vx vy vz, velocity_x..., v_x..., vel_x..., "
      "velx... or u v w (or named, taken from neighbouring frames, or zero), ids under id, ids, index, "
      "particle_id, pid (or id_hi id_lo), density under density or rho; other properties are ignored. HDF5 "
      "files are this project's: one `particles` file per frame, or, without a pattern, one `particle_frames` "
      "file (a Writer's .h5 of an SPHSolver's frames). `scale` turns the files' length unit into metres and "
      "`up_axis: y` turns Y-up data (Houdini, Maya, Blender's exporters) upright in Spillway's Z-up world "
      "(x, y, z) -> (x, -z, y). Frame k of the output (the k-th file) is at time k / fps. CaptureBox follows "
      "particles by id, so ids must be stable over frames: a file without them is an error that says what to "
      "set. A missing file (the first missing one is named when the graph loads), a malformed header, "
      "truncated data, a vertex count the file's size cannot hold, a non-finite value or a duplicate id is an "
      "error naming the file. Every file's content enters the cache key: editing a frame recomputes.";
  s.outputs = {PortSpec{"frames", ParticleFrames::type(), "the particle frames, in metres, Z-up", false}};
  ParamSpec path = nodes::file_param(
      "path", "the frame files, relative to the graph file: a pattern such as in/frame.{frame:04d}.ply (or ####), "
              "or one .h5 file holding particle frames");
  path.files_from = frame_files;
  ParamSpec ids;
  ids.name = "ids";
  ids.type = ParamType::String;
  ids.default_value = std::string("auto");
  ids.doc = "where ids come from: auto (a property named id, ids, index, particle_id or pid), a property's name, "
            "or order (particle i is the same in every frame; needs equal counts)";
  ParamSpec velocity = ids;
  velocity.name = "velocity";
  velocity.doc = "auto (common names), three property names (\"u v w\"), difference (from neighbouring "
                 "frames' positions, by id) or zero";
  ParamSpec density = ids;
  density.name = "density";
  density.doc = "auto (density or rho when present), a property's name, or none";
  s.params = {
      path,
      int_param("first", 0, "the first frame number the pattern is expanded with (Houdini's $F starts at 1)", 0),
      int_param("last", kNoLast, "the last frame number read (required with a pattern)", kNoLast),
      float_param("fps", 0.0, "1/s", "frames per second of the files (0: the rate an HDF5 sequence records)", 0.0, 1e6),
      float_param("scale", 1.0, "m", "metres per file unit, applied to positions and velocities (centimetres: 0.01)",
                  1e-9, 1e9),
      enum_param("up_axis", "z", {"z", "y"}, "the files' up axis; y is turned so that it becomes Spillway's z"),
      ids,
      velocity,
      density,
  };
  s.check = check_reader;
  return s;
}

SPILLWAY_REGISTER_NODE(ParticleReader);

}  // namespace spillway::io
