// Radiometric calibration: measuring darks and the reference, converting readings to f_r with
// propagated uncertainty, and the JSON form kept in the session folder.
#include "gonio/acquisition/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <sstream>
#include <string_view>

#include "gonio/core/error.hpp"
#include "gonio/core/geometry.hpp"
#include "gonio/core/json_file.hpp"

namespace gonio::acquisition {

double aperture_solid_angle(double radius, double distance) {
  if (!(radius > 0) || !(distance > 0) || !std::isfinite(radius) || !std::isfinite(distance))
    throw Error("detector aperture: radius and distance must be positive (got radius " +
                std::to_string(radius) + ", distance " + std::to_string(distance) + ")");
  // 1 - d / sqrt(d^2 + r^2) = r^2 / (sqrt(d^2 + r^2) (sqrt(d^2 + r^2) + d)), without the
  // cancellation of the first form for small apertures.
  const double h = std::hypot(distance, radius);
  return 2.0 * kPi * radius * radius / (h * (h + distance));
}

std::string to_string(CalibrationMethod m) {
  return m == CalibrationMethod::Absolute ? "absolute" : "relative";
}

CalibrationMethod parse_calibration_method(const std::string& s) {
  if (s == "absolute") return CalibrationMethod::Absolute;
  if (s == "relative") return CalibrationMethod::Relative;
  throw Error("calibration method '" + s + "' is neither 'absolute' nor 'relative'");
}

const DarkLevel& ChannelCalibration::dark(double range_w) const {
  const DarkLevel* best = nullptr;
  double best_distance = 0;
  for (const auto& d : darks) {
    const double distance = std::abs(std::log(d.range_w / range_w));
    if (!best || distance < best_distance) {
      best = &d;
      best_distance = distance;
    }
  }
  // Meter ranges are decades or finer; more than a factor 1.5 away means no dark was taken there.
  if (!best || !(best_distance < std::log(1.5))) {
    std::ostringstream msg;
    msg << "calibration has no dark level for the " << range_w << " W range";
    throw Error(msg.str());
  }
  return *best;
}

CalibratedValue calibrate(const Calibration& cal, std::size_t channel, double reading_w,
                          double range_w, double cos_theta_o) {
  if (channel >= cal.channels.size())
    throw Error("calibration has " + std::to_string(cal.channels.size()) +
                " channels; no channel " + std::to_string(channel));
  if (!(cos_theta_o > 0)) throw Error("calibration: the detector is at or below the horizon");
  const ChannelCalibration& ch = cal.channels[channel];
  if (!(ch.reference_w > 0))
    throw Error("calibration: the reference reading of channel " + std::to_string(channel) +
                " is not above its dark level");
  const DarkLevel& dark = ch.dark(range_w);
  const double signal = reading_w - dark.mean_w;
  const double read2 = dark.read_sigma_w * dark.read_sigma_w;
  const double dark_mean_var = dark.readings > 0 ? read2 / dark.readings : 0.0;
  const double drift = cal.dark_drift_rel * dark.range_w;
  // The reading's own noise, independent from one sample to the next.
  const double signal_var = ch.shot_w * std::max(signal, 0.0) + read2 + drift * drift;

  double k = 0;
  if (cal.method == CalibrationMethod::Absolute) {
    if (!(cal.solid_angle_sr > 0)) throw Error("calibration: detector solid angle is not positive");
    k = 1.0 / (cal.solid_angle_sr * cos_theta_o);
  } else {
    k = cal.reference_reflectance / kPi * cal.reference_cos_theta_o / cos_theta_o;
  }
  const double den = ch.reference_w;
  CalibratedValue v;
  v.fr = k * signal / den;
  v.sigma = std::sqrt(k * k * signal_var) / den;
  // The errors of the dark mean (shared by every reading on the range) and of the reference
  // mean (shared by every reading): common to many samples, so kept out of sigma.
  v.systematic = std::sqrt(k * k * dark_mean_var + v.fr * v.fr * ch.reference_variance_w2) / den;
  return v;
}

namespace {

struct Stats {
  double mean = 0, variance = 0;
};

Stats stats(const std::vector<double>& v) {
  Stats s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  if (v.size() > 1) {
    for (double x : v) s.variance += (x - s.mean) * (x - s.mean);
    s.variance /= static_cast<double>(v.size() - 1);
  }
  return s;
}

}  // namespace

namespace {

// A value as an error message shows it ("0.5", "1e-09", "nan").
std::string number_text(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

}  // namespace

void CalibrationOptions::validate() const {
  if (ranges_w.empty()) throw InvalidOption("ranges_w", "must list at least one meter range");
  for (double r : ranges_w)
    if (!(std::isfinite(r) && r > 0))
      throw InvalidOption("ranges_w", "must hold positive ranges in watts, got " + number_text(r));
  if (dark_readings < 2)
    throw InvalidOption("dark_readings",
                        "must be at least 2, got " + std::to_string(dark_readings));
  if (reference_readings < 2)
    throw InvalidOption("reference_readings",
                        "must be at least 2, got " + std::to_string(reference_readings));
  if (method == CalibrationMethod::Relative &&
      !(reference_reflectance > 0 && reference_reflectance <= 1))
    throw InvalidOption("reference_reflectance", "must be in (0, 1] for the relative method, got " +
                                                     number_text(reference_reflectance));
  if (!(reference_cos_theta_o > 0 && reference_cos_theta_o <= 1))
    throw InvalidOption("reference_cos_theta_o",
                        "must be in (0, 1], got " + number_text(reference_cos_theta_o));
  if (!(std::isfinite(dark_drift_rel) && dark_drift_rel >= 0))
    throw InvalidOption("dark_drift_rel",
                        "must not be negative, got " + number_text(dark_drift_rel));
  if (!(std::isfinite(solid_angle_sr) && solid_angle_sr >= 0))
    throw InvalidOption("solid_angle_sr", "must not be negative (0 takes it from the rig), got " +
                                              number_text(solid_angle_sr));
  if (shot_w && !(std::isfinite(*shot_w) && *shot_w >= 0))
    throw InvalidOption("shot_w", "must not be negative, got " + number_text(*shot_w));
}

Calibration measure_calibration(drivers::Radiometer& meter, int channel_count,
                                CalibrationFixture& fixture, const CalibrationOptions& opts) {
  opts.validate();
  if (channel_count < 1) throw Error("calibration needs at least one meter channel");
  // Checked before every reading: a reading takes tens of milliseconds on hardware, the whole
  // procedure about half a minute.
  auto check_stop = [&](const char* phase) {
    if (opts.stop_requested && opts.stop_requested())
      throw CalibrationInterrupted(std::string("calibration interrupted during the ") + phase);
  };
  Calibration cal;
  cal.method = opts.method;
  cal.solid_angle_sr = opts.solid_angle_sr;
  cal.reference_reflectance = opts.reference_reflectance;
  cal.reference_cos_theta_o = opts.reference_cos_theta_o;
  cal.dark_drift_rel = opts.dark_drift_rel;
  cal.channels.resize(static_cast<std::size_t>(channel_count));
  std::uint64_t count = 0;
  const char* phase = "dark readings";
  auto reading = [&](int channel) {
    check_stop(phase);
    if (opts.before_reading) opts.before_reading(count);
    ++count;
    return meter.read_power(channel);
  };

  // Darks, one per range the meter offers among the requested ones.
  check_stop(phase);
  fixture.set_shutter(false);
  for (int c = 0; c < channel_count; ++c) {
    auto& ch = cal.channels[static_cast<std::size_t>(c)];
    meter.set_auto_range(c, false);
    for (double requested : opts.ranges_w) {
      meter.set_range(c, requested);
      const double range = meter.range(c);
      const bool seen = std::any_of(ch.darks.begin(), ch.darks.end(), [&](const DarkLevel& d) {
        return std::abs(std::log(d.range_w / range)) < 1e-6;
      });
      if (seen) continue;
      std::vector<double> values;
      for (int i = 0; i < opts.dark_readings; ++i) {
        // Set again before each reading: a meter reopened after a disconnect starts afresh.
        if (i > 0) meter.set_range(c, requested);
        values.push_back(reading(c));
      }
      const Stats s = stats(values);
      ch.darks.push_back({range, s.mean, std::sqrt(s.variance), opts.dark_readings});
    }
    std::sort(ch.darks.begin(), ch.darks.end(),
              [](const DarkLevel& a, const DarkLevel& b) { return a.range_w < b.range_w; });
  }

  // The reference on the smallest range that holds it, then held fixed for the repeats. Auto
  // range starts there; a beam just above a range's nominal full scale (1 mW on the 1 mW range
  // plus the dark) is still read on that range when the meter does not report it over range,
  // with the range's read noise instead of ten times more on the next one.
  phase = "reference readings";
  check_stop(phase);
  fixture.select_reference(opts.method, opts.reference_reflectance);
  fixture.set_target(CalibrationFixture::Target::Reference);
  fixture.set_shutter(true);
  for (int c = 0; c < channel_count; ++c) {
    auto& ch = cal.channels[static_cast<std::size_t>(c)];
    meter.set_auto_range(c, true);
    (void)reading(c);
    double range = meter.range(c);
    meter.set_auto_range(c, false);
    for (auto it = std::find_if(ch.darks.rbegin(), ch.darks.rend(),
                                [&](const DarkLevel& d) { return d.range_w < range * (1 - 1e-6); });
         it != ch.darks.rend(); ++it) {
      meter.set_range(c, it->range_w);
      try {
        (void)reading(c);
      } catch (const drivers::DeviceError& e) {
        if (e.kind() != drivers::DeviceError::Kind::OverRange) throw;
        break;
      }
      range = meter.range(c);
    }
    meter.set_range(c, range);
    const double actual_range = meter.range(c);
    std::vector<double> values;
    for (int i = 0; i < opts.reference_readings; ++i) {
      if (i > 0) meter.set_range(c, actual_range);
      values.push_back(reading(c));
    }
    const Stats s = stats(values);
    const DarkLevel& dark = ch.dark(actual_range);
    const double read2 = dark.read_sigma_w * dark.read_sigma_w;
    ch.reference_range_w = actual_range;
    ch.reference_w = s.mean - dark.mean_w;
    if (!(ch.reference_w > 0))
      throw Error("calibration: meter channel " + std::to_string(c + 1) +
                  " reads no more with the reference than dark; is the source on?");
    const double drift = cal.dark_drift_rel * dark.range_w;
    ch.reference_variance_w2 =
        s.variance / opts.reference_readings + read2 / dark.readings + drift * drift;
    if (opts.shot_w) {
      ch.shot_w = *opts.shot_w;
    } else {
      // The excess of the reference variance over the read noise, when it is resolved (above
      // twice the standard error of the two variance estimates).
      const double excess = s.variance - read2;
      const double se = std::sqrt(2.0 / (opts.reference_readings - 1)) * s.variance +
                        std::sqrt(2.0 / std::max(1, dark.readings - 1)) * read2;
      ch.shot_w = excess > 2 * se ? excess / ch.reference_w : 0.0;
    }
  }
  fixture.set_target(CalibrationFixture::Target::Sample);
  return cal;
}

nlohmann::json to_json(const Calibration& cal) {
  nlohmann::json channels = nlohmann::json::array();
  for (const auto& ch : cal.channels) {
    nlohmann::json darks = nlohmann::json::array();
    for (const auto& d : ch.darks)
      darks.push_back({{"range_w", d.range_w},
                       {"mean_w", d.mean_w},
                       {"read_sigma_w", d.read_sigma_w},
                       {"readings", d.readings}});
    channels.push_back({{"darks", darks},
                        {"reference_range_w", ch.reference_range_w},
                        {"reference_w", ch.reference_w},
                        {"reference_variance_w2", ch.reference_variance_w2},
                        {"shot_w", ch.shot_w}});
  }
  return {{"method", to_string(cal.method)},
          {"solid_angle_sr", cal.solid_angle_sr},
          {"reference_reflectance", cal.reference_reflectance},
          {"reference_cos_theta_o", cal.reference_cos_theta_o},
          {"dark_drift_rel", cal.dark_drift_rel},
          {"channels", channels}};
}

namespace {

double number(const nlohmann::json& j, const char* key, const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number() || !std::isfinite(it->get<double>()))
    throw Error(where + ": '" + key + "' is missing or not a finite number");
  return it->get<double>();
}

// A key the reader does not know is refused: a misspelt key would otherwise read as its default.
void refuse_unknown_keys(const nlohmann::json& j, std::initializer_list<std::string_view> known,
                         const std::string& where) {
  for (const auto& item : j.items())
    if (std::find(known.begin(), known.end(), item.key()) == known.end())
      throw Error(where + ": unknown key \"" + item.key() + "\"");
}

}  // namespace

Calibration calibration_from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) throw Error(source + ": calibration is not a JSON object");
  Calibration cal;
  if (!j.contains("method") || !j["method"].is_string())
    throw Error(source + ": 'method' is missing");
  refuse_unknown_keys(j,
                      {"method", "solid_angle_sr", "reference_reflectance", "reference_cos_theta_o",
                       "dark_drift_rel", "channels"},
                      source);
  try {
    cal.method = parse_calibration_method(j["method"].get<std::string>());
  } catch (const Error& e) {
    throw Error(source + ": " + e.what());
  }
  cal.solid_angle_sr = number(j, "solid_angle_sr", source);
  cal.reference_reflectance = number(j, "reference_reflectance", source);
  cal.reference_cos_theta_o = number(j, "reference_cos_theta_o", source);
  cal.dark_drift_rel = number(j, "dark_drift_rel", source);
  if (!j.contains("channels") || !j["channels"].is_array() || j["channels"].empty())
    throw Error(source + ": 'channels' is missing or empty");
  for (std::size_t c = 0; c < j["channels"].size(); ++c) {
    const auto& jc = j["channels"][c];
    const std::string where = source + ": channel " + std::to_string(c);
    if (!jc.is_object() || !jc.contains("darks") || !jc["darks"].is_array())
      throw Error(where + ": 'darks' is missing");
    refuse_unknown_keys(
        jc, {"darks", "reference_range_w", "reference_w", "reference_variance_w2", "shot_w"},
        where);
    ChannelCalibration ch;
    for (const auto& jd : jc["darks"]) {
      if (!jd.is_object()) throw Error(where + ": a dark level is not an object");
      refuse_unknown_keys(jd, {"range_w", "mean_w", "read_sigma_w", "readings"},
                          where + ": a dark level");
      DarkLevel d;
      d.range_w = number(jd, "range_w", where);
      d.mean_w = number(jd, "mean_w", where);
      d.read_sigma_w = number(jd, "read_sigma_w", where);
      d.readings = static_cast<int>(number(jd, "readings", where));
      if (!(d.range_w > 0) || d.read_sigma_w < 0 || d.readings < 0)
        throw Error(where + ": a dark level has a non-positive range or negative noise");
      ch.darks.push_back(d);
    }
    ch.reference_range_w = number(jc, "reference_range_w", where);
    ch.reference_w = number(jc, "reference_w", where);
    ch.reference_variance_w2 = number(jc, "reference_variance_w2", where);
    ch.shot_w = number(jc, "shot_w", where);
    cal.channels.push_back(std::move(ch));
  }
  return cal;
}

Calibration read_calibration(const std::filesystem::path& path) {
  return calibration_from_json(read_json_file(path, "calibration"), path.string());
}

}  // namespace gonio::acquisition
