// Private to the output layer: text for the messages of option checks: the names of a closed
// set derived from its table ("flat, gouraud or phong", ".png or .exr"), and a number as the
// user wrote it.
#pragma once

#include <sstream>
#include <string>
#include <string_view>

namespace gonio::output {

// The names of `rows` (name(row) for each) joined by `separator`, the last two by `last`.
template <class Rows, class Name>
std::string join_names(const Rows& rows, Name name, std::string_view separator = ", ",
                       std::string_view last = " or ") {
  std::string text;
  std::size_t i = 0;
  const std::size_t n = std::size(rows);
  for (const auto& row : rows) {
    if (i > 0) text += i + 1 == n ? last : separator;
    text += name(row);
    ++i;
  }
  return text;
}

// `v` in the shortest usual form ("95", "0.5", "nan", "-inf").
inline std::string value_text(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

}  // namespace gonio::output
