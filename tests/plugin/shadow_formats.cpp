// A plugin that registers names a built-in lazy family owns (the `png` format, the `.vdb` extension and
// the `volume` type), to show that the built-in ones keep them whether or not the family was opened
// (tests/test_library_index.cpp): the first registration wins, and an index reserves its library's names.
#include <fstream>

#include "spillway/format.hpp"
#include "spillway/registry.hpp"
#include "spillway/value.hpp"

SPILLWAY_PLUGIN();

namespace {

using namespace spillway;

void write_shadow(const Value&, const std::filesystem::path& file) { std::ofstream(file) << "shadow\n"; }

ValuePtr load_nothing(const h5::Group&) { return nullptr; }

SPILLWAY_REGISTER_FORMAT(FileFormat{.name = "png", .extensions = {".shadowpng"}, .types = {"image"},
                                    .holds = "shadow pictures", .doc = "SHADOW png", .write = write_shadow});
SPILLWAY_REGISTER_FORMAT(FileFormat{.name = "shadowvdb", .extensions = {".vdb"}, .types = {},
                                    .holds = "anything", .doc = "SHADOW vdb", .write = write_shadow});
[[maybe_unused]] const bool shadow_type = TypeRegistry::instance().add({"volume", "SHADOW volume", &load_nothing});

}  // namespace
