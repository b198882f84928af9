// The FileSeries node: the index ParaView opens a frame sequence by, with each frame's real time, made
// once per run from the files a per-frame Writer wrote (FrameMode::Gather): a `.series` JSON file
// (ParaView's file-series format, for any reader that takes a series) or a `.pvd` collection (VTK XML
// files). Without it ParaView numbers a sequence 0, 1, 2 ... instead of giving it seconds.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "spillway/common/files_table.hpp"
#include "spillway/common/param_builders.hpp"
#include "spillway/common/temporary_file.hpp"
#include "spillway/json_text.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace fs = std::filesystem;

namespace spillway::io {

namespace {

using nodes::float_param;

struct Entry {
  std::string name;  ///< relative to the index's folder
  double time;
};

std::vector<ParamProblem> check_series(const NodeCheckContext& c) {
  const fs::path path = c.params.get_string("path");
  if (path.extension() == ".series" || path.extension() == ".pvd") return {};
  return {{"path", "must end in .series or .pvd, got '" + path.filename().string() + "'",
           "name the index after the files it lists, e.g. out/river/endless.vtp.series (ParaView picks the "
           "reader by the extension before .series), or out/river/endless.pvd for .vtp files"}};
}

std::string xml_escaped(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string index_text(const std::vector<Entry>& entries, bool pvd) {
  std::ostringstream os;
  os.precision(17);
  if (pvd) {
    os << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
    for (const auto& e : entries)
      os << "    <DataSet timestep=\"" << e.time << "\" part=\"0\" file=\"" << xml_escaped(e.name) << "\"/>\n";
    os << "  </Collection>\n</VTKFile>\n";
    return os.str();
  }
  nlohmann::json j;
  j["file-series-version"] = "1.0";
  j["files"] = nlohmann::json::array();
  for (const auto& e : entries) j["files"].push_back({{"name", e.name}, {"time", e.time}});
  return j.dump(2) + "\n";
}

/// Writes `text` to a temporary beside `target` and renames it over `target`.
void write_atomically(const fs::path& target, const std::string& text, const ComputeContext& ctx) {
  nodes::AtomicOutput output(target);
  std::ofstream out(output.temporary(), std::ios::binary);
  out << text;
  out.close();
  if (!out) throw std::runtime_error("write failed");
  output.commit(ctx);
}

}  // namespace

class FileSeries final : public Node {
 public:
  explicit FileSeries(const Params& p) : path_(p.get_string("path")), fps_(p.get_float("fps")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "FileSeries";
    s.version = "1";
    s.category = "io";
    s.frames = FrameMode::Gather;
    s.writes_files = true;
    s.check = check_series;
    s.doc =
        "The index of a frame sequence that a per-frame Writer wrote, with each frame's time in seconds, so that "
        "ParaView plays it in real time: `.series` (ParaView's JSON file series, for any reader that reads a "
        "series; name it after the files, e.g. endless.vtp.series) or `.pvd` (a VTK collection, for .vtp). "
        "Made once per run over the frame range from the Writer's `files` output of every frame, in frame "
        "order: frame f is at time f / fps; the names are relative to the index's folder. Cached like any "
        "result (one changed frame makes it again); written to a temporary and renamed. Refused under mpirun "
        "with several ranks (run it in one process).";
    s.inputs = {PortSpec{"files", Table::type(), "the files of each frame (a per-frame Writer's files), gathered",
                         false}};
    s.outputs = {PortSpec{"files", Table::type(), "the index written: path, bytes, checksum (XXH3-64)", false}};
    ParamSpec path;
    path.name = "path";
    path.type = ParamType::OutputPath;
    path.doc = "the index, a .series or .pvd file, relative to the graph file";
    s.params = {path, float_param("fps", 30.0, "1/s", "frames per second: frame f is at time f / fps", 1e-6)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const fs::path target(path_);
    std::vector<Entry> entries;
    ctx.for_each_frame([&](std::int64_t frame, const std::map<std::string, ValuePtr>& inputs) {
      const auto files = std::dynamic_pointer_cast<const Table>(inputs.at("files"));
      const auto* paths = files && files->rows() == 1 && files->column("path").index() == 1
                              ? &std::get<std::vector<std::string>>(files->column("path"))
                              : nullptr;
      if (!paths)
        throw NodeError("frame " + std::to_string(frame) + " of 'files' is not one file (a table with one path)",
                        "connect the 'files' output of a per-frame Writer, which writes one file a frame");
      entries.push_back({fs::path(paths->front()).lexically_relative(target.parent_path()).generic_string(),
                         static_cast<double>(frame) / fps_});
    });
    if (entries.empty()) throw NodeError("no frames to index", "give a frame range that the Writer writes");
    // JSON and XML hold UTF-8 text only: a name with other bytes made nlohmann throw type_error 316,
    // reported as a write failure with a hint about the disk.
    for (const auto& e : entries) {
      if (const std::string shown = detail::escape_non_utf8(e.name); shown != e.name)
        throw NodeError("the file name '" + shown + "' is not UTF-8 text, which the index (.series is JSON, .pvd "
                            "XML) cannot hold",
                        "give the Writer a path of UTF-8 text (a Latin-1 folder or a --set value with such bytes "
                        "gives names like this)");
    }
    try {
      write_atomically(target, index_text(entries, target.extension() == ".pvd"), ctx);
    } catch (const Cancelled&) {
      throw;
    } catch (const std::exception& e) {
      throw NodeError("cannot write '" + target.string() + "': " + e.what(),
                      "check that the folder is writable and the disk is not full");
    }
    ctx.metric("frames", static_cast<double>(entries.size()));
    ctx.set_output("files", nodes::file_table(target));
  }

  bool cached_outputs_valid(const std::map<std::string, ValuePtr>& outputs) const override {
    return nodes::recorded_file_intact(outputs);  // rewritten if it was deleted or changed
  }

 private:
  std::string path_;
  double fps_;
};

SPILLWAY_REGISTER_NODE(FileSeries);

}  // namespace spillway::io
