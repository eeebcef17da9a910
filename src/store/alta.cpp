// ALTA data file reader (text and binary variants): the header, then each row checked against
// its parametrization's ranges, turned into a direction pair and values (and sigma). Rows within
// kAltaAngleTolerance of a range's end are brought onto it; rows below the horizon are skipped
// and counted in the AltaReadReport, so no row disappears unaccounted for.
#include "gonio/store/alta.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string_view>
#include <vector>

#include "gonio/core/error.hpp"

namespace gonio::store {

namespace {

struct Header {
  int n_in = -1, n_out = -1;
  std::string param_in, param_out;
  std::vector<int> vs;  // per output
  bool binary = false;
  std::string precision = "ieee754-double", endian = "little";
  long long sample_count = -1;
};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

int input_dims(const std::string& p) {
  if (p == "RUSIN_TH_TD_PD" || p == "ISOTROPIC_TL_TV_PROJ_DPHI") return 3;
  if (p == "RUSIN_TH_PH_TD_PD" || p == "SPHERICAL_TL_PL_TV_PV") return 4;
  if (p == "CARTESIAN") return 6;
  return -1;
}

// Where a row's directions lie: above the horizon as given, brought onto it from within the
// tolerance (or with a polar angle brought into [0, pi/2]), or below it.
enum class Horizon { kAbove, kClamped, kBelow };

// A polar angle that check_angles let through (within kAltaAngleTolerance of [0, pi/2]) clamped
// into the range.
double clamped_polar(double v, bool& clamped) {
  if (v >= 0.0 && v <= kPi / 2) return v;
  clamped = true;
  return std::clamp(v, 0.0, kPi / 2);
}

// A unit direction within kAltaAngleTolerance below the horizon (rounding, as at theta = pi/2
// computed from projections) is put on it, at theta = pi/2 exactly: cos(pi/2) rounds to
// 6.1e-17, so it stays just above.
Horizon onto_horizon(Vec3& w) {
  if (w.z() > 0.0) return Horizon::kAbove;
  if (!(w.z() > -std::sin(kAltaAngleTolerance))) return Horizon::kBelow;
  w = spherical_to_cartesian(kPi / 2, std::atan2(w.y(), w.x()));
  return Horizon::kClamped;
}

// Directions from one row of inputs (checked by check_angles).
Horizon directions(const std::string& p, const double* in, Vec3& wi, Vec3& wo) {
  bool clamped = false;
  double x[6];
  std::copy(in, in + input_dims(p), x);
  if (p == "RUSIN_TH_TD_PD") {
    x[0] = clamped_polar(x[0], clamped);
    x[1] = clamped_polar(x[1], clamped);
  } else if (p == "RUSIN_TH_PH_TD_PD") {
    x[0] = clamped_polar(x[0], clamped);
    x[2] = clamped_polar(x[2], clamped);
  } else if (p == "ISOTROPIC_TL_TV_PROJ_DPHI" || p == "SPHERICAL_TL_PL_TV_PV") {
    x[0] = clamped_polar(x[0], clamped);
    if (p == "SPHERICAL_TL_PL_TV_PV") x[2] = clamped_polar(x[2], clamped);
  }
  if (p == "RUSIN_TH_TD_PD") {
    from_half_diff({x[0], 0.0, x[1], x[2]}, wi, wo);
  } else if (p == "RUSIN_TH_PH_TD_PD") {
    from_half_diff({x[0], x[1], x[2], x[3]}, wi, wo);
  } else if (p == "ISOTROPIC_TL_TV_PROJ_DPHI") {
    // theta_v is the length of its projections, which rounds to just past pi/2 at the horizon.
    const double tv = clamped_polar(std::hypot(x[1], x[2]), clamped);
    const double dphi = tv > 0 ? std::atan2(x[2], x[1]) : 0.0;
    wi = spherical_to_cartesian(x[0], 0.0);
    wo = spherical_to_cartesian(tv, dphi);
  } else if (p == "SPHERICAL_TL_PL_TV_PV") {
    wi = spherical_to_cartesian(x[0], x[1]);
    wo = spherical_to_cartesian(x[2], x[3]);
  } else {  // CARTESIAN
    wi = Vec3(x[0], x[1], x[2]);
    wo = Vec3(x[3], x[4], x[5]);
    if (!(wi.norm() > 0) || !(wo.norm() > 0)) return Horizon::kBelow;
    wi.normalize();
    wo.normalize();
  }
  const Horizon hi = onto_horizon(wi), ho = onto_horizon(wo);
  if (hi == Horizon::kBelow || ho == Horizon::kBelow) return Horizon::kBelow;
  return clamped || hi == Horizon::kClamped || ho == Horizon::kClamped ? Horizon::kClamped
                                                                       : Horizon::kAbove;
}

std::vector<Channel> output_channels(const std::string& p, int n_out, const std::string& source) {
  if (p == "RGB_COLOR") {
    if (n_out != 3)
      throw Error(source + ": RGB_COLOR needs 3 outputs, #DIM gives " + std::to_string(n_out));
    return rgb_channels();
  }
  if (p == "XYZ_COLOR") {
    if (n_out != 3)
      throw Error(source + ": XYZ_COLOR needs 3 outputs, #DIM gives " + std::to_string(n_out));
    return {{"X", std::nullopt}, {"Y", std::nullopt}, {"Z", std::nullopt}};
  }
  if (p != "INV_STERADIAN" && p != "INV_STERADIAN_COSINE_FACTOR")
    throw Error(source + ": unsupported #PARAM_OUT '" + p + "'");
  if (n_out == 1) return {{"Y", std::nullopt}};
  if (n_out == 3) return rgb_channels();
  std::vector<Channel> ch;
  for (int i = 0; i < n_out; ++i) {
    Channel c;
    c.name = std::to_string(i);
    c.name.insert(c.name.begin(), 'C');
    ch.push_back(std::move(c));
  }
  return ch;
}

// "#ALTA END HEADER" (or HEADER END, with or without ALTA): the whole line, so a comment that
// mentions the words does not end the header.
bool is_header_end(std::string_view line) {
  std::string_view t = trim(line.substr(1));
  if (t.substr(0, 4) == "ALTA") t = trim(t.substr(4));
  return t == "END HEADER" || t == "HEADER END";
}

// Refuses a row whose angles lie outside their ranges (radians) by more than
// kAltaAngleTolerance: polar angles in [0, pi/2], azimuths in [-2 pi, 2 pi], the projected view
// angle of ISOTROPIC_TL_TV_PROJ_DPHI within pi/2.
void check_angles(const std::string& p, const double* x, const std::string& where) {
  constexpr double kTol = kAltaAngleTolerance;
  const auto polar = [&](double v, const char* name) {
    if (!(v >= -kTol && v <= kPi / 2 + kTol))
      throw Error(where + ": " + name + " = " + std::to_string(v) + " rad is outside [0, pi/2]");
  };
  const auto azimuth = [&](double v, const char* name) {
    if (!(std::abs(v) <= 2 * kPi + kTol))
      throw Error(where + ": " + name + " = " + std::to_string(v) +
                  " rad is outside [-2 pi, 2 pi]");
  };
  if (p == "RUSIN_TH_TD_PD") {
    polar(x[0], "theta_h");
    polar(x[1], "theta_d");
    azimuth(x[2], "phi_d");
  } else if (p == "RUSIN_TH_PH_TD_PD") {
    polar(x[0], "theta_h");
    azimuth(x[1], "phi_h");
    polar(x[2], "theta_d");
    azimuth(x[3], "phi_d");
  } else if (p == "ISOTROPIC_TL_TV_PROJ_DPHI") {
    polar(x[0], "theta_l");
    polar(std::hypot(x[1], x[2]), "theta_v (from its projections)");
  } else if (p == "SPHERICAL_TL_PL_TV_PV") {
    polar(x[0], "theta_l");
    azimuth(x[1], "phi_l");
    polar(x[2], "theta_v");
    azimuth(x[3], "phi_v");
  }
}

class RowSink {
 public:
  RowSink(const Header& h, const std::string& source)
      : h_(h), source_(source), samples_(output_channels(h.param_out, h.n_out, source), has_vs(h)) {
    report_.source = source;
    samples_.set_allow_negative(true);
    values_.resize(h.n_out);
    sigma_.resize(has_vs(h) ? h.n_out : 0);
  }
  static bool has_vs(const Header& h) {
    for (int v : h.vs)
      if (v) return true;
    return false;
  }
  int row_width() const {
    int w = h_.n_in;
    for (int o = 0; o < h_.n_out; ++o) w += 1 + h_.vs[o];
    return w;
  }
  void add(const double* x, const std::string& where) {
    for (int k = 0; k < row_width(); ++k)
      if (!std::isfinite(x[k])) throw Error(where + ": value is not a finite number");
    check_angles(h_.param_in, x, where);
    ++report_.rows;
    Vec3 wi, wo;
    const Horizon horizon = directions(h_.param_in, x, wi, wo);
    if (horizon == Horizon::kBelow) {
      if (report_.below_horizon++ == 0) report_.first_below_horizon = where;
      return;
    }
    if (horizon == Horizon::kClamped) ++report_.clamped;
    const double cos_l = wi.z();
    const double* o = x + h_.n_in;
    for (int c = 0; c < h_.n_out; ++c) {
      double v = o[0];
      if (h_.param_out == "INV_STERADIAN_COSINE_FACTOR") v /= cos_l;
      if (!std::isfinite(v))
        throw Error(where + ": value over the cosine factor is not a finite number");
      values_[c] = v;
      if (!sigma_.empty()) {
        double s = 0;
        if (h_.vs[c] == 1) {
          if (o[1] < 0) throw Error(where + ": the confidence radius (#VS 1) is negative");
          s = o[1];
        }
        if (h_.vs[c] == 2) {
          if (o[2] < o[1])
            throw Error(where + ": the confidence interval (#VS 2) ends below its start");
          s = (o[2] - o[1]) / 2;
        }
        if (h_.param_out == "INV_STERADIAN_COSINE_FACTOR") s /= cos_l;
        if (!std::isfinite(s))
          throw Error(where + ": confidence over the cosine factor is not a finite number");
        sigma_[c] = s;
      }
      o += 1 + h_.vs[c];
    }
    samples_.push_back(DirectionPair::from_vectors(wi, wo), values_, sigma_);
  }
  SampleSet take(AltaReadReport* report) {
    if (report) *report = report_;
    return std::move(samples_);
  }

 private:
  const Header& h_;
  std::string source_;
  SampleSet samples_;
  std::vector<double> values_, sigma_;
  AltaReadReport report_;
};

void finish_header(Header& h, const std::string& source) {
  if (h.n_in < 0 || h.n_out <= 0) throw Error(source + ": ALTA header has no valid #DIM line");
  if (h.n_out > 64) throw Error(source + ": ALTA #DIM has too many outputs");
  if (h.param_in.empty()) throw Error(source + ": ALTA header has no #PARAM_IN");
  if (input_dims(h.param_in) < 0)
    throw Error(source + ": unsupported #PARAM_IN '" + h.param_in + "'");
  if (input_dims(h.param_in) != h.n_in)
    throw Error(source + ": #PARAM_IN " + h.param_in + " has " +
                std::to_string(input_dims(h.param_in)) + " inputs, #DIM says " +
                std::to_string(h.n_in));
  if (h.param_out.empty()) h.param_out = "INV_STERADIAN";
  if (h.vs.empty()) h.vs.assign(h.n_out, 0);
  if (h.vs.size() == 1) h.vs.assign(h.n_out, h.vs[0]);
  if (static_cast<int>(h.vs.size()) != h.n_out)
    throw Error(source + ": #VS lists " + std::to_string(h.vs.size()) + " entries for " +
                std::to_string(h.n_out) + " outputs");
  for (int v : h.vs)
    if (v < 0 || v > 2) throw Error(source + ": #VS must be 0, 1 or 2");
}

// Parses one header line ("#KEY values"); returns false for a comment.
void header_line(Header& h, std::string_view line, const std::string& where) {
  std::istringstream in{std::string(line.substr(1))};
  std::string key;
  in >> key;
  if (key == "DIM") {
    if (!(in >> h.n_in >> h.n_out) || h.n_in < 0 || h.n_out < 0)
      throw Error(where + ": malformed #DIM line");
  } else if (key == "PARAM_IN") {
    in >> h.param_in;
  } else if (key == "PARAM_OUT") {
    in >> h.param_out;
  } else if (key == "VS") {
    h.vs.clear();
    int v;
    while (in >> v) h.vs.push_back(v);
    if (h.vs.empty()) throw Error(where + ": malformed #VS line");
  } else if (key == "FORMAT") {
    std::string f;
    in >> f;
    h.binary = f == "binary";
  } else if (key == "PRECISION") {
    in >> h.precision;
  } else if (key == "ENDIAN") {
    in >> h.endian;
  } else if (key == "SAMPLE_COUNT") {
    if (!(in >> h.sample_count) || h.sample_count < 0)
      throw Error(where + ": malformed #SAMPLE_COUNT line");
  }
}

}  // namespace

std::vector<std::string> AltaReadReport::notes() const {
  std::vector<std::string> out;
  const auto rows_word = [](std::size_t n) {
    return std::to_string(n) + (n == 1 ? " row" : " rows");
  };
  if (below_horizon > 0)
    out.push_back(source + ": " + rows_word(below_horizon) + " of " + std::to_string(rows) +
                  " skipped: their directions lie below the horizon (the first at " +
                  first_below_horizon + ")");
  if (clamped > 0) {
    char tol[32];
    std::snprintf(tol, sizeof tol, "%g", kAltaAngleTolerance);
    out.push_back(source + ": " + rows_word(clamped) + " within " + tol +
                  " rad past the horizon (or past the end of a polar angle's range) kept, on it");
  }
  return out;
}

bool looks_like_alta(std::span<const uint8_t> head) {
  const std::string_view s(reinterpret_cast<const char*>(head.data()), head.size());
  // A header keyword as a whole word: "#DIM 3 1", not "#DIMENSIONS" or a comment.
  const auto keyword = [](std::string_view line, std::string_view key) {
    return line.substr(0, key.size()) == key &&
           (line.size() == key.size() || line[key.size()] == ' ' || line[key.size()] == '\t');
  };
  // ALTA requires #DIM before the data: it decides. Other keywords count only when the head ends
  // inside a long header.
  bool other_keyword = false;
  std::size_t pos = 0;
  while (pos < s.size()) {
    const std::size_t end = std::min(s.find('\n', pos), s.size());
    const std::string_view line = trim(s.substr(pos, end - pos));
    pos = end + 1;
    if (line.empty()) continue;
    if (line[0] != '#') return false;
    if (keyword(line, "#DIM")) return true;
    for (std::string_view key : {"#PARAM_IN", "#PARAM_OUT", "#ALTA", "#FORMAT", "#VS"})
      other_keyword = other_keyword || keyword(line, key);
  }
  return other_keyword;
}

SampleSet parse_alta(std::span<const uint8_t> bytes, const std::string& source,
                     AltaReadReport* report) {
  const std::string_view s(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  Header h;
  std::size_t pos = 0;
  int line_no = 0;
  bool header_done = false;
  std::size_t data_start = 0;
  // Header: '#' + letter lines; ends at #ALTA END HEADER / #BEGIN_STREAM or the first data line.
  while (pos < s.size() && !header_done) {
    const std::size_t end = std::min(s.find('\n', pos), s.size());
    const std::string_view line = trim(s.substr(pos, end - pos));
    const std::size_t next = end + 1;
    ++line_no;
    const std::string where = source + ":" + std::to_string(line_no);
    if (line.empty()) {
      pos = next;
      continue;
    }
    if (line[0] != '#') {
      header_done = true;
      data_start = pos;
      --line_no;  // the data loop counts this line again
      break;
    }
    if (is_header_end(line)) {
      header_done = true;
      data_start = next;
      pos = next;
      break;
    }
    if (line.substr(0, 13) == "#BEGIN_STREAM") {
      header_done = true;
      data_start = std::min(next, s.size());
      pos = next;
      break;
    }
    if (line.size() > 1 && std::isalpha(static_cast<unsigned char>(line[1])))
      header_line(h, line, where);
    pos = next;
  }
  if (!header_done) data_start = s.size();
  finish_header(h, source);
  RowSink sink(h, source);
  const int width = sink.row_width();

  if (h.binary) {
    if (h.precision != "ieee754-double")
      throw Error(source + ": unsupported #PRECISION " + h.precision);
    if (h.endian != "little") throw Error(source + ": unsupported #ENDIAN " + h.endian);
    if (h.sample_count < 0) throw Error(source + ": binary ALTA file has no #SAMPLE_COUNT");
    const std::size_t avail = s.size() - std::min(data_start, s.size());
    if (static_cast<unsigned long long>(h.sample_count) > avail / (8ull * width))
      throw Error(source + ": #SAMPLE_COUNT " + std::to_string(h.sample_count) +
                  " needs more data than the file holds (truncated?)");
    std::vector<double> row(width);
    const uint8_t* p = bytes.data() + data_start;
    for (long long i = 0; i < h.sample_count; ++i) {
      for (int k = 0; k < width; ++k, p += 8) {
        uint64_t v = 0;
        for (int b = 0; b < 8; ++b) v |= static_cast<uint64_t>(p[b]) << (8 * b);
        row[k] = std::bit_cast<double>(v);
      }
      sink.add(row.data(), source + ": sample " + std::to_string(i));
    }
    return sink.take(report);
  }

  std::vector<double> row(width);
  pos = data_start;
  while (pos < s.size()) {
    const std::size_t end = std::min(s.find('\n', pos), s.size());
    const std::string_view line = trim(s.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    const std::string where = source + ":" + std::to_string(line_no);
    const std::string text(line);
    const char* c = text.c_str();
    int k = 0;
    while (true) {
      while (*c == ' ' || *c == '\t' || *c == ',') ++c;
      if (!*c) break;
      if (k >= width)
        throw Error(where + ": more than the " + std::to_string(width) +
                    " columns the header declares");
      // Decimal numbers only (from_chars: no hexadecimal, no locale); a leading '+' is allowed.
      const char* first = *c == '+' && c[1] != '-' ? c + 1 : c;
      const char* line_end = text.c_str() + text.size();
      const auto [e, ec] = std::from_chars(first, line_end, row[k]);
      if (ec != std::errc() || (*e && *e != ' ' && *e != '\t' && *e != ','))
        throw Error(where + ": field " + std::to_string(k + 1) + " is not a number");
      c = e;
      ++k;
    }
    if (k != width)
      throw Error(where + ": " + std::to_string(k) + " columns, the header declares " +
                  std::to_string(width));
    sink.add(row.data(), where);
  }
  return sink.take(report);
}

SampleSet read_alta(const std::filesystem::path& path, AltaReadReport* report) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string data = ss.str();
  return parse_alta({reinterpret_cast<const uint8_t*>(data.data()), data.size()}, path.string(),
                    report);
}

}  // namespace gonio::store
