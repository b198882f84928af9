#include "spillway/format.hpp"

#include <algorithm>
#include <cctype>

#include "spillway/lazy_libraries.hpp"

namespace spillway {

namespace {
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}
}  // namespace

bool FileFormat::holds_type(const std::string& type) const {
  return holds_any() || std::find(types.begin(), types.end(), type) != types.end();
}

FormatRegistry& FormatRegistry::instance() {
  // Built on first use (families register from static initialisers) and never destroyed: the writers of
  // a plugin's formats point into the plugin, which may be unloaded before exit.
  static FormatRegistry* const registry = new FormatRegistry();
  return *registry;
}

bool FormatRegistry::add(FileFormat format) {
  if (format.name.empty() || !format.write || find_loaded(format.name) != nullptr) return true;
  for (auto& extension : format.extensions) extension = lower(extension);
  for (const auto& extension : format.extensions)
    if (for_extension_loaded(extension) != nullptr) return true;
  formats_.push_back(std::move(format));
  return true;
}

const FileFormat* FormatRegistry::find_loaded(const std::string& name) const {
  for (const auto& f : formats_)
    if (f.name == name) return &f;
  return nullptr;
}

const FileFormat* FormatRegistry::for_extension_loaded(const std::string& extension) const {
  const std::string wanted = lower(extension);
  for (const auto& f : formats_)
    if (std::find(f.extensions.begin(), f.extensions.end(), wanted) != f.extensions.end()) return &f;
  return nullptr;
}

// A format not found may be one of a library not loaded yet (spillway/lazy_libraries.hpp).
const FileFormat* FormatRegistry::find(const std::string& name) const {
  const FileFormat* f = find_loaded(name);
  return f || !load_lazy_libraries() ? f : find_loaded(name);
}

const FileFormat* FormatRegistry::for_extension(const std::string& extension) const {
  const FileFormat* f = for_extension_loaded(extension);
  return f || !load_lazy_libraries() ? f : for_extension_loaded(extension);
}

const std::vector<FileFormat>& FormatRegistry::formats() const {
  load_lazy_libraries();
  return formats_;
}

std::vector<const FileFormat*> FormatRegistry::holding(const std::string& type) const {
  load_lazy_libraries();
  std::vector<const FileFormat*> out;
  for (const auto& f : formats_)
    if (!f.holds_any() && f.holds_type(type)) out.push_back(&f);
  for (const auto& f : formats_)
    if (f.holds_any()) out.push_back(&f);
  return out;
}

std::string spoken_list(const std::vector<std::string>& items) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i != 0) out += i + 1 == items.size() ? " or " : ", ";
    out += items[i];
  }
  return out;
}

std::string files_holding(const std::string& type) {
  std::vector<std::string> extensions;
  for (const FileFormat* f : FormatRegistry::instance().holding(type))
    if (!f->extensions.empty()) extensions.push_back(f->extensions.front());
  if (extensions.empty()) return "a file";
  const std::string list = spoken_list(extensions);
  // The article goes by how the first letter after the dot is spoken: "an .h5", "an .obj", "a .ply".
  const char first = extensions.front().size() > 1 ? extensions.front()[1] : 'x';
  const bool vowel_sound = std::string("aefhilmnorsx").find(first) != std::string::npos;
  return std::string(vowel_sound ? "an " : "a ") + list + " file";
}

}  // namespace spillway
