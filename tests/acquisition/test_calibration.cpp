// Radiometric calibration against hand-computed values: the aperture solid angle, f_r and its
// sigma for both methods, and the measuring procedure on a scripted meter (the reference it asks
// the fixture for, and stop requests).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <optional>

#include "gonio/acquisition/calibration.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/geometry.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

TEST(Calibration, ApertureSolidAngleHandValue) {
  // r = 2.5 mm at R = 250 mm: 2 pi (1 - 250 / sqrt(250^2 + 2.5^2)), worked out with 50-digit
  // decimal arithmetic to 3.14135705377401018503e-4 sr (the naive double formula loses about 12
  // digits to cancellation here); the small-angle value pi r^2 / R^2 is 3.14159e-4.
  EXPECT_NEAR(aperture_solid_angle(2.5, 250), 3.14135705377401018503e-4, 1e-19);
  EXPECT_LT(aperture_solid_angle(2.5, 250), kPi * 2.5 * 2.5 / (250.0 * 250.0));
  // A hemisphere-sized aperture: r = R gives 2 pi (1 - 1 / sqrt 2).
  EXPECT_NEAR(aperture_solid_angle(1, 1), 2 * kPi * (1 - 1 / std::sqrt(2.0)), 1e-15);
  // Tiny apertures do not lose precision to cancellation: relative agreement with pi r^2 / R^2.
  EXPECT_NEAR(aperture_solid_angle(1e-6, 1) / (kPi * 1e-12), 1.0, 1e-12);
  EXPECT_THROW(aperture_solid_angle(0, 1), Error);
  EXPECT_THROW(aperture_solid_angle(1, -1), Error);
}

Calibration hand_calibration(CalibrationMethod method) {
  Calibration cal;
  cal.method = method;
  cal.solid_angle_sr = 1e-3;
  cal.reference_reflectance = 0.99;
  cal.reference_cos_theta_o = 1.0;
  cal.dark_drift_rel = 1e-3;
  ChannelCalibration ch;
  ch.darks = {{1e-6, 1e-9, 1e-10, 10}, {1e-3, 5e-8, 1e-7, 10}};
  ch.reference_range_w = 1e-3;
  ch.reference_w = method == CalibrationMethod::Absolute ? 1e-3 : 2e-6;
  ch.reference_variance_w2 = 1e-14;
  ch.shot_w = 1e-12;
  cal.channels = {ch};
  return cal;
}

TEST(Calibration, AbsoluteMethodHandValues) {
  const Calibration cal = hand_calibration(CalibrationMethod::Absolute);
  // V_s - V_d = 1e-7 W on the 1 uW range, V_i - V_d = 1e-3 W, Omega 1e-3 sr, cos theta_o 0.5:
  // f_r = 1e-7 / (1e-3 * 1e-3 * 0.5) = 0.2 / sr.
  const CalibratedValue v = calibrate(cal, 0, 1e-7 + 1e-9, 1e-6, 0.5);
  EXPECT_NEAR(v.fr, 0.2, 1e-12);
  // Reading variance: shot 1e-12 * 1e-7 + read 1e-20 + drift (1e-3 * 1e-6)^2 = 1.11e-18 W^2;
  // with K = 1 / (Omega cos) = 2000: sigma = sqrt(4e6 * 1.11e-18) / 1e-3 = 2.107130750570547e-3.
  EXPECT_NEAR(v.sigma, 2.107130750570547e-3, 1e-15);
  // Common to the samples: the dark mean, read 1e-20 / 10, and the reference mean 1e-14:
  // sqrt(4e6 * 1e-21 + 0.2^2 * 1e-14) / 1e-3 = 6.633249580710799e-5.
  EXPECT_NEAR(v.systematic, 6.633249580710799e-5, 1e-17);
  // The dark of the range used is subtracted: the same signal on the 1 mW range.
  const CalibratedValue w = calibrate(cal, 0, 1e-7 + 5e-8, 1e-3, 0.5);
  EXPECT_NEAR(w.fr, 0.2, 1e-12);
  EXPECT_GT(w.sigma, v.sigma);  // read noise and drift of a larger range
  // A reading at the dark level gives zero with a sigma from the noise floor alone.
  const CalibratedValue z = calibrate(cal, 0, 1e-9, 1e-6, 1.0);
  EXPECT_NEAR(z.fr, 0.0, 1e-15);
  EXPECT_NEAR(z.sigma, std::sqrt(1e-20 + 1e-18) / (1e-3 * 1e-3), 1e-12);
  EXPECT_NEAR(z.systematic, std::sqrt(1e-21) / (1e-3 * 1e-3), 1e-12);
}

TEST(Calibration, RelativeMethodHandValues) {
  const Calibration cal = hand_calibration(CalibrationMethod::Relative);
  // f_s = (rho / pi) (V_s - V_d) / (V_ref - V_d) cos_ref / cos_o
  //     = 0.99 / pi * 1e-7 / 2e-6 * 1 / 0.5 = 0.03151267873219527.
  const CalibratedValue v = calibrate(cal, 0, 1e-7 + 1e-9, 1e-6, 0.5);
  EXPECT_NEAR(v.fr, 0.03151267873219527, 1e-15);
  const double k = 0.99 / kPi * 2.0;
  const double var = k * k * 1.11e-18 / 4e-12;
  EXPECT_NEAR(v.sigma, std::sqrt(var), 1e-12 * std::sqrt(var));
  const double sys = k * k * 1e-21 / 4e-12 + v.fr * v.fr * 1e-14 / 4e-12;
  EXPECT_NEAR(v.systematic, std::sqrt(sys), 1e-12 * std::sqrt(sys));
}

TEST(Calibration, RejectsImpossibleInputs) {
  const Calibration cal = hand_calibration(CalibrationMethod::Absolute);
  EXPECT_THROW(calibrate(cal, 1, 1e-7, 1e-6, 0.5), Error);  // no such channel
  EXPECT_THROW(calibrate(cal, 0, 1e-7, 1e-6, 0.0), Error);  // detector on the horizon
  EXPECT_THROW(calibrate(cal, 0, 1e-7, 1e-8, 0.5), Error);  // no dark for that range
}

TEST(Calibration, JsonRoundTripIsExact) {
  const Calibration cal = hand_calibration(CalibrationMethod::Relative);
  const Calibration back = calibration_from_json(nlohmann::json::parse(to_json(cal).dump()), "t");
  EXPECT_EQ(to_json(back), to_json(cal));
  const CalibratedValue a = calibrate(cal, 0, 3.3e-7, 1e-6, 0.7);
  const CalibratedValue b = calibrate(back, 0, 3.3e-7, 1e-6, 0.7);
  EXPECT_EQ(a.fr, b.fr);
  EXPECT_EQ(a.sigma, b.sigma);
  nlohmann::json bad = to_json(cal);
  bad["channels"][0]["darks"][0]["range_w"] = -1;
  EXPECT_THROW(calibration_from_json(bad, "bad.json"), Error);
  bad = to_json(cal);
  bad.erase("solid_angle_sr");
  try {
    calibration_from_json(bad, "bad.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("solid_angle_sr"), std::string::npos);
  }
}

// A scripted meter: decade ranges 1e-7..1e-5 W, readings alternate +/- a fixed deviation around a
// level that depends on the shutter and the target.
class ScriptedMeter final : public Radiometer {
 public:
  bool shutter_open = true;
  bool reference = false;
  RadiometerInfo info() override { return {}; }
  int channel_count() const override { return 1; }
  void set_wavelength(int, double) override {}
  void set_averaging(int, int) override {}
  void set_range(int, double w) override {
    const double ranges[] = {1e-7, 1e-6, 1e-5};
    range_ = ranges[2];
    for (double r : ranges)
      if (r >= w * (1 - 1e-9)) {
        range_ = r;
        break;
      }
  }
  void set_auto_range(int, bool on) override { auto_ = on; }
  double range(int) override { return range_; }
  void zero(int) override {}
  double read_power(int) override {
    const double level = shutter_open && reference ? 5e-6 : 0.0;
    if (auto_) set_range(0, level);
    const double dark = range_ * 1e-3;  // each range has its own offset
    if (level + dark > 1.1 * range_)
      throw drivers::DeviceError(DeviceError::Kind::OverRange, "scripted: channel 1 saturated");
    const double dev = shutter_open && reference ? 1e-8 : 1e-10;
    return level + dark + ((n_++ % 2) ? dev : -dev);
  }
  void reopen() override {}
  std::string serial() const override { return "scripted"; }

 private:
  double range_ = 1e-7;
  bool auto_ = false;
  int n_ = 0;
};

class ScriptedFixture final : public CalibrationFixture {
 public:
  explicit ScriptedFixture(ScriptedMeter& m) : m_(m) {}
  void set_shutter(bool open) override { m_.shutter_open = open; }
  void set_target(Target t) override { m_.reference = t == Target::Reference; }

 private:
  ScriptedMeter& m_;
};

TEST(Calibration, ProcedureOnAScriptedMeter) {
  ScriptedMeter meter;
  ScriptedFixture fixture(meter);
  CalibrationOptions opts;
  opts.ranges_w = {1e-7, 1e-6, 1e-5, 1e-4};  // 1e-4 maps onto the 1e-5 range again
  opts.dark_readings = 4;
  opts.reference_readings = 20;
  opts.solid_angle_sr = 2e-4;
  const Calibration cal = measure_calibration(meter, 1, fixture, opts);
  ASSERT_EQ(cal.channels.size(), 1u);
  const auto& ch = cal.channels[0];
  ASSERT_EQ(ch.darks.size(), 3u) << to_json(cal).dump();
  for (std::size_t i = 0; i < 3; ++i) {
    const double range = 1e-7 * std::pow(10.0, static_cast<double>(i));
    EXPECT_NEAR(ch.darks[i].range_w, range, range * 1e-12);
    EXPECT_NEAR(ch.darks[i].mean_w, range * 1e-3, 1e-22);
    // +/- 1e-10 alternating over 4 readings: sample sigma 1e-10 sqrt(4 / 3).
    EXPECT_NEAR(ch.darks[i].read_sigma_w, 1e-10 * std::sqrt(4.0 / 3.0), 1e-22);
  }
  // Reference: 5e-6 on the 1e-5 range (the 1e-6 one saturates), dark 1e-8 removed.
  EXPECT_NEAR(ch.reference_range_w, 1e-5, 1e-17);
  EXPECT_NEAR(ch.reference_w, 5e-6, 1e-20);
  // Spread 1e-8 over 20 readings: variance 20e-16 / 19; of the mean / 20; plus the dark mean's.
  const double var1 = 20e-16 / 19;
  const double dark_var = (4.0 / 3.0) * 1e-20;
  EXPECT_NEAR(ch.reference_variance_w2, var1 / 20 + dark_var / 4, 1e-28);
  // The excess over the read noise is resolved (above twice its standard error): shot noise.
  EXPECT_NEAR(ch.shot_w, (var1 - dark_var) / 5e-6, 1e-20);
  EXPECT_TRUE(meter.shutter_open);
  EXPECT_FALSE(meter.reference);

  // Too few reference readings to resolve the excess: no shot term is claimed.
  opts.reference_readings = 6;
  EXPECT_EQ(measure_calibration(meter, 1, fixture, opts).channels[0].shot_w, 0.0);
  // A known coefficient is used as given.
  opts.shot_w = 3e-14;
  EXPECT_EQ(measure_calibration(meter, 1, fixture, opts).channels[0].shot_w, 3e-14);
}

// Records what the procedure asks of the fixture.
class RecordingFixture final : public CalibrationFixture {
 public:
  explicit RecordingFixture(ScriptedMeter& m) : m_(m) {}
  void set_shutter(bool open) override { m_.shutter_open = open; }
  void set_target(Target t) override {
    m_.reference = t == Target::Reference;
    if (m_.reference) reference_method_at_target = selected_method;
  }
  void select_reference(CalibrationMethod method, double reflectance) override {
    selected_method = method;
    selected_reflectance = reflectance;
    ++selections;
  }
  std::optional<CalibrationMethod> selected_method, reference_method_at_target;
  double selected_reflectance = 0;
  int selections = 0;

 private:
  ScriptedMeter& m_;
};

TEST(Calibration, ProcedureSelectsTheReferenceOfItsMethodBeforeUsingIt) {
  for (const CalibrationMethod method :
       {CalibrationMethod::Absolute, CalibrationMethod::Relative}) {
    ScriptedMeter meter;
    RecordingFixture fixture(meter);
    CalibrationOptions opts;
    opts.method = method;
    opts.ranges_w = {1e-7, 1e-6, 1e-5};
    opts.dark_readings = 4;
    opts.reference_readings = 4;
    opts.solid_angle_sr = 2e-4;
    opts.reference_reflectance = 0.5;
    const Calibration cal = measure_calibration(meter, 1, fixture, opts);
    EXPECT_EQ(cal.method, method);
    EXPECT_EQ(fixture.selections, 1);
    EXPECT_EQ(fixture.reference_method_at_target, method);
    EXPECT_EQ(fixture.selected_reflectance, 0.5);
  }
}

TEST(Calibration, RelativeMethodRefusesAReflectanceOutsideZeroToOne) {
  for (const double bad : {0.0, -0.5, 1.01, std::nan(""), HUGE_VAL}) {
    ScriptedMeter meter;
    RecordingFixture fixture(meter);
    CalibrationOptions opts;
    opts.method = CalibrationMethod::Relative;
    opts.reference_reflectance = bad;
    int readings = 0;
    opts.before_reading = [&](std::uint64_t) { ++readings; };
    EXPECT_THROW(measure_calibration(meter, 1, fixture, opts), Error) << bad;
    EXPECT_EQ(readings, 0) << bad;
  }
}

// Three ranges, 4 dark and 20 reference readings: a procedure short enough to count through.
CalibrationOptions small_procedure() {
  CalibrationOptions opts;
  opts.ranges_w = {1e-7, 1e-6, 1e-5};
  opts.dark_readings = 4;
  opts.reference_readings = 20;
  opts.solid_angle_sr = 2e-4;
  return opts;
}

TEST(Calibration, StopRequestEndsTheProcedureAtTheNextReading) {
  // Stop requested after reading 5 (darks) and after reading 3 * 4 + 3 (reference phase).
  for (const std::uint64_t stop_after : {std::uint64_t{5}, std::uint64_t{15}}) {
    ScriptedMeter meter;
    RecordingFixture fixture(meter);
    CalibrationOptions opts = small_procedure();
    std::uint64_t readings = 0;
    opts.before_reading = [&](std::uint64_t) { ++readings; };
    opts.stop_requested = [&] { return readings >= stop_after; };
    try {
      (void)measure_calibration(meter, 1, fixture, opts);
      ADD_FAILURE() << "no CalibrationInterrupted after " << stop_after;
    } catch (const CalibrationInterrupted& e) {
      EXPECT_NE(std::string(e.what()).find("calibration interrupted"), std::string::npos);
      EXPECT_NE(std::string(e.what()).find(stop_after < 12 ? "dark" : "reference"),
                std::string::npos)
          << e.what();
    }
    EXPECT_EQ(readings, stop_after);
  }
  // Without a request, the same procedure runs to the end.
  ScriptedMeter meter;
  RecordingFixture fixture(meter);
  CalibrationOptions opts = small_procedure();
  opts.stop_requested = [] { return false; };
  EXPECT_EQ(measure_calibration(meter, 1, fixture, opts).channels.size(), 1u);
}

}  // namespace
}  // namespace gonio
