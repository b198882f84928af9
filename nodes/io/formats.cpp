// The io family's file formats, one registration each: tables as CSV and JSON, any value as HDF5,
// particle frames and meshes as PLY, meshes as OBJ, particle frames as VTK XML PolyData (.vtp, for
// ParaView). Other families register the formats of their own types beside them (surface: .vdb,
// preview: .png).
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "h5_stamp.hpp"
#include "obj.hpp"
#include "ply.hpp"
#include "spillway/format.hpp"
#include "spillway/h5.hpp"
#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"
#include "spillway/version.hpp"
#include "table_text.hpp"
#include "vtp.hpp"

namespace spillway::io {

namespace {

void write_bytes(const std::filesystem::path& file, const std::string& content) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(std::string("cannot create file: ") + std::strerror(errno));
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  out.close();
  if (!out) throw std::runtime_error(std::string("cannot write file: ") + std::strerror(errno));
}

thread_local FrameStamp t_stamp;

/// The file's own description, for a reader that knows nothing of Spillway (docs/formats.md):
/// what it holds and in which layout, who wrote it, and which frame it is.
void describe_h5_file(h5::File& out, const Value& value, const FrameStamp& stamp) {
  out.set_attr("format", "spillway-" + value.type_name());
  // 2: the self-describing attributes (format, producer, frame, units); 1 had none of them.
  out.set_attr("format_version", std::int64_t{2});
  out.set_attr("producer", std::string("spillway ") + spillway::version());
  if (stamp.frame) out.set_attr("frame", *stamp.frame);
  if (stamp.fps) out.set_attr("fps", *stamp.fps);
  out.set_attr("up_axis", std::string(1, stamp.up_axis));  // gravity along minus this axis
  // A particle frame's own "time" attribute is the file's (Particles::save writes it on the root).
  if (out.has_attr("time")) out.set_attr("timeUnitSI", 1.0);
}

void write_h5(const Value& value, const std::filesystem::path& file) {
  h5::File out = h5::File::create(file);
  value.save(out);
  // Set after save: a value type from a plugin may not record its own name (one not built on
  // TypedValue), and load_value needs it to find the loader.
  out.set_attr("type", value.type_name());
  describe_h5_file(out, value, t_stamp);
  out.close();
}

void write_ply(const Value& value, const std::filesystem::path& file) {
  if (const auto* mesh = dynamic_cast<const Mesh*>(&value)) {
    write_mesh_ply(*mesh, file);
  } else {
    write_particles_ply(dynamic_cast<const Particles&>(value), file);
  }
}

}  // namespace

StampScope::StampScope(FrameStamp stamp) : previous_(std::exchange(t_stamp, stamp)) {}
StampScope::~StampScope() { t_stamp = previous_; }
const FrameStamp& current_frame_stamp() { return t_stamp; }

SPILLWAY_REGISTER_FORMAT(FileFormat{
    .name = "csv", .extensions = {".csv"}, .types = {Table::type()}, .holds = "tables",
    .doc = "comma-separated text: a header row of column names, one row per table row",
    .write = [](const Value& v, const std::filesystem::path& f) {
      write_bytes(f, table_to_csv(dynamic_cast<const Table&>(v)));
    }});
SPILLWAY_REGISTER_FORMAT(FileFormat{
    .name = "json", .extensions = {".json"}, .types = {Table::type()}, .holds = "tables",
    .doc = "one JSON object: column name -> array of the column's values",
    .write = [](const Value& v, const std::filesystem::path& f) {
      write_bytes(f, table_to_json(dynamic_cast<const Table&>(v)));
    }});
SPILLWAY_REGISTER_FORMAT(FileFormat{.name = "h5", .extensions = {".h5", ".hdf5"}, .types = {}, .holds = "any value",
                                    .doc = "HDF5, the value as the cache stores it (docs/formats.md)",
                                    .write = write_h5});
// "particles" in messages, though PLY holds meshes too: the message names what most people write to it.
SPILLWAY_REGISTER_FORMAT(FileFormat{.name = "ply", .extensions = {".ply"},
                                    .types = {Particles::type(), Mesh::type()}, .holds = "particles",
                                    .doc = "binary little-endian PLY: particle frames (one file per frame) and meshes",
                                    .write = write_ply});
SPILLWAY_REGISTER_FORMAT(FileFormat{
    .name = "obj", .extensions = {".obj"}, .types = {Mesh::type()}, .holds = "meshes",
    .doc = "Wavefront OBJ text: vertices (shortest exact digits), normals, triangles",
    .write = [](const Value& v, const std::filesystem::path& f) { write_mesh_obj(dynamic_cast<const Mesh&>(v), f); }});
SPILLWAY_REGISTER_FORMAT(FileFormat{
    .name = "vtp", .extensions = {".vtp"}, .types = {Particles::type()}, .holds = "particles",
    .doc = "VTK XML PolyData for ParaView: particle frames with velocity, id, density, weight and the frame time",
    .write = [](const Value& v, const std::filesystem::path& f) {
      write_particles_vtp(dynamic_cast<const Particles&>(v), f);
    }});

}  // namespace spillway::io
