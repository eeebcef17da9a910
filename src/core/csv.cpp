// CSV sample files: a single-pass reader (whole file in memory, std::from_chars, no per-line
// allocation) with the validation rules of docs/conventions.md, and a shortest-round-trip writer.
#include "gonio/core/csv.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <vector>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>

#include "gonio/core/error.hpp"
#include "gonio/core/output_file.hpp"

namespace gonio {

namespace {

constexpr const char* kAngleNames[4] = {"theta_i", "phi_i", "theta_o", "phi_o"};
constexpr std::string_view kSigmaPrefix = "sigma_";

bool is_space(char c) {
  return c == ' ' || c == '\t';
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (is_space(s.front()) || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (is_space(s.back()) || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

[[noreturn]] void fail_at(const std::string& source, std::size_t line, const std::string& why) {
  throw Error(source + ":" + std::to_string(line) + ": " + why);
}

enum class NumberStatus { Ok, NotNumber, NotFinite };

// Parses one field (surrounding blanks allowed, a leading '+' accepted).
NumberStatus parse_number(const char* b, const char* e, double& out) {
  while (b < e && is_space(*b)) ++b;
  while (e > b && is_space(e[-1])) --e;
  if (b < e && *b == '+') ++b;
  if (b == e) return NumberStatus::NotNumber;
  const auto r = std::from_chars(b, e, out, std::chars_format::general);
  if (r.ptr != e) return NumberStatus::NotNumber;
  if (r.ec == std::errc::result_out_of_range) {
    // Overflow is infinite; underflow (e.g. 1e-400) is a legitimate tiny value or zero.
    const std::string copy(b, e);
    out = std::strtod(copy.c_str(), nullptr);
    return std::isfinite(out) ? NumberStatus::Ok : NumberStatus::NotFinite;
  }
  if (r.ec != std::errc()) return NumberStatus::NotNumber;
  if (!std::isfinite(out)) return NumberStatus::NotFinite;
  return NumberStatus::Ok;
}

// An azimuth in degrees as radians in [0, 2 pi); the common in-range case skips fmod.
double azimuth(double deg) {
  const double r = deg_to_rad(deg);
  return (deg >= 0.0 && deg < 360.0 && r < 2.0 * kPi) ? r : wrap_phi(r);
}

std::string show_field(const char* b, const char* e) {
  std::string s(trim(std::string_view(b, static_cast<std::size_t>(e - b))));
  if (s.size() > 40) s = s.substr(0, 40) + "...";
  return "'" + s + "'";
}

// Comment directives: "# allow_negative: true", "# wavelengths_nm: R=630, G=532".
struct Directives {
  std::optional<bool> allow_negative;
  std::vector<std::pair<std::string, double>> wavelengths;
};

void parse_directive(std::string_view body, const std::string& source, std::size_t line,
                     Directives& d) {
  body = trim(body);
  const auto colon = body.find(':');
  if (colon == std::string_view::npos) return;  // a plain comment
  const std::string_view key = trim(body.substr(0, colon));
  const std::string_view value = trim(body.substr(colon + 1));
  if (key == "allow_negative") {
    if (value == "true")
      d.allow_negative = true;
    else if (value == "false")
      d.allow_negative = false;
    else
      fail_at(source, line, "allow_negative must be true or false");
  } else if (key == "wavelengths_nm") {
    std::string_view rest = value;
    while (!rest.empty()) {
      const auto comma = rest.find(',');
      const std::string_view item = trim(rest.substr(0, comma));
      rest = comma == std::string_view::npos ? std::string_view{} : rest.substr(comma + 1);
      if (item.empty()) continue;
      const auto eq = item.find('=');
      double nm = 0;
      if (eq == std::string_view::npos ||
          parse_number(item.data() + eq + 1, item.data() + item.size(), nm) != NumberStatus::Ok ||
          !(nm > 0))
        fail_at(source, line, "wavelengths_nm entries must look like NAME=NM with NM > 0");
      d.wavelengths.emplace_back(std::string(trim(item.substr(0, eq))), nm);
    }
  }
}

// Where a column's value goes in a parsed row: 0..3 angles, 4.. values, 4 + n.. sigmas.
struct Layout {
  std::vector<int> slot_of_column;
  std::vector<Channel> channels;
  bool has_sigma = false;
};

Layout parse_header(std::string_view header, const std::string& source, std::size_t line) {
  std::vector<std::string> names;
  std::size_t start = 0;
  while (true) {
    const auto comma = header.find(',', start);
    std::string_view name = trim(header.substr(start, comma - start));
    if (name.size() >= 2 && name.front() == '"' && name.back() == '"')
      name = name.substr(1, name.size() - 2);
    names.emplace_back(name);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  std::map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (names[k].empty()) fail_at(source, line, "column " + std::to_string(k + 1) + " has no name");
    if (!index.emplace(names[k], k).second)
      fail_at(source, line, "column '" + names[k] + "' appears twice");
  }
  std::string missing;
  for (const char* a : kAngleNames)
    if (!index.count(a)) missing += std::string(missing.empty() ? "" : ", ") + a;
  if (!missing.empty())
    fail_at(
        source, line,
        "missing angle column(s) " + missing + " (header must name theta_i,phi_i,theta_o,phi_o)");

  Layout lay;
  lay.slot_of_column.assign(names.size(), -1);
  for (int a = 0; a < 4; ++a) lay.slot_of_column[index[kAngleNames[a]]] = a;
  std::vector<std::size_t> channel_cols, sigma_cols;
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (lay.slot_of_column[k] >= 0) continue;
    if (names[k].rfind(kSigmaPrefix, 0) == 0)
      sigma_cols.push_back(k);
    else
      channel_cols.push_back(k);
  }
  if (channel_cols.empty()) fail_at(source, line, "no channel columns after the four angles");
  const int n = static_cast<int>(channel_cols.size());
  for (int c = 0; c < n; ++c) {
    lay.channels.push_back({names[channel_cols[c]], std::nullopt});
    lay.slot_of_column[channel_cols[c]] = 4 + c;
  }
  for (std::size_t k : sigma_cols) {
    const std::string ch = names[k].substr(kSigmaPrefix.size());
    auto it = std::find_if(lay.channels.begin(), lay.channels.end(),
                           [&](const Channel& c) { return c.name == ch; });
    if (it == lay.channels.end())
      fail_at(source, line, "column '" + names[k] + "' has no channel column '" + ch + "'");
    lay.slot_of_column[k] = 4 + n + static_cast<int>(it - lay.channels.begin());
  }
  if (!sigma_cols.empty()) {
    if (static_cast<int>(sigma_cols.size()) != n) {
      for (const Channel& c : lay.channels)
        if (!index.count(std::string(kSigmaPrefix) + c.name))
          fail_at(source, line,
                  "channel '" + c.name + "' has no sigma_" + c.name +
                      " column while other channels have one (give all or none)");
    }
    lay.has_sigma = true;
  }
  return lay;
}

}  // namespace

SampleSet parse_csv(std::string_view text, const std::string& source, CsvReadOptions opts) {
  const char* p = text.data();
  const char* const end = p + text.size();
  if (text.size() >= 3 && std::memcmp(p, "\xEF\xBB\xBF", 3) == 0) p += 3;

  Directives directives;
  std::optional<Layout> layout;
  SampleSet set;
  std::size_t line = 0;
  std::size_t n = 0, ncols = 0;
  std::vector<double> row;  // one parsed line, reused
  std::vector<double*> value_cols, sigma_cols;
  std::size_t count = 0;  // rows stored
  bool allow_negative = opts.allow_negative;
  // Negative values seen before a later "allow_negative" comment are checked at the end.
  std::size_t first_negative_line = 0;
  std::string first_negative_what;

  while (p < end) {
    const char* nl =
        static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
    const char* le = nl ? nl : end;
    const char* next = nl ? nl + 1 : end;
    ++line;
    const char* b = p;
    while (b < le && is_space(*b)) ++b;
    const char* e = le;
    while (e > b && (e[-1] == '\r' || is_space(e[-1]))) --e;
    p = next;
    if (b == e) continue;  // blank line: no sample on it
    if (*b == '#') {
      const std::size_t known = directives.wavelengths.size();
      parse_directive(std::string_view(b + 1, static_cast<std::size_t>(e - b - 1)), source, line,
                      directives);
      if (layout && directives.wavelengths.size() != known)
        fail_at(source, line, "wavelengths_nm must come before the header line");
      if (directives.allow_negative)
        allow_negative = opts.allow_negative || *directives.allow_negative;
      continue;
    }
    if (!layout) {
      layout = parse_header(std::string_view(b, static_cast<std::size_t>(e - b)), source, line);
      for (const auto& [name, nm] : directives.wavelengths) {
        auto it = std::find_if(layout->channels.begin(), layout->channels.end(),
                               [&key = name](const Channel& c) { return c.name == key; });
        if (it == layout->channels.end())
          fail_at(source, line, "wavelengths_nm names channel '" + name + "' which has no column");
        it->wavelength_nm = nm;
      }
      n = layout->channels.size();
      ncols = layout->slot_of_column.size();
      row.assign(4 + 2 * n, 0.0);
      set = SampleSet(layout->channels, layout->has_sigma);
      // One allocation, trimmed at the end: the rows are at most the lines left, and at most the
      // bytes left over the 2 ncols bytes a row takes at least (a digit and a separator a field),
      // so blank or comment lines cannot make it larger than the file justifies.
      const auto bytes_left = static_cast<std::size_t>(end - p);
      set.resize(std::min(static_cast<std::size_t>(std::count(p, end, '\n')) + 1,
                          bytes_left / (2 * ncols) + 1));
      value_cols.clear();
      sigma_cols.clear();
      for (std::size_t c = 0; c < n; ++c) {
        value_cols.push_back(set.value(c).data());
        if (layout->has_sigma) sigma_cols.push_back(set.sigma(c).data());
      }
      continue;
    }
    // A data line.
    const char* f = b;
    std::size_t col = 0;
    while (true) {
      const char* fe =
          static_cast<const char*>(std::memchr(f, ',', static_cast<std::size_t>(e - f)));
      if (!fe) fe = e;
      if (col < ncols) {
        double v;
        const NumberStatus st = parse_number(f, fe, v);
        if (st != NumberStatus::Ok) {
          fail_at(source, line,
                  "column " + std::to_string(col + 1) + ": " + show_field(f, fe) +
                      (st == NumberStatus::NotNumber ? " is not a number"
                                                     : " is NaN or infinite (not allowed)"));
        }
        row[static_cast<std::size_t>(layout->slot_of_column[col])] = v;
      }
      ++col;
      if (fe == e) break;
      f = fe + 1;
    }
    if (col != ncols)
      fail_at(source, line,
              "expected " + std::to_string(ncols) + " fields as in the header, found " +
                  std::to_string(col));
    for (int a : {0, 2})
      if (!(row[a] >= 0.0 && row[a] <= 90.0))
        fail_at(source, line,
                std::string(kAngleNames[a]) + " = " + std::to_string(row[a]) +
                    " degrees is outside [0, 90]");
    for (std::size_t c = 0; c < n; ++c) {
      if (layout->has_sigma && row[4 + n + c] < 0)
        fail_at(source, line, "sigma_" + layout->channels[c].name + " is negative");
      if (row[4 + c] < 0 && !allow_negative && first_negative_line == 0) {
        first_negative_line = line;
        first_negative_what = layout->channels[c].name;
      }
    }
    if (count >= set.size()) fail_at(source, line, "more rows than the bound taken for the file");
    const DirectionPair d{deg_to_rad(row[0]), azimuth(row[1]), deg_to_rad(row[2]), azimuth(row[3])};
    set.set_direction(count, d);
    for (std::size_t c = 0; c < n; ++c) value_cols[c][count] = row[4 + c];
    for (std::size_t c = 0; c < sigma_cols.size(); ++c) sigma_cols[c][count] = row[4 + n + c];
    ++count;
  }
  set.resize(count);
  if (!layout) throw Error(source + ": no header line (expected theta_i,phi_i,theta_o,phi_o,...)");
  if (first_negative_line != 0 && !allow_negative)
    fail_at(source, first_negative_line,
            "negative f_r in channel " + first_negative_what +
                " (allowed only when the file says '# allow_negative: true')");
  set.set_allow_negative(allow_negative);

  return set;
}

SampleSet read_csv(const std::filesystem::path& path, CsvReadOptions opts) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path.string() + ": cannot open CSV file (" + std::strerror(errno) + ")");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
    throw Error(path.string() + ": not a regular file");
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size == 0) return parse_csv({}, path.string(), opts);
  // Map the file read-only: no copy and no buffer allocation, pages come from the page cache.
  void* map = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
  if (map == MAP_FAILED) {
    // Fall back to one read into an uninitialised buffer.
    std::unique_ptr<char[]> buf(new char[size]);
    std::size_t got = 0;
    while (got < size) {
      const ssize_t r = ::read(fd, buf.get() + got, size - got);
      if (r <= 0) throw Error(path.string() + ": read failed");
      got += static_cast<std::size_t>(r);
    }
    return parse_csv(std::string_view(buf.get(), size), path.string(), opts);
  }
  struct Unmapper {
    void* p;
    std::size_t n;
    ~Unmapper() { ::munmap(p, n); }
  } unmapper{map, size};
  ::madvise(map, size, MADV_SEQUENTIAL);
  return parse_csv(std::string_view(static_cast<const char*>(map), size), path.string(), opts);
}

namespace {

// Shortest text that reads back as exactly x.
char* put_number(char* p, double x) {
  return std::to_chars(p, p + 32, x).ptr;
}

// An angle in degrees, preferring the short decimal (e.g. "30") whenever it converts back to
// exactly the same radians.
char* put_angle(char* p, double rad, bool wrap) {
  double deg = rad_to_deg(rad);
  char tmp[40];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, deg, std::chars_format::general, 15);
  double rounded;
  if (std::from_chars(tmp, r.ptr, rounded).ec == std::errc() && deg_to_rad(rounded) == rad)
    deg = rounded;
  if (wrap && deg >= 360.0) deg = 0.0;
  return put_number(p, deg);
}

void check_channel_name(const std::string& name) {
  if (name.empty() || name.find_first_of(",\n\r\"#") != std::string::npos || name.front() == ' ' ||
      name.back() == ' ')
    throw Error("channel name '" + name + "' cannot be a CSV column name");
  for (const char* a : kAngleNames)
    if (name == a) throw Error("channel name '" + name + "' clashes with an angle column");
  if (name.rfind(kSigmaPrefix, 0) == 0)
    throw Error("channel name '" + name + "' cannot start with sigma_");
}

}  // namespace

std::string format_csv(const SampleSet& s) {
  const std::size_t n = s.channel_count();
  if (n == 0) throw Error("cannot write a CSV file without channels");
  bool negative = s.allow_negative();
  for (std::size_t c = 0; c < n; ++c) {
    check_channel_name(s.channels()[c].name);
    for (double v : s.value(c)) {
      if (!std::isfinite(v)) throw Error("channel " + s.channels()[c].name + " holds NaN or inf");
      if (v < 0) negative = true;
    }
    for (double v : s.sigma(c))
      if (!std::isfinite(v) || v < 0)
        throw Error("sigma of channel " + s.channels()[c].name + " is negative, NaN or inf");
  }
  for (auto col : {s.theta_i(), s.theta_o()})
    for (double t : col)
      if (!(t >= -1e-12 && t <= kPi / 2 + 1e-12))
        throw Error("a theta angle lies outside [0, 90] degrees");

  std::string out;
  out.reserve(64 + s.size() * (4 + 2 * n) * 20);
  if (negative) out += "# allow_negative: true\n";
  bool any_wavelength = false;
  for (const Channel& c : s.channels()) any_wavelength |= c.wavelength_nm.has_value();
  if (any_wavelength) {
    out += "# wavelengths_nm: ";
    bool first = true;
    char buf[40];
    for (const Channel& c : s.channels()) {
      if (!c.wavelength_nm) continue;
      if (!first) out += ", ";
      first = false;
      out += c.name + "=";
      out.append(buf, put_number(buf, *c.wavelength_nm));
    }
    out += "\n";
  }
  out += "theta_i,phi_i,theta_o,phi_o";
  for (const Channel& c : s.channels()) out += "," + c.name;
  if (s.has_sigma())
    for (const Channel& c : s.channels()) out += ",sigma_" + c.name;
  out += "\n";

  std::vector<char> line((4 + 2 * n) * 34 + 2);
  for (std::size_t i = 0; i < s.size(); ++i) {
    char* p = line.data();
    const double ti = std::clamp(s.theta_i()[i], 0.0, kPi / 2);
    const double to = std::clamp(s.theta_o()[i], 0.0, kPi / 2);
    p = put_angle(p, ti, false);
    *p++ = ',';
    p = put_angle(p, wrap_phi(s.phi_i()[i]), true);
    *p++ = ',';
    p = put_angle(p, to, false);
    *p++ = ',';
    p = put_angle(p, wrap_phi(s.phi_o()[i]), true);
    for (std::size_t c = 0; c < n; ++c) {
      *p++ = ',';
      p = put_number(p, s.value(c)[i]);
    }
    if (s.has_sigma())
      for (std::size_t c = 0; c < n; ++c) {
        *p++ = ',';
        p = put_number(p, s.sigma(c)[i]);
      }
    *p++ = '\n';
    out.append(line.data(), p);
  }
  return out;
}

void write_csv(const std::filesystem::path& path, const SampleSet& samples) {
  std::string text;
  try {
    text = format_csv(samples);
  } catch (const Error& e) {
    throw Error(path.string() + ": " + e.what());
  }
  write_output_file(path, text);
}

}  // namespace gonio
