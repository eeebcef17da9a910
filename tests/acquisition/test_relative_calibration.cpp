// The two calibration methods on the simulated rig: the relative method (a diffuse reference of
// known reflectance) must give the same f_r as the absolute one (the incident beam) for the same
// plan and seed; the simulated bench presents the reference the procedure selects.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/plan.hpp"
#include "session_test_rig.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;

struct Acquired {
  SampleSet samples;
  Calibration calibration;
};

Acquired acquire(const std::string& name, CalibrationMethod method, double reflectance,
                 double noise) {
  const fs::path dir = test::scratch_dir("relcal", name);
  const Rig rig = default_sim_rig();
  RigDevices dev = test::sim_devices(rig, 21, {}, noise);
  SessionOptions o;
  o.dir = dir;
  o.device_uri = "sim:seed=21";
  o.calibration.method = method;
  o.calibration.reference_reflectance = reflectance;
  const SessionResult r = run_session(make_plan("random:30", 5), rig, dev, o);
  EXPECT_EQ(r.outcome, SessionOutcome::Complete) << r.message;
  Acquired a{pack_session(dir), read_calibration(SessionPaths{dir}.calibration())};
  fs::remove_all(dir);
  return a;
}

// Largest |relative - absolute| / absolute over the samples of channel 0.
double largest_relative_difference(const SampleSet& absolute, const SampleSet& relative) {
  EXPECT_EQ(absolute.size(), relative.size());
  double worst = 0;
  for (std::size_t i = 0; i < std::min(absolute.size(), relative.size()); ++i) {
    const double a = absolute.value(0)[i], r = relative.value(0)[i];
    EXPECT_GT(a, 0.0) << i;
    worst = std::max(worst, std::abs(r - a) / a);
  }
  return worst;
}

TEST(RelativeCalibration, NoiselessAgreesWithAbsolute) {
  const Acquired abs = acquire("abs0", CalibrationMethod::Absolute, 0.99, 0.0);
  const Acquired rel = acquire("rel0", CalibrationMethod::Relative, 0.99, 0.0);
  ASSERT_GT(abs.samples.size(), 15u);
  EXPECT_EQ(rel.calibration.method, CalibrationMethod::Relative);
  // The diffuse reference reflects rho / pi of the beam into the detector's solid angle: far
  // less than the beam itself, so the reference readings differ by orders of magnitude.
  EXPECT_LT(rel.calibration.channels[0].reference_w,
            1e-2 * abs.calibration.channels[0].reference_w);
  // Noiseless: equal to the meter's number formatting.
  EXPECT_LT(largest_relative_difference(abs.samples, rel.samples), 1e-4);
}

TEST(RelativeCalibration, NoisyAgreesWithAbsoluteWithinAFewPercent) {
  const Acquired abs = acquire("abs1", CalibrationMethod::Absolute, 0.99, 1.0);
  const Acquired rel = acquire("rel1", CalibrationMethod::Relative, 0.99, 1.0);
  ASSERT_GT(abs.samples.size(), 15u);
  EXPECT_LT(largest_relative_difference(abs.samples, rel.samples), 0.03);
}

TEST(RelativeCalibration, DeclaredReflectanceScalesTheReference) {
  // A reference of half the reflectance reads half as much; f_r is unchanged because the
  // calibration uses the declared value.
  const Acquired full = acquire("full", CalibrationMethod::Relative, 0.99, 0.0);
  const Acquired half = acquire("half", CalibrationMethod::Relative, 0.495, 0.0);
  EXPECT_NEAR(half.calibration.channels[0].reference_w / full.calibration.channels[0].reference_w,
              0.5, 1e-4);
  EXPECT_LT(largest_relative_difference(full.samples, half.samples), 1e-4);
}

TEST(RelativeCalibration, RejectsAReflectanceOutsideZeroToOne) {
  const Rig rig = default_sim_rig();
  for (const double bad : {-1.0, 0.0, 1.5, std::nan("")}) {
    const fs::path dir = test::scratch_dir("relcal", "bad");
    RigDevices dev = test::sim_devices(rig, 21, {}, 0.0);
    SessionOptions o = test::short_session_options(dir, "sim");
    o.calibration.method = CalibrationMethod::Relative;
    o.calibration.reference_reflectance = bad;
    EXPECT_THROW(run_session(make_plan("random:3", 5), rig, dev, o), Error) << bad;
    EXPECT_FALSE(fs::exists(SessionPaths{dir}.calibration())) << bad;
    fs::remove_all(dir);
  }
}

}  // namespace
}  // namespace gonio
