#include "spillway/format.hpp"

#include <algorithm>
#include <cctype>
#include <stdexcept>

#include "library_index.hpp"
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

namespace {

/// A format known from its library's index (spillway/lazy_libraries.hpp), the library not opened: what
/// the Writer's checks ask (name, extensions, types), and functions that open the library and hand over
/// to its own format (a run opens what it needs first: open_libraries_for).
struct IndexedFormat {
  FileFormat format;
  std::filesystem::path library;
};

std::vector<IndexedFormat>& indexed_formats() {
  static std::vector<IndexedFormat> formats;  // filled at start, then never changed: stable addresses
  return formats;
}

const FileFormat& real_format(const std::string& name, const std::filesystem::path& library) {
  detail::open_library(library);
  const FileFormat* f = FormatRegistry::instance().find(name);
  if (f == nullptr || detail::indexed_format_library(name) != nullptr)
    throw std::runtime_error("the library " + library.string() + " does not register the format '" + name +
                             "' as its index says");
  return *f;
}

/// The indexed format of that name, or with that extension (`by_extension`), while its library is unopened.
const IndexedFormat* live_indexed(const std::string& word, bool by_extension) {
  const std::string wanted = lower(word);
  for (const IndexedFormat& f : indexed_formats()) {
    const auto& exts = f.format.extensions;
    const bool match = by_extension ? std::find(exts.begin(), exts.end(), wanted) != exts.end() : f.format.name == word;
    if (match && !detail::library_opened(f.library)) return &f;
  }
  return nullptr;
}

}  // namespace

void detail::add_indexed_format(const FileFormat& format, const std::filesystem::path& library) {
  IndexedFormat f{format, library};
  for (auto& extension : f.format.extensions) extension = lower(extension);
  const std::string name = format.name;
  f.format.write = [name, library](const Value& value, const std::filesystem::path& file) {
    real_format(name, library).write(value, file);
  };
  f.format.refuse = [name, library](const Value& value, const std::filesystem::path& target) {
    const FileFormat& real = real_format(name, library);
    return real.refuse ? real.refuse(value, target) : std::nullopt;
  };
  f.format.read = [name, library](const std::filesystem::path& file) {
    const FileFormat& real = real_format(name, library);
    if (!real.read) throw std::runtime_error("the format '" + name + "' cannot be read back");
    return real.read(file);
  };
  indexed_formats().push_back(std::move(f));
}

const std::filesystem::path* detail::indexed_format_library(const std::string& word) {
  const IndexedFormat* f = live_indexed(word, false);
  if (f == nullptr && !word.empty() && word[0] == '.') f = live_indexed(word, true);
  return f ? &f->library : nullptr;
}

bool FormatRegistry::add(FileFormat format) {
  if (format.name.empty() || !format.write || find_loaded(format.name) != nullptr) return true;
  for (auto& extension : format.extensions) extension = lower(extension);
  for (const auto& extension : format.extensions)
    if (for_extension_loaded(extension) != nullptr) return true;
  // A built-in family's index reserves its names and extensions until its library is opened, so that a
  // plugin's format does not take them (the first registration wins, as if the library were loaded).
  const auto reserved = [](const IndexedFormat* f) { return f && !detail::library_in_process(f->library); };
  if (reserved(live_indexed(format.name, false))) return true;
  for (const auto& extension : format.extensions)
    if (reserved(live_indexed(extension, true))) return true;
  detail::note_format(format);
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
// An indexed one answers while its library is unopened.
const FileFormat* FormatRegistry::find(const std::string& name) const {
  if (const FileFormat* f = find_loaded(name)) return f;
  if (const IndexedFormat* f = live_indexed(name, false)) return &f->format;
  return !load_lazy_libraries() ? nullptr : find_loaded(name);
}

const FileFormat* FormatRegistry::for_extension(const std::string& extension) const {
  if (const FileFormat* f = for_extension_loaded(extension)) return f;
  if (const IndexedFormat* f = live_indexed(extension, true)) return &f->format;
  return !load_lazy_libraries() ? nullptr : for_extension_loaded(extension);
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
