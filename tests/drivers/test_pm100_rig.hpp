// Shared pieces of the power-meter tests: a Lambertian sample whose f_r = rho / pi gives readings
// that can be computed by hand, and a small rig (virtual clock, optical bench with a settable
// geometry, simulated meter) to put on a SimulatedBus or under umockdev.
#pragma once

#include <memory>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/sim/optical_bench.hpp"
#include "gonio/sim/pm100_device.hpp"
#include "gonio/sim/virtual_clock.hpp"

namespace gonio::test {

// f_r = albedo[c] / pi above the horizon.
class LambertBrdf final : public Brdf {
 public:
  LambertBrdf(std::vector<double> albedo, std::vector<Channel> channels)
      : albedo_(std::move(albedo)), channels_(std::move(channels)) {}
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    for (std::size_t c = 0; c < fr.size(); ++c)
      fr[c] = (wi.z() > 0 && wo.z() > 0) ? albedo_[c] / kPi : 0.0;
  }
  std::string name() const override { return "lambert"; }

 private:
  std::vector<double> albedo_;
  std::vector<Channel> channels_;
};

struct MeterRig {
  std::shared_ptr<sim::VirtualClock> clock = std::make_shared<sim::VirtualClock>();
  std::shared_ptr<DirectionPair> geometry =
      std::make_shared<DirectionPair>(DirectionPair{deg_to_rad(30), 0, deg_to_rad(40), kPi});
  std::shared_ptr<sim::OpticalBench> bench;
  std::shared_ptr<sim::SimulatedPm100> meter;

  explicit MeterRig(sim::Pm100SimConfig config = {}, sim::OpticalBenchConfig optics = {},
                    BrdfPtr sample = nullptr) {
    if (!sample)
      sample = std::make_shared<LambertBrdf>(
          std::vector<double>{0.8, 0.5, 0.2},
          std::vector<Channel>{{"R", 630.0}, {"G", 532.0}, {"B", 465.0}});
    auto g = geometry;
    bench = std::make_shared<sim::OpticalBench>(optics, sample, [g] { return *g; });
    meter = std::make_shared<sim::SimulatedPm100>(config, bench, clock);
  }
  void set_geometry(double theta_i_deg, double phi_i_deg, double theta_o_deg, double phi_o_deg) {
    *geometry = {deg_to_rad(theta_i_deg), deg_to_rad(phi_i_deg), deg_to_rad(theta_o_deg),
                 deg_to_rad(phi_o_deg)};
  }
};

inline sim::Pm100SimConfig meter_config(const std::string& serial, int channels = 1) {
  sim::Pm100SimConfig c;
  c.identity.serial = serial;
  c.channels = channels;
  return c;
}

}  // namespace gonio::test
