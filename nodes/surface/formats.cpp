// The surface family's file format: volumes (a MarchingCubes density or level set) as OpenVDB .vdb.
#include "density_grid.hpp"
#include "spillway/format.hpp"

namespace spillway::surface {

SPILLWAY_REGISTER_FORMAT(FileFormat{
    .name = "vdb", .extensions = {".vdb"}, .types = {Volume::type()}, .holds = "volumes",
    .doc = "OpenVDB: one float grid at the volume's origin, read by Blender and Houdini (Debian's ParaView 5.11 has no VDB reader)",
    .write = [](const Value& v, const std::filesystem::path& f) { write_volume_vdb(dynamic_cast<const Volume&>(v), f); },
    .refuse = [](const Value& v, const std::filesystem::path& target) -> std::optional<FormatRefusal> {
      if (!dynamic_cast<const Volume&>(v).empty()) return std::nullopt;
      return FormatRefusal{"the volume to write to '" + target.string() + "' holds no grid",
                           "set keep_density: true (keep_level_set: true for its level_set) on the MarchingCubes "
                           "node that made it"};
    }});

}  // namespace spillway::surface
