// ASTM E1392-style goniometric text files: the KEY value header up to VARS, then comma-separated
// rows (angles in radians, then one value column per channel). Every row is checked; the first
// bad one is named by file and line.
#include "gonio/store/astm.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <optional>
#include <string_view>
#include <vector>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio::store {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_commas(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = s.find(',', start);
    out.push_back(trim(s.substr(start, comma == std::string_view::npos ? s.npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

std::optional<double> parse_number(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// "550nm" -> 550.
std::optional<double> wavelength_of(std::string_view name) {
  const std::string l = lower(name);
  if (l.size() < 3 || l.substr(l.size() - 2) != "nm") return std::nullopt;
  const auto v = parse_number(std::string_view(l).substr(0, l.size() - 2));
  if (!v || !(*v > 0) || !(*v < 1e6)) return std::nullopt;
  return v;
}

// The key of a header line: upper case letters, digits and '_', starting with a letter.
bool is_key(std::string_view key) {
  if (key.empty() || !std::isupper(static_cast<unsigned char>(key.front()))) return false;
  return std::all_of(key.begin(), key.end(), [](char c) {
    return std::isupper(static_cast<unsigned char>(c)) ||
           std::isdigit(static_cast<unsigned char>(c)) || c == '_';
  });
}

std::pair<std::string_view, std::string_view> key_value(std::string_view line) {
  const std::size_t gap = line.find_first_of(" \t");
  if (gap == std::string_view::npos) return {line, {}};
  std::string_view value = trim(line.substr(gap));
  if (value.size() >= 2 && value.front() == '"' && value.back() == '"')
    value = value.substr(1, value.size() - 2);
  return {line.substr(0, gap), value};
}

// Where each angle sits among the columns.
struct AngleColumns {
  int theta_i = -1, phi_i = -1, theta_s = -1, phi_s = -1;
  int count = 0;
};

AngleColumns angle_columns(const std::vector<std::string_view>& vars, const std::string& where) {
  const auto is = [&](std::size_t k, std::string_view name) { return lower(vars[k]) == name; };
  if (vars.size() >= 4 && is(0, "theta_i") && is(1, "phi_i") && is(2, "theta_s") && is(3, "phi_s"))
    return {0, 1, 2, 3, 4};
  if (vars.size() >= 3 && is(0, "theta_i") && is(1, "theta_s") && is(2, "phi_s"))
    return {0, -1, 1, 2, 3};
  throw Error(where +
              ": VARS must start with theta_i,phi_i,theta_s,phi_s (or theta_i,theta_s,phi_s)");
}

}  // namespace

bool looks_like_astm(std::span<const uint8_t> head) {
  const std::string_view text(reinterpret_cast<const char*>(head.data()), head.size());
  if (text.find('\0') != std::string_view::npos) return false;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = trim(text.substr(pos, end - pos));
    pos = end + 1;
    if (line.empty()) continue;
    const std::string_view key = key_value(line).first;
    if (!is_key(key)) return false;
    if (key == "VARS") return true;
  }
  return false;
}

AstmContents parse_astm(std::span<const uint8_t> bytes, const std::string& source) {
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  if (text.find('\0') != std::string_view::npos)
    throw Error(source + ": not an ASTM text file (it holds NUL bytes)");
  AstmContents out;
  std::optional<long long> declared_points;
  std::vector<std::string_view> vars;
  AngleColumns angles;
  std::vector<double> values;
  std::size_t pos = 0, line_no = 0, rows = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = trim(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty()) continue;
    const std::string where = source + ":" + std::to_string(line_no);
    if (vars.empty()) {
      const auto [key, value] = key_value(line);
      if (!is_key(key))
        throw Error(where + ": expected a KEY value header line or VARS before the data");
      if (key == "VARS") {
        vars = split_commas(value);
        angles = angle_columns(vars, where);
        if (vars.size() <= static_cast<std::size_t>(angles.count))
          throw Error(where + ": VARS names no value column after the angles");
        if (vars.size() > 4096) throw Error(where + ": VARS names more than 4096 columns");
        std::vector<Channel> channels;
        bool rgb = vars.size() == static_cast<std::size_t>(angles.count) + 3;
        for (std::size_t k = angles.count; k < vars.size(); ++k) {
          if (vars[k].empty()) throw Error(where + ": VARS has an empty column name");
          channels.push_back({std::string(vars[k]), wavelength_of(vars[k])});
          for (std::size_t j = angles.count; j < k; ++j)
            if (vars[j] == vars[k])
              throw Error(where + ": VARS names column '" + std::string(vars[k]) + "' twice");
        }
        if (rgb) {
          const auto defaults = rgb_channels();
          rgb = channels[0].name == "R" && channels[1].name == "G" && channels[2].name == "B";
          if (rgb) channels = defaults;
        }
        out.samples = SampleSet(std::move(channels), false);
        out.samples.set_allow_negative(true);
        values.resize(vars.size() - angles.count);
      } else if (key == "NUM_POINTS") {
        const auto n = parse_number(value);
        if (!n || *n < 0 || *n != std::floor(*n) || *n > 1e15)
          throw Error(where + ": NUM_POINTS must be a whole number, got '" + std::string(value) +
                      "'");
        declared_points = static_cast<long long>(*n);
      } else {
        out.header[std::string(key)] = std::string(value);
      }
      continue;
    }
    const auto fields = split_commas(line);
    if (fields.size() != vars.size())
      throw Error(where + ": " + std::to_string(fields.size()) + " columns, VARS names " +
                  std::to_string(vars.size()));
    double angle[4] = {0, 0, 0, 0};
    for (std::size_t k = 0; k < fields.size(); ++k) {
      const auto v = parse_number(fields[k]);
      if (!v)
        throw Error(where + ": column " + std::string(vars[k]) + " is not a number ('" +
                    std::string(fields[k].substr(0, 40)) + "')");
      if (!std::isfinite(*v))
        throw Error(where + ": column " + std::string(vars[k]) + " is not a finite number");
      if (k < static_cast<std::size_t>(angles.count))
        angle[k] = *v;
      else
        values[k - angles.count] = *v;
    }
    const double theta_i = angle[angles.theta_i];
    const double phi_i = angles.phi_i >= 0 ? angle[angles.phi_i] : 0.0;
    const double theta_s = angle[angles.theta_s];
    const double phi_s = angle[angles.phi_s];
    for (const auto& [value, name] : {std::pair{theta_i, "theta_i"}, std::pair{theta_s, "theta_s"}})
      if (!(value >= 0 && value <= kPi / 2))
        throw Error(where + ": " + name + " = " + std::to_string(value) +
                    " rad is outside [0, pi/2] (angles are in radians)");
    for (const auto& [value, name] : {std::pair{phi_i, "phi_i"}, std::pair{phi_s, "phi_s"}})
      if (!(std::abs(value) <= 4 * kPi))
        throw Error(where + ": " + name + " = " + std::to_string(value) +
                    " rad is outside [-4 pi, 4 pi] (angles are in radians)");
    const auto wrap = [](double phi) { return phi < 0 ? phi + 2 * kPi : phi; };
    if (declared_points && static_cast<long long>(rows) >= *declared_points)
      throw Error(where + ": more rows than NUM_POINTS " + std::to_string(*declared_points));
    out.samples.push_back({theta_i, wrap(phi_i), theta_s, wrap(phi_s)}, values);
    ++rows;
  }
  if (vars.empty()) throw Error(source + ": ASTM header has no VARS line");
  if (declared_points && static_cast<long long>(rows) != *declared_points)
    throw Error(source + ": NUM_POINTS says " + std::to_string(*declared_points) +
                " rows, the file has " + std::to_string(rows) + " (truncated?)");
  return out;
}

AstmContents read_astm(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  const std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in), {}};
  return parse_astm(bytes, path.string());
}

namespace {
std::string column_name(const std::string& name) {
  std::string out = name.empty() ? std::string("value") : name;
  for (char& c : out)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.') c = '_';
  return out;
}

std::string number(double v) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : std::string("nan");
}
}  // namespace

std::string format_astm(const SampleSet& samples, const nlohmann::json& header) {
  if (samples.channel_count() == 0) throw Error("ASTM files need at least one value column");
  std::string out = "SOURCE gonio\n";
  if (header.is_object())
    for (const auto& [key, value] : header.items()) {
      if (!is_key(key) || key == "SOURCE" || key == "NUM_POINTS" || key == "VARS" ||
          !value.is_string())
        continue;
      std::string text = value.get<std::string>();
      std::replace(text.begin(), text.end(), '\n', ' ');
      std::replace(text.begin(), text.end(), '\r', ' ');
      out += key + " " + text + "\n";
    }
  out += "NUM_POINTS " + std::to_string(samples.size()) + "\n";
  out += "VARS theta_i,phi_i,theta_s,phi_s";
  for (const Channel& c : samples.channels()) {
    out += ',';
    out += column_name(c.name);
  }
  out += "\n";
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const DirectionPair d = samples.direction(i);
    for (const double angle : {d.theta_i, d.phi_i, d.theta_o, d.phi_o}) {
      out += number(angle);
      out += ',';
    }
    for (std::size_t c = 0; c < samples.channel_count(); ++c) {
      out += number(samples.value(c)[i]);
      out += c + 1 < samples.channel_count() ? ',' : '\n';
    }
  }
  return out;
}

void write_astm(const std::filesystem::path& path, const SampleSet& samples,
                const nlohmann::json& header) {
  write_output_file(path, format_astm(samples, header));
}

}  // namespace gonio::store
