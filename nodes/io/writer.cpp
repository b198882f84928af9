// The built-in Writer: saves any value to a file outside the cache.
//
// Tables go to CSV or JSON for spreadsheets and plotting scripts; particles to
// binary PLY for ParaView and Blender; meshes to binary PLY or OBJ; volumes (a
// MarchingCubes density field) to OpenVDB .vdb; images (Preview) to PNG; any value goes to HDF5. Every file is
// written to a temporary beside its final name and renamed over it, so an
// interrupted run never leaves a half-written output behind.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <span>
#include <string>
#include <system_error>

#include <nlohmann/json.hpp>

#include "../surface/density_grid.hpp"
#include "../surface/mesh.hpp"
#include "../preview/image.hpp"
#include "../surface/mesh_io.hpp"
#include "frame_path.hpp"
#include "ply.hpp"
#include "png.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"
#include "spillway/value.hpp"

namespace spillway::io {

namespace {

namespace fs = std::filesystem;

enum class Format { Csv, Json, H5, Ply, Obj, Vdb, Png };

const char* format_name(Format format) {
  switch (format) {
    case Format::Csv:
      return "csv";
    case Format::Json:
      return "json";
    case Format::H5:
      return "h5";
    case Format::Ply:
      return "ply";
    case Format::Obj:
      return "obj";
    case Format::Vdb:
      return "vdb";
    case Format::Png:
      return "png";
  }
  return "?";
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

Format resolve_format(const std::string& requested, const fs::path& target) {
  if (requested == "csv") return Format::Csv;
  if (requested == "json") return Format::Json;
  if (requested == "h5") return Format::H5;
  if (requested == "ply") return Format::Ply;
  if (requested == "obj") return Format::Obj;
  if (requested == "vdb") return Format::Vdb;
  if (requested == "png") return Format::Png;
  if (requested != "auto") {
    throw NodeError("unknown format '" + requested + "'",
                    "set format to one of auto, csv, json, h5, ply, obj, vdb, png");
  }
  const std::string extension = lower(target.extension().string());
  if (extension == ".csv") return Format::Csv;
  if (extension == ".json") return Format::Json;
  if (extension == ".h5" || extension == ".hdf5") return Format::H5;
  if (extension == ".ply") return Format::Ply;
  if (extension == ".obj") return Format::Obj;
  if (extension == ".vdb") return Format::Vdb;
  if (extension == ".png") return Format::Png;
  const std::string shown = extension.empty() ? "no extension" : "extension '" + target.extension().string() + "'";
  throw NodeError("cannot tell the output format of '" + target.string() + "' from its " + shown,
                  "end the path in .csv, .json, .h5, .hdf5, .ply, .obj, .vdb or .png, or set format to csv, json, h5, "
                  "ply, obj, vdb or png");
}

/// Whether a format other than HDF5 holds values of a type (by name), and how messages say
/// what it holds. PLY holds particles and meshes; its messages keep their original wording.
bool holds_type(Format format, const std::string& type) {
  switch (format) {
    case Format::H5:
      return true;
    case Format::Ply:
      return type == Particles::type() || type == surface::Mesh::type();
    case Format::Obj:
      return type == surface::Mesh::type();
    case Format::Vdb:
      return type == surface::Volume::type();
    case Format::Png:
      return type == preview::Image::type();
    case Format::Csv:
    case Format::Json:
      return type == Table::type();
  }
  return false;
}
const char* holds_what(Format format) {
  switch (format) {
    case Format::Ply:
      return "particles";
    case Format::Obj:
      return "meshes";
    case Format::Vdb:
      return "volumes";
    case Format::Png:
      return "images";
    default:
      return "tables";
  }
}

bool format_holds(Format format, const Value& value) {
  switch (format) {
    case Format::H5:
      return true;
    case Format::Ply:
      return dynamic_cast<const Particles*>(&value) != nullptr ||  // (a sequence is written frame by frame)
             dynamic_cast<const surface::Mesh*>(&value) != nullptr;
    case Format::Obj:
      return dynamic_cast<const surface::Mesh*>(&value) != nullptr;
    case Format::Vdb:
      return dynamic_cast<const surface::Volume*>(&value) != nullptr;
    case Format::Png:
      return dynamic_cast<const preview::Image*>(&value) != nullptr;
    case Format::Csv:
    case Format::Json:
      return dynamic_cast<const Table*>(&value) != nullptr;
  }
  return false;
}

std::string alternative_for(const std::string& type) {
  if (type == Particles::type()) return "write it to a .ply or .h5 file instead";
  if (type == Table::type()) return "write it to a .csv, .json or .h5 file instead";
  if (type == surface::Mesh::type()) return "write it to a .ply, .obj or .h5 file instead";
  if (type == surface::Volume::type()) return "write it to a .vdb or .h5 file instead";
  if (type == preview::Image::type()) return "write it to a .png or .h5 file instead";
  return "write it to an .h5 file instead";
}

std::string format_double(double v) {
  // The shortest form that reads back to the same double: exact, and still
  // readable for the 0.1s a person typed in.
  // Fixed notation in the range people read (frame numbers, metres, counts), so
  // 1000000 stays 1000000 rather than 1e+06.
  char buffer[400];
  const double a = std::fabs(v);
  const bool fixed = a == 0.0 || (a >= 1e-5 && a < 1e16);
  const auto result = fixed ? std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::fixed)
                            : std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

void append_csv_field(std::string& out, const std::string& field) {
  if (field.find_first_of(",\"\n\r") == std::string::npos) {
    out += field;
    return;
  }
  out += '"';
  for (char c : field) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
}

std::string table_to_csv(const Table& table) {
  std::string out;
  const auto& names = table.names();
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (c != 0) out += ',';
    append_csv_field(out, names[c]);
  }
  out += '\n';
  const auto& columns = table.columns();
  for (std::size_t r = 0; r < table.rows(); ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      if (c != 0) out += ',';
      if (const auto* doubles = std::get_if<std::vector<double>>(&columns[c])) {
        out += format_double((*doubles)[r]);
      } else {
        append_csv_field(out, std::get<std::vector<std::string>>(columns[c])[r]);
      }
    }
    out += '\n';
  }
  return out;
}

std::string table_to_json(const Table& table) {
  // ordered_json keeps the table's column order, as the CSV does.
  nlohmann::ordered_json document = nlohmann::ordered_json::object();
  const auto& names = table.names();
  const auto& columns = table.columns();
  for (std::size_t c = 0; c < names.size(); ++c) {
    std::visit([&](const auto& values) { document[names[c]] = values; }, columns[c]);
  }
  return document.dump(2) + "\n";
}

std::string temporary_name(const fs::path& target) {
  // Unique per process (pid) and per call (random), so that parallel frames and
  // concurrent runs into one folder never share a temporary.
  thread_local std::mt19937_64 generator{std::random_device{}()};
  char suffix[17];
  const auto result = std::to_chars(suffix, suffix + 16, generator(), 16);
  return "." + target.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
         std::string(suffix, result.ptr);
}

/// A temporary file that is removed unless committed over its final name.
class AtomicOutput {
 public:
  explicit AtomicOutput(fs::path target) : target_(std::move(target)) {
    if (target_.has_parent_path()) fs::create_directories(target_.parent_path());
    temporary_ = target_.parent_path() / temporary_name(target_);
  }
  ~AtomicOutput() {
    if (!committed_) {
      std::error_code ignored;
      fs::remove(temporary_, ignored);
    }
  }
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const fs::path& temporary() const { return temporary_; }

  /// Renames the temporary over the target; the last chance to honour Ctrl-C.
  void commit(const ComputeContext& ctx) {
    ctx.check_cancelled();
    fs::rename(temporary_, target_);
    committed_ = true;
  }

 private:
  fs::path target_;
  fs::path temporary_;
  bool committed_ = false;
};

void write_bytes(const fs::path& file, const std::string& content) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(std::string("cannot create file: ") + std::strerror(errno));
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  out.close();
  if (!out) throw std::runtime_error(std::string("cannot write file: ") + std::strerror(errno));
}

struct Written {
  std::uintmax_t bytes = 0;
  std::string checksum;
};

Written write_file(const ComputeContext& ctx, const fs::path& target, Format format, const Value& value) {
  AtomicOutput output(target);
  Written written;
  if (format == Format::H5) {
    h5::File file = h5::File::create(output.temporary());
    value.save(file);
    // Set after save: a value type from a plugin may not record its own name,
    // and load_value needs it to find the loader.
    file.set_attr("type", value.type_name());
    file.close();
    written.bytes = fs::file_size(output.temporary());
    written.checksum = file_checksum64(output.temporary());
  } else if (format == Format::Png) {
    write_png(dynamic_cast<const preview::Image&>(value), output.temporary());
    written.bytes = fs::file_size(output.temporary());
    written.checksum = file_checksum64(output.temporary());
  } else if (format == Format::Ply || format == Format::Obj || format == Format::Vdb) {
    if (const auto* mesh = dynamic_cast<const surface::Mesh*>(&value); mesh && format == Format::Obj) {
      surface::write_mesh_obj(*mesh, output.temporary());
    } else if (mesh) {
      surface::write_mesh_ply(*mesh, output.temporary());
    } else if (format == Format::Vdb) {
      surface::write_volume_vdb(dynamic_cast<const surface::Volume&>(value), output.temporary());
    } else {
      write_particles_ply(dynamic_cast<const Particles&>(value), output.temporary());
    }
    written.bytes = fs::file_size(output.temporary());
    written.checksum = file_checksum64(output.temporary());
  } else {
    const auto& table = dynamic_cast<const Table&>(value);
    const std::string content = format == Format::Csv ? table_to_csv(table) : table_to_json(table);
    write_bytes(output.temporary(), content);
    written.bytes = content.size();
    written.checksum = checksum64(std::as_bytes(std::span(content.data(), content.size())));
  }
  output.commit(ctx);
  return written;
}

}  // namespace

/// Writes its input to a file (CSV or JSON for tables, PLY for particles and meshes, OBJ for
/// meshes, VDB for volumes, PNG for images, HDF5 for any value),
/// atomically, with frame-numbered paths for per-frame inputs.
class Writer final : public Node {
 public:
  explicit Writer(const Params& params)
      : path_(params.get_string("path")), format_(params.has("format") ? params.get_string("format") : "auto") {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Writer";
    s.version = "1";
    s.category = "io";
    s.doc =
        "Writes its input to a file outside the cache: tables as CSV or JSON, particles as binary PLY, "
        "meshes as binary PLY or Wavefront OBJ, volumes (a MarchingCubes density) as OpenVDB .vdb, "
        "images (a Preview) as 8-bit RGB PNG, any value as HDF5. "
        "For a per-frame input the path must hold a frame pattern ({frame}, {frame:04d} or ####); a sequence of "
        "particle frames (an SPHSolver's output) goes to one file per frame with a pattern, or to one .h5 without. "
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
    format.choices = {"auto", "csv", "json", "h5", "ply", "obj", "vdb", "png"};
    format.doc = "file format; auto picks it from the extension (.csv, .json, .h5, .hdf5, .ply, .obj, .vdb, .png)";
    s.params = {path, format};

    s.frames = FrameMode::Inherit;
    s.disk_cache = true;
    s.writes_files = true;
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const std::string pattern = c.params.get_string("path");
      if (c.per_frame && !has_frame_pattern(pattern)) {
        fs::path suggestion(pattern);
        suggestion.replace_filename(suggestion.stem().string() + ".{frame:04d}" + suggestion.extension().string());
        problems.push_back({"path", "the input is per-frame but the path has no frame pattern",
                            "add {frame:04d} so that each frame gets its own file, e.g. \"" +
                                suggestion.filename().string() + "\" (quote it in YAML)"});
        return problems;
      }
      const auto input = c.input_types.find("value");
      const bool sequence = input != c.input_types.end() && input->second == ParticleFrames::type();
      if (!c.per_frame && !sequence && has_frame_pattern(pattern)) {
        problems.push_back({"path", "the path has a frame pattern but the input is not per-frame",
                            "remove the pattern, or connect a per-frame input"});
        return problems;
      }
      if (sequence && !has_frame_pattern(pattern) && lower(fs::path(pattern).extension().string()) == ".ply") {
        problems.push_back({"path", "the input is a sequence of particle frames but the path has no frame pattern",
                            "add {frame:04d} so that each frame gets its own PLY file, or write one .h5 file"});
        return problems;
      }
      try {
        expand_frame_pattern(pattern, c.per_frame || sequence ? std::optional<std::int64_t>(0) : std::nullopt);
      } catch (const std::invalid_argument& e) {
        problems.push_back({"path", e.what(), "use {frame}, {frame:04d} or #### in the path"});
        return problems;
      }
      try {
        const Format chosen = resolve_format(c.params.get_string("format"), fs::path(pattern));
        auto it = c.input_types.find("value");
        if (chosen != Format::H5 && it != c.input_types.end() && it->second != kAnyType &&
            !holds_type(chosen, it->second) && !(chosen == Format::Ply && sequence))
          // Blame what chose the format: the extension of `path`, unless `format` was set.
          problems.push_back({c.params.get_string("format") == "auto" ? "path" : "format",
                              std::string(format_name(chosen)) + " holds only " + holds_what(chosen) +
                                  ", and the input is a " + it->second,
                              alternative_for(it->second)});
      } catch (const NodeError& e) {
        problems.push_back({"path", e.what(), e.hint});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const ValuePtr value = ctx.input("value");
    if (!value) throw NodeError("input 'value' is not connected", "connect the value to write to 'value'");

    if (const auto* sequence = dynamic_cast<const ParticleFrames*>(value.get());
        sequence != nullptr && has_frame_pattern(path_)) {
      write_sequence(ctx, *sequence);
      return;
    }
    const std::optional<std::int64_t> frame = ctx.frame();
    if (frame && !has_frame_pattern(path_)) {
      fs::path suggestion(path_);
      suggestion.replace_filename(suggestion.stem().string() + ".{frame:04d}" + suggestion.extension().string());
      throw NodeError(
          "the input is per-frame but path '" + path_ + "' has no frame pattern",
          "add {frame:04d} to the path so that each frame gets its own file, e.g. '" + suggestion.string() + "'");
    }
    if (!frame && has_frame_pattern(path_)) {
      throw NodeError("path '" + path_ + "' has a frame pattern but the input is not per-frame",
                      "remove the frame pattern from the path, or connect a per-frame input");
    }
    fs::path target;
    try {
      target = expand_frame_pattern(path_, frame);
    } catch (const std::invalid_argument& e) {
      throw NodeError(e.what(), "use {frame}, {frame:04d} or #### in the path");
    }

    const Format format = resolve_format(format_, target);
    if (!format_holds(format, *value)) {
      throw NodeError(std::string("format ") + format_name(format) + " can only hold " + holds_what(format) +
                          ", and the input is a " + value->type_name(),
                      alternative_for(value->type_name()));
    }
    if (const auto bad = value->find_non_finite()) {
      throw NodeError("refusing to write '" + target.string() + "': " + *bad,
                      "find the node upstream that produced the non-finite value");
    }
    if (const auto* volume = dynamic_cast<const surface::Volume*>(value.get());
        volume != nullptr && format == Format::Vdb && volume->empty()) {
      throw NodeError("the volume to write to '" + target.string() + "' holds no grid",
                      "set keep_density: true (keep_level_set: true for its level_set) on the MarchingCubes node "
                      "that made it");
    }
    if (const auto* image = dynamic_cast<const preview::Image*>(value.get());
        image != nullptr && format == Format::Png && image->empty()) {
      throw NodeError("the image to write to '" + target.string() + "' is empty (0 x 0): a PNG needs a pixel",
                      "give the node that made it a width and height of at least 1, or write it to .h5");
    }

    Written written;
    try {
      written = write_file(ctx, target, format, *value);
    } catch (const Cancelled&) {
      throw;
    } catch (const NodeError&) {
      throw;
    } catch (const std::exception& e) {
      throw NodeError("cannot write '" + target.string() + "': " + e.what(),
                      "check that the folder is writable and the disk is not full");
    }

    auto files = std::make_shared<Table>();
    files->add("path", std::vector<std::string>{target.string()});
    files->add("bytes", std::vector<double>{static_cast<double>(written.bytes)});
    files->add("checksum", std::vector<std::string>{written.checksum});
    ctx.metric("bytes_written", static_cast<double>(written.bytes));
    ctx.set_output("files", std::move(files));
  }

  /// A sequence of particle frames to one file per frame (PLY or HDF5), frame k to the pattern at k.
  void write_sequence(ComputeContext& ctx, const ParticleFrames& sequence) {
    std::vector<std::string> paths, checksums;
    std::vector<double> bytes;
    double total = 0.0;
    for (std::size_t k = 0; k < sequence.size(); ++k) {
      fs::path target;
      try {
        target = expand_frame_pattern(path_, static_cast<std::int64_t>(k));
      } catch (const std::invalid_argument& e) {
        throw NodeError(e.what(), "use {frame}, {frame:04d} or #### in the path");
      }
      const Format format = resolve_format(format_, target);
      if (format != Format::Ply && format != Format::H5) {
        throw NodeError(std::string("format ") + format_name(format) + " cannot hold particle frames",
                        "write them to .ply files (one per frame) or .h5");
      }
      const Particles& frame = sequence.frame(k);
      if (const auto bad = frame.find_non_finite()) {
        throw NodeError("refusing to write '" + target.string() + "': " + *bad,
                        "find the node upstream that produced the non-finite value");
      }
      Written written;
      try {
        written = write_file(ctx, target, format, frame);
      } catch (const Cancelled&) {
        throw;
      } catch (const std::exception& e) {
        throw NodeError("cannot write '" + target.string() + "': " + e.what(),
                        "check that the folder is writable and the disk is not full");
      }
      paths.push_back(target.string());
      bytes.push_back(static_cast<double>(written.bytes));
      checksums.push_back(written.checksum);
      total += static_cast<double>(written.bytes);
      ctx.progress(static_cast<double>(k + 1) / static_cast<double>(sequence.size()));
    }
    auto files = std::make_shared<Table>();
    files->add("path", std::move(paths));
    files->add("bytes", std::move(bytes));
    files->add("checksum", std::move(checksums));
    ctx.metric("bytes_written", total);
    ctx.metric("files_written", static_cast<double>(sequence.size()));
    ctx.set_output("files", std::move(files));
  }

  bool cached_outputs_valid(const std::map<std::string, ValuePtr>& outputs) const override {
    const auto it = outputs.find("files");
    if (it == outputs.end()) return false;
    const auto* files = dynamic_cast<const Table*>(it->second.get());
    if (files == nullptr) return false;
    try {
      const auto& paths = std::get<std::vector<std::string>>(files->column("path"));
      const auto& sizes = std::get<std::vector<double>>(files->column("bytes"));
      const auto& checksums = std::get<std::vector<std::string>>(files->column("checksum"));
      for (std::size_t i = 0; i < paths.size(); ++i) {
        std::error_code ec;
        const fs::path file(paths[i]);
        if (!fs::is_regular_file(file, ec)) return false;
        const std::uintmax_t size = fs::file_size(file, ec);
        if (ec || static_cast<double>(size) != sizes[i]) return false;
        // The size check is cheap and catches most edits; the checksum catches the rest.
        if (file_checksum64(file) != checksums[i]) return false;
      }
      return true;
    } catch (const std::exception&) {
      // A malformed record or an unreadable file: rewrite rather than trust it.
      return false;
    }
  }

 private:
  std::string path_;
  std::string format_;
};

SPILLWAY_REGISTER_NODE(Writer);

}  // namespace spillway::io
