// `spillway formats`: the file formats the Writer can write, as the families (and plugins) registered them.
#include <cstdio>
#include <sstream>
#include <string>

#include "cli.hpp"
#include "spillway/format.hpp"
#include "spillway/value.hpp"

namespace spillway::cli {

namespace {

std::string joined(const std::vector<std::string>& items, const char* separator) {
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

std::string what_it_holds(const FileFormat& f) { return f.holds_any() ? "any value" : joined(f.types, ", "); }

}  // namespace

int cmd_formats(Args& args) {
  bool markdown = false;
  while (!args.empty()) {
    const std::string a = args.next();
    if (a == "--help" || a == "-h") {
      std::fputs("usage: spillway [--plugin LIB.so] formats [--markdown]\n\n"
                 "Lists the file formats the Writer writes: name (its `format` choice), extensions,\n"
                 "the value types each holds. --markdown writes a table for the docs.\n",
                 stdout);
      return kExitOk;
    }
    if (a == "--markdown") {
      markdown = true;
    } else {
      throw UsageError("unknown option '" + a + "'");
    }
  }
  std::ostringstream os;
  if (markdown) os << "| format | extensions | holds | what it is |\n| --- | --- | --- | --- |\n";
  for (const FileFormat& f : FormatRegistry::instance().formats()) {
    if (markdown) {
      os << "| `" << f.name << "` | " << joined(f.extensions, ", ") << " | " << what_it_holds(f) << " | " << f.doc
         << " |\n";
    } else {
      os << f.name << "  (" << joined(f.extensions, ", ") << ")  holds " << what_it_holds(f) << "\n    " << f.doc
         << "\n";
    }
  }
  std::fputs(os.str().c_str(), stdout);
  return kExitOk;
}

}  // namespace spillway::cli
