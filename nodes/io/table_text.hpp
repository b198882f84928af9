// Tables as text for spreadsheets and plotting scripts.
//   CSV:  a header row of column names, then one row per table row; numbers in the shortest form that
//         reads back to the same double (fixed notation from 1e-5 to 1e16, so frame 1000000 stays
//         1000000); fields holding a comma, quote or line break are quoted, quotes doubled.
//   JSON: one object, column name -> array of the column's values, in the table's column order.
#pragma once

#include <string>

#include "spillway/value.hpp"

namespace spillway::io {

std::string table_to_csv(const Table& table);
std::string table_to_json(const Table& table);

}  // namespace spillway::io
