// Tables as CSV and JSON text (layouts in table_text.hpp).
#include "table_text.hpp"

#include <charconv>
#include <cmath>

#include <nlohmann/json.hpp>

namespace spillway::io {

namespace {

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

}  // namespace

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

}  // namespace spillway::io
