// The built-in Writer: saves any value to a file outside the cache, in a format it asks the
// FormatRegistry for (spillway/format.hpp): by the `format` parameter, or by the path's extension.
// It knows no value type but particle frames (written one file per frame) and the values that have
// axes (turned Y-up on request, axes.hpp): which format holds what, how it is written and what it
// refuses are the formats' own, registered by their families.
// Every file is written to a temporary beside its final name and renamed over it, so an
// interrupted run never leaves a half-written output behind.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <string>
#include <system_error>

#include "axes.hpp"
#include "frame_path.hpp"
#include "h5_stamp.hpp"
#include "spillway/common/files_table.hpp"
#include "spillway/common/temporary_file.hpp"
#include "spillway/format.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"
#include "spillway/value.hpp"

namespace spillway::io {

namespace {

namespace fs = std::filesystem;
using nodes::AtomicOutput;
using nodes::files_table;
using nodes::recorded_files;
using nodes::recorded_files_intact;

std::vector<std::string> format_names() {
  std::vector<std::string> names;
  for (const auto& f : FormatRegistry::instance().formats()) names.push_back(f.name);
  return names;
}

/// The `format` parameter's choices: auto, then every registered format.
std::vector<std::string> format_choices() {
  std::vector<std::string> choices = format_names();
  choices.insert(choices.begin(), "auto");
  return choices;
}

/// The format `requested` names, or ("auto") the one of the target's extension. Throws NodeError.
const FileFormat& resolve_format(const std::string& requested, const fs::path& target) {
  const FormatRegistry& registry = FormatRegistry::instance();
  if (requested != "auto") {
    if (const FileFormat* f = registry.find(requested)) return *f;
    throw NodeError("unknown format '" + requested + "'", "set format to one of " + spoken_list(format_choices()));
  }
  const std::string extension = target.extension().string();
  if (const FileFormat* f = registry.for_extension(extension)) return *f;  // any case
  std::vector<std::string> extensions;
  for (const auto& f : registry.formats()) extensions.insert(extensions.end(), f.extensions.begin(), f.extensions.end());
  const std::string shown = extension.empty() ? "no extension" : "extension '" + extension + "'";
  throw NodeError("cannot tell the output format of '" + target.string() + "' from its " + shown,
                  "end the path in " + spoken_list(extensions) + ", or set format to " + spoken_list(format_names()));
}

/// What the Writer's rules look at: the same whether known from the graph (types) or from the value.
struct Situation {
  std::string pattern;      ///< the `path` parameter
  std::string format;       ///< the `format` parameter
  std::string input_type;   ///< the value's type name (kAnyType when not known yet)
  bool per_frame = false;   ///< the input is per-frame
  std::string up_axis = "z";   ///< the `up_axis` parameter
  std::int64_t first_frame = 0;  ///< the `first_frame` parameter
};

/// The rules of the parameters that change what is written rather than where: `up_axis` needs a
/// value with positions, `first_frame` files numbered by frame.
std::optional<ParamProblem> broken_axes_rule(const Situation& s, bool numbered) {
  if (s.up_axis != "z" && s.input_type != kAnyType && !has_axes(s.input_type))
    return ParamProblem{"up_axis", "up_axis " + s.up_axis + " turns particles and meshes, and the input is a " +
                                       s.input_type,
                        "remove up_axis: a " + s.input_type + " has no positions to turn"};
  if (s.first_frame != 0 && !numbered)
    return ParamProblem{"first_frame", "first_frame offsets the frame numbers in file names, and this path has none",
                        "remove first_frame, or write a per-frame input (or a sequence) to a path with {frame:04d}"};
  return std::nullopt;
}

/// The Writer's rules, once: checked on the types when the graph is loaded (spec check) and on the
/// value when it is written (compute). The first broken rule, blaming the parameter that chose it.
std::optional<ParamProblem> broken_rule(const Situation& s) {
  const bool pattern = has_frame_pattern(s.pattern);
  const bool sequence = s.input_type == ParticleFrames::type();
  if (s.per_frame && !pattern) {
    fs::path suggestion(s.pattern);
    suggestion.replace_filename(suggestion.stem().string() + ".{frame:04d}" + suggestion.extension().string());
    return ParamProblem{"path", "the input is per-frame but the path has no frame pattern",
                        "add {frame:04d} so that each frame gets its own file, e.g. \"" +
                            suggestion.filename().string() + "\" (quote it in YAML)"};
  }
  if (!s.per_frame && !sequence && pattern)
    return ParamProblem{"path", "the path has a frame pattern but the input is not per-frame",
                        "remove the pattern, or connect a per-frame input"};
  try {
    (void)expand_frame_pattern(s.pattern, s.per_frame || sequence ? std::optional<std::int64_t>(0) : std::nullopt);
  } catch (const std::invalid_argument& e) {
    return ParamProblem{"path", e.what(), "use {frame}, {frame:04d} or #### in the path"};
  }
  const FileFormat* chosen = nullptr;
  try {
    chosen = &resolve_format(s.format, fs::path(s.pattern));  // the pattern's extension is every file's
  } catch (const NodeError& e) {
    return ParamProblem{s.format == "auto" ? "path" : "format", e.what(), e.hint};
  }
  // A sequence of frames goes to a format that holds particles one file per frame, or whole to one that
  // holds the sequence itself (HDF5).
  const bool frame_by_frame = sequence && !chosen->holds_type(s.input_type) && chosen->holds_type(Particles::type());
  if (frame_by_frame && !pattern) {
    std::string upper = chosen->name;
    std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) { return std::toupper(c); });
    return ParamProblem{"path", "the input is a sequence of particle frames but the path has no frame pattern",
                        "add {frame:04d} so that each frame gets its own " + upper + " file, or write one .h5 file"};
  }
  if (s.input_type != kAnyType && !chosen->holds_type(s.input_type) && !frame_by_frame)
    // Blame what chose the format: the extension of `path`, unless `format` was set.
    return ParamProblem{s.format == "auto" ? "path" : "format",
                        chosen->name + " holds only " + chosen->holds + ", and the input is a " + s.input_type,
                        "write it to " + files_holding(s.input_type) + " instead"};
  return broken_axes_rule(s, pattern);
}

struct Written {
  std::uintmax_t bytes = 0;
  std::string checksum;
};

/// Writes `value` to `target` in `format`, atomically; refusals and I/O errors come back as NodeError.
Written write_file(const ComputeContext& ctx, const fs::path& target, const FileFormat& format, const Value& value) {
  if (format.refuse) {
    if (auto refusal = format.refuse(value, target)) throw NodeError(refusal->message, refusal->hint);
  }
  try {
    AtomicOutput output(target);
    format.write(value, output.temporary());
    Written written{fs::file_size(output.temporary()), file_checksum64(output.temporary())};
    output.commit(ctx);
    return written;
  } catch (const Cancelled&) {
    throw;
  } catch (const NodeError&) {
    throw;
  } catch (const std::exception& e) {
    throw NodeError("cannot write '" + target.string() + "': " + e.what(),
                    "check that the folder is writable and the disk is not full");
  }
}

fs::path expand(const std::string& pattern, std::optional<std::int64_t> frame) {
  try {
    return expand_frame_pattern(pattern, frame);
  } catch (const std::invalid_argument& e) {
    throw NodeError(e.what(), "use {frame}, {frame:04d} or #### in the path");
  }
}

}  // namespace

/// Writes its input to a file in a registered format, atomically, with frame-numbered paths for
/// per-frame inputs.
class Writer final : public Node {
 public:
  explicit Writer(const Params& params)
      : path_(params.get_string("path")),
        format_(params.has("format") ? params.get_string("format") : "auto"),
        up_axis_(params.has("up_axis") ? params.get_string("up_axis") : "z"),
        first_frame_(params.has("first_frame") ? params.get_int("first_frame") : 0) {}

  // Declarative: the spec's text and parameters, and the check (the rules are broken_rule's).
  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Writer";
    s.version = "4";  // 2: up_axis and first_frame; 3: HDF5 files describe themselves (format, units, frame); 4: up_axis in them
    s.category = "io";
    s.doc =
        "Writes its input to a file outside the cache, in a file format registered by the node families "
        "(`spillway formats` lists them): tables as CSV or JSON, particles as binary PLY or as VTK XML PolyData "
        "(.vtp, with every attribute and the frame time, for ParaView), "
        "meshes as binary PLY or Wavefront OBJ, volumes (a MarchingCubes density) as OpenVDB .vdb, "
        "images (a Preview) as 8-bit RGB PNG, any value as HDF5. "
        "For a per-frame input the path must hold a frame pattern ({frame}, {frame:04d} or ####); a sequence of "
        "particle frames (an SPHSolver's output) goes to one file per frame with a pattern, or to one .h5 without. "
        "Spillway is Z-up (gravity along -z, metres): `up_axis: y` writes particles and meshes Y-up instead, "
        "for Houdini, Maya and OBJ importers (Blender's OBJ importer assumes Y-up; its PLY importer takes the "
        "file as it is, so leave PLY for Blender Z-up), and `first_frame` shifts the numbers in file names "
        "(1 for Houdini's $F, which starts at 1). "
        "Files are written to a temporary and renamed, so an interrupted run leaves no partial file.";
    s.inputs = {PortSpec{"value", kAnyType, "the value to write", false}};
    s.outputs = {PortSpec{"files", Table::type(), "the files written: path, bytes, checksum (XXH3-64)", false}};

    ParamSpec path;
    path.name = "path";
    path.type = ParamType::OutputPath;
    path.doc = "output file, relative to the graph file; may hold a frame pattern such as {frame:04d}";
    ParamSpec format;
    format.name = "format";
    format.type = ParamType::Enum;
    format.default_value = std::string("auto");
    format.choices_from = format_choices;
    format.doc = "file format; auto picks it from the extension (.csv, .json, .h5, .hdf5, .ply, .obj, .vtp, .vdb, .png); "
                 "the choices are the registered formats (`spillway formats`), plugins' included";
    ParamSpec up_axis;
    up_axis.name = "up_axis";
    up_axis.type = ParamType::Enum;
    up_axis.default_value = std::string("z");
    up_axis.choices = {"z", "y"};
    up_axis.doc = "the written files' up axis: z as computed (Blender, ParaView), or y (Houdini, Maya, OBJ "
                  "importers): (x, y, z) -> (x, z, -y) on positions, velocities, vertices and normals, in every format";
    ParamSpec first_frame;
    first_frame.name = "first_frame";
    first_frame.type = ParamType::Int;
    first_frame.default_value = std::int64_t{0};
    first_frame.doc = "added to the frame number in file names: 1 numbers frame 0's file 0001 (Houdini's $F); "
                      "a sequence's frame k is written as k + first_frame";
    s.params = {path, format, up_axis, first_frame};

    s.frames = FrameMode::Inherit;
    s.disk_cache = true;
    s.writes_files = true;
    s.check = [](const NodeCheckContext& c) {
      const auto input = c.input_types.find("value");
      const Situation situation{c.params.get_string("path"), c.params.get_string("format"),
                                input == c.input_types.end() ? std::string(kAnyType) : input->second, c.per_frame,
                                // A caller's own Params may lack the defaults of the newer parameters.
                                c.params.has("up_axis") ? c.params.get_string("up_axis") : "z",
                                c.params.has("first_frame") ? c.params.get_int("first_frame") : 0};
      std::vector<ParamProblem> problems;
      if (auto problem = broken_rule(situation)) problems.push_back(std::move(*problem));
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const ValuePtr value = ctx.input("value");
    if (!value) throw NodeError("input 'value' is not connected", "connect the value to write to 'value'");
    const std::optional<std::int64_t> frame = ctx.frame();
    if (auto problem = broken_rule({path_, format_, value->type_name(), frame.has_value(), up_axis_, first_frame_}))
      throw NodeError(problem->message, problem->hint);

    if (const auto* sequence = dynamic_cast<const ParticleFrames*>(value.get());
        sequence != nullptr && has_frame_pattern(path_)) {
      write_sequence(ctx, *sequence);
      return;
    }
    const fs::path target = expand(path_, frame ? std::optional(*frame + first_frame_) : std::nullopt);
    const StampScope stamp(FrameStamp{frame, std::nullopt, up_axis_ == "y" ? 'y' : 'z'});  // the HDF5 file's attributes
    const Written written = write_file(ctx, target, resolve_format(format_, target), *axes(value));
    ctx.metric("bytes_written", static_cast<double>(written.bytes));
    ctx.set_output("files", files_table({target.string()}, {static_cast<double>(written.bytes)}, {written.checksum}));
  }

  /// The value as the files hold it: turned Y-up when asked (broken_rule checked that it can be).
  ValuePtr axes(const ValuePtr& value) const { return up_axis_ == "y" ? to_y_up(value) : value; }

  /// A sequence of particle frames to one file per frame, frame k to the pattern at k + first_frame.
  void write_sequence(ComputeContext& ctx, const ParticleFrames& sequence) {
    std::vector<std::string> paths, checksums;
    std::vector<double> bytes;
    double total = 0.0;
    for (std::size_t k = 0; k < sequence.size(); ++k) {
      const fs::path target = expand(path_, static_cast<std::int64_t>(k) + first_frame_);
      // Frame by frame, so that a Y-up copy of the sequence never exists whole.
      const StampScope stamp(FrameStamp{static_cast<std::int64_t>(k), sequence.fps(), up_axis_ == "y" ? 'y' : 'z'});
      const Written written = write_file(ctx, target, resolve_format(format_, target), *axes(sequence.frame_ptr(k)));
      paths.push_back(target.string());
      bytes.push_back(static_cast<double>(written.bytes));
      checksums.push_back(written.checksum);
      total += static_cast<double>(written.bytes);
      ctx.progress(static_cast<double>(k + 1) / static_cast<double>(sequence.size()));
    }
    ctx.metric("bytes_written", total);
    ctx.metric("files_written", static_cast<double>(sequence.size()));
    ctx.set_output("files", files_table(std::move(paths), std::move(bytes), std::move(checksums)));
  }

  bool cached_outputs_valid(const std::map<std::string, ValuePtr>& outputs) const override {
    const Table* files = recorded_files(outputs);
    return files != nullptr && recorded_files_intact(*files, [this](const std::string& p) { return where_now(p); });
  }

 private:
  /// Where a file recorded by an earlier run lies now: the record holds absolute paths, and the
  /// key holds the path relative to the graph's folder, so after the project folder moved the
  /// entry is found and its files are looked for beside this run's path (the folder of `path`,
  /// when no frame pattern is in it), not where they were.
  fs::path where_now(const fs::path& recorded) const {
    const fs::path folder = fs::path(path_).parent_path();
    const std::string f = folder.string();
    if (f.find('{') != std::string::npos || f.find('#') != std::string::npos) return recorded;
    return folder / recorded.filename();
  }

  std::string path_;
  std::string format_;
  std::string up_axis_;
  std::int64_t first_frame_;
};

SPILLWAY_REGISTER_NODE(Writer);

}  // namespace spillway::io
