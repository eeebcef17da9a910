// Reading a whole JSON document from a file.
#include "gonio/core/json_file.hpp"

#include <fstream>
#include <sstream>
#include <string>

#include "gonio/core/error.hpp"

namespace gonio {

nlohmann::json read_json_file(const std::filesystem::path& path, std::string_view kind) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open " + std::string(kind));
  std::ostringstream buf;
  buf << in.rdbuf();
  try {
    return nlohmann::json::parse(buf.str());
  } catch (const nlohmann::json::exception& e) {
    throw Error(path.string() + ": not valid JSON (" + e.what() + ")");
  }
}

nlohmann::json channels_json(std::span<const Channel> channels) {
  nlohmann::json a = nlohmann::json::array();
  for (const Channel& c : channels) {
    nlohmann::json j{{"name", c.name}};
    if (c.wavelength_nm) j["wavelength_nm"] = *c.wavelength_nm;
    a.push_back(std::move(j));
  }
  return a;
}

}  // namespace gonio
