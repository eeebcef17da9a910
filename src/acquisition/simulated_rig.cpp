// The simulated gonioreflectometer (simulated_rig.hpp): simulated APT controllers and a simulated
// PM100 meter with its optical bench on an in-process USB bus, opened through the real protocol
// stack, the rig-level faults translated into each device's fault plan, and the built-in
// ground-truth materials.
#include "gonio/acquisition/simulated_rig.hpp"

#include <array>
#include <cmath>
#include <filesystem>

#include "gonio/acquisition/kinematics.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/random.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/drivers/pm100.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/faults.hpp"
#include "gonio/sim/optical_bench.hpp"
#include "gonio/sim/pm100_device.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"
#include "gonio/store/material_file.hpp"

namespace gonio::acquisition {

using sim::FaultPlan;
using sim::OpticalBench;
using sim::OpticalBenchConfig;
using sim::Pm100SimConfig;
using sim::Pm100SimFaults;
using sim::ReplyFault;
using sim::SimAptConfig;
using sim::SimAptController;
using sim::SimulatedBus;
using sim::SimulatedPm100;
using sim::VirtualClock;

namespace {

using json = nlohmann::json;

json builtin_material_json(const std::string& name) {
  const json channels = json::array({{{"name", "R"}, {"wavelength_nm", 630}},
                                     {{"name", "G"}, {"wavelength_nm", 532}},
                                     {{"name", "B"}, {"wavelength_nm", 465}}});
  json params;
  if (name == "plastic")
    params = {{"ka", {0.0, 0.0, 0.0}},
              {"kd", {0.55, 0.45, 0.35}},
              {"ks", {0.25, 0.25, 0.25}},
              {"ns", 60.0}};
  else if (name == "glossy")
    params = {{"ka", {0.0, 0.0, 0.0}},
              {"kd", {0.08, 0.08, 0.08}},
              {"ks", {0.6, 0.6, 0.6}},
              {"ns", 300.0}};
  else if (name == "matte")
    params = {
        {"ka", {0.0, 0.0, 0.0}}, {"kd", {0.8, 0.8, 0.8}}, {"ks", {0.0, 0.0, 0.0}}, {"ns", 1.0}};
  else
    return nullptr;
  return {{"model", "phong"}, {"variant", "classic"}, {"channels", channels}, {"params", params}};
}

// What the detector sees during the reference readings of the absolute method: the whole
// incident beam. As a "BRDF" at the reference geometry that is 1 / (Omega_d cos theta_o), so the
// bench's P_i f_r cos theta_o Omega_d is exactly P_i.
class DirectBeam final : public Brdf {
 public:
  DirectBeam(std::vector<Channel> channels, double solid_angle)
      : channels_(std::move(channels)), solid_angle_(solid_angle) {}
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3&, const Vec3& wo, std::span<double> fr) const override {
    const double v = wo.z() > 0 ? 1.0 / (solid_angle_ * wo.z()) : 0.0;
    for (double& x : fr) x = v;
  }
  std::string name() const override { return "direct beam"; }

 private:
  std::vector<Channel> channels_;
  double solid_angle_;
};

// A diffuse reference of reflectance rho (relative method): f_r = rho / pi.
class DiffuseReference final : public Brdf {
 public:
  DiffuseReference(std::vector<Channel> channels, double rho)
      : channels_(std::move(channels)), rho_(rho) {}
  const std::vector<Channel>& channels() const override { return channels_; }
  void eval(const Vec3& wi, const Vec3& wo, std::span<double> fr) const override {
    const double v = wi.z() > 0 && wo.z() > 0 ? rho_ / kPi : 0.0;
    for (double& x : fr) x = v;
  }
  std::string name() const override { return "diffuse reference"; }

 private:
  std::vector<Channel> channels_;
  double rho_;
};

// The bench's shutter and target, as the calibration procedure drives them. The reference is
// the one the procedure selects: the direct beam (absolute method, also when nothing was
// selected) or a diffuse reference of the declared reflectance (relative method).
class SimFixture final : public CalibrationFixture {
 public:
  SimFixture(std::shared_ptr<sim::OpticalBench> bench, BrdfPtr sample,
             double detector_solid_angle_sr)
      : bench_(std::move(bench)),
        sample_(std::move(sample)),
        solid_angle_sr_(detector_solid_angle_sr),
        reference_(std::make_shared<DirectBeam>(sample_->channels(), solid_angle_sr_)) {}
  void set_shutter(bool open) override { bench_->set_shutter_open(open); }
  void set_target(Target t) override {
    bench_->set_sample(t == Target::Reference ? reference_ : sample_);
  }
  void select_reference(CalibrationMethod method, double reflectance) override {
    if (method == CalibrationMethod::Absolute) {
      reference_ = std::make_shared<DirectBeam>(sample_->channels(), solid_angle_sr_);
      return;
    }
    if (!(reflectance > 0 && reflectance <= 1))
      throw Error("simulated rig: the diffuse reference's reflectance must be in (0, 1] (got " +
                  std::to_string(reflectance) + ")");
    reference_ = std::make_shared<DiffuseReference>(sample_->channels(), reflectance);
  }

 private:
  std::shared_ptr<sim::OpticalBench> bench_;
  BrdfPtr sample_;
  double solid_angle_sr_;
  BrdfPtr reference_;
};

// Decorates the simulated meter: after it dropped off the bus, the next transfer (from the
// transport the host reopened) plugs it back in, as a cable re-seated by hand would.
class ReconnectingMeter final : public drivers::UsbDeviceModel {
 public:
  explicit ReconnectingMeter(std::shared_ptr<sim::SimulatedPm100> inner)
      : inner_(std::move(inner)) {}
  drivers::UsbIdentity identity() const override { return inner_->identity(); }
  drivers::UsbEndpoints endpoints() const override { return inner_->endpoints(); }
  std::optional<std::size_t> control(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                                     std::uint16_t index, std::span<std::uint8_t> data) override {
    revive();
    return guard([&] { return inner_->control(type, request, value, index, data); });
  }
  void bulk_out(std::uint8_t ep, std::span<const std::uint8_t> data) override {
    revive();
    guard([&] {
      inner_->bulk_out(ep, data);
      return 0;
    });
  }
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t ep, std::size_t max) override {
    revive();
    return guard([&] { return inner_->bulk_in(ep, max); });
  }

 private:
  void revive() {
    if (dropped_) {
      dropped_ = false;
      // Only a single disconnect is planned: do not drop again at the same transfer count.
      sim::Pm100SimFaults none;
      inner_->set_faults(none);
      inner_->reconnect();
    }
  }
  template <class F>
  auto guard(F&& f) -> decltype(f()) {
    try {
      return f();
    } catch (const drivers::DeviceError& e) {
      if (e.kind() == drivers::DeviceError::Kind::Disconnected) dropped_ = true;
      throw;
    }
  }
  std::shared_ptr<sim::SimulatedPm100> inner_;
  bool dropped_ = false;
};

// Which simulated noise the URI's noise scale gives (1 = a typical silicon power sensor).
void apply_noise(sim::Pm100SimConfig& cfg, double scale) {
  cfg.dark_offset_w = 2e-11;
  cfg.shot_noise_w = 2e-14 * scale;
  cfg.read_noise_rel = 2e-4 * scale;
}

}  // namespace

std::vector<std::string> builtin_material_names() {
  return {"plastic", "glossy", "matte"};
}

BrdfPtr load_sim_material(const std::string& name_or_path) {
  const json builtin = builtin_material_json(name_or_path);
  if (!builtin.is_null())
    return make_brdf(parse_material(builtin, "built-in material " + name_or_path));
  std::error_code ec;
  if (!std::filesystem::exists(name_or_path, ec))
    throw InvalidOption("material", "'" + name_or_path +
                                        "' is neither a built-in material (plastic, glossy, "
                                        "matte) nor a file");
  // A material JSON (analytic model), or a measured MERL .binary / store file (tabulated).
  return store::open_material(name_or_path);
}

namespace {

// Everything the simulated rig consists of, kept alive by the devices opened on it.
struct SimulatedRigParts {
  std::shared_ptr<drivers::Clock> clock;
  std::shared_ptr<sim::SimulatedBus> bus;
  std::array<std::shared_ptr<sim::SimAptController>, kAxisCount> controllers;
  std::shared_ptr<sim::OpticalBench> bench;
  std::shared_ptr<sim::SimulatedPm100> meter;
};

// Reply numbers to lose: one in `every`, at a seed-dependent offset within each block.
std::vector<std::uint64_t> dropped_replies(std::uint64_t every, std::uint64_t seed,
                                           std::uint64_t stream) {
  std::vector<std::uint64_t> at;
  const CounterRng rng(seed, stream);
  // Enough for long sessions; bounded so the lists stay small.
  constexpr std::uint64_t kMaxDrops = 4000;
  for (std::uint64_t block = 0; block < kMaxDrops; ++block)
    at.push_back(block * every + 1 + rng.bits(block) % every);
  return at;
}

class SimulatedRigHooks {
 public:
  SimulatedRigHooks(std::shared_ptr<SimulatedRigParts> parts, int stall_axis,
                    std::uint64_t stall_from)
      : parts_(std::move(parts)), stall_axis_(stall_axis), stall_from_(stall_from) {}
  void before_reading(std::uint64_t sample, std::uint64_t) {
    if (stall_axis_ < 0 || stalled_ || sample == kCalibrationSample || sample < stall_from_) return;
    sim::FaultPlan plan;
    plan.stalled = true;
    parts_->controllers[static_cast<std::size_t>(stall_axis_)]->set_faults(plan);
    stalled_ = true;
  }

 private:
  std::shared_ptr<SimulatedRigParts> parts_;
  int stall_axis_;
  std::uint64_t stall_from_;
  bool stalled_ = false;
};

}  // namespace

void SimulationConfig::validate() const {
  if (!material) throw Error("simulated rig: no material");
  if (!(noise >= 0) || !std::isfinite(noise))
    throw InvalidOption("noise", "must be a finite number >= 0, got " + std::to_string(noise));
}

RigDevices make_simulated_rig(const Rig& rig, const SimulationConfig& config) {
  config.validate();
  if (rig.axes.size() != static_cast<std::size_t>(kAxisCount))
    throw Error("simulated rig: the rig needs 4 axes");
  auto parts = std::make_shared<SimulatedRigParts>();
  parts->clock = config.realtime ? drivers::system_clock() : std::make_shared<sim::VirtualClock>();
  parts->bus = std::make_shared<sim::SimulatedBus>(parts->clock);
  const SimFaults& faults = config.faults;
  const int limit_axis =
      faults.limit_axis.empty() ? -1 : static_cast<int>(parse_axis(faults.limit_axis));
  const int stall_axis =
      faults.stall_axis.empty() ? -1 : static_cast<int>(parse_axis(faults.stall_axis));

  // One simulated K10CR1-like controller per axis.
  for (int i = 0; i < kAxisCount; ++i) {
    const AxisConfig& a = rig.axes[static_cast<std::size_t>(i)];
    sim::SimAptConfig c;
    c.serial = a.serial;
    c.stage_model = a.stage_model;
    c.counts_per_degree = a.counts_per_degree;
    c.max_velocity_deg_s = a.max_velocity_deg_s;
    c.acceleration_deg_s2 = a.acceleration_deg_s2;
    c.home_velocity_deg_s = a.max_velocity_deg_s;
    c.backlash_deg = a.backlash_deg;
    const auto stream = static_cast<std::uint64_t>(i);
    if (faults.timeout_every)
      c.faults.drop_reply_at = dropped_replies(faults.timeout_every, config.seed, 100 + stream);
    if (faults.corrupt_every)
      c.faults.corrupt_reply_at = dropped_replies(faults.corrupt_every, config.seed, 200 + stream);
    if (faults.truncate_every)
      c.faults.truncate_reply_at =
          dropped_replies(faults.truncate_every, config.seed, 300 + stream);
    if (faults.disconnect_after && static_cast<Axis>(i) == Axis::Omega)
      c.faults.disconnect_at_transfer = faults.disconnect_after;
    if (i == limit_axis) c.faults.limit_at_deg = faults.limit_deg + a.home_offset_deg;
    auto controller = std::make_shared<sim::SimAptController>(c, parts->clock);
    parts->controllers[static_cast<std::size_t>(i)] = controller;
    parts->bus->add(controller);
  }

  // The bench sees the geometry of the encoders (the stages' real output positions).
  const double omega_d =
      aperture_solid_angle(rig.detector.aperture_radius_mm, rig.detector.distance_mm);
  sim::OpticalBenchConfig bench_cfg;
  bench_cfg.source_power_w = {rig.source.beam_power_w};
  bench_cfg.detector_solid_angle_sr = omega_d;
  bench_cfg.stray_fraction = config.stray_fraction;
  std::weak_ptr<SimulatedRigParts> weak = parts;
  std::array<double, kAxisCount> offsets{};
  for (int i = 0; i < kAxisCount; ++i)
    offsets[static_cast<std::size_t>(i)] = rig.axes[static_cast<std::size_t>(i)].home_offset_deg;
  parts->bench = std::make_shared<sim::OpticalBench>(bench_cfg, config.material, [weak, offsets] {
    const auto p = weak.lock();
    AxisAngles a;
    if (p)
      for (int i = 0; i < kAxisCount; ++i)
        a[static_cast<Axis>(i)] = p->controllers[static_cast<std::size_t>(i)]->output_deg() -
                                  offsets[static_cast<std::size_t>(i)];
    return forward_kinematics(a);
  });

  sim::Pm100SimConfig meter_cfg;
  meter_cfg.identity.serial = rig.radiometer.serial;
  meter_cfg.channels = static_cast<int>(rig.radiometer.channels.size());
  const int averaging = std::max(1, rig.radiometer.averaging);
  // integration_s is one sample of the meter's average: a reading takes integration_s x averaging
  // (the time model of docs/kinematics.md).
  meter_cfg.sample_time = std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::duration<double>(rig.radiometer.integration_s));
  apply_noise(meter_cfg, config.noise);
  meter_cfg.dark_drift_w_per_s = config.dark_drift_w_per_s;
  meter_cfg.seed = config.seed;
  meter_cfg.faults.saturate = faults.saturate;
  if (faults.timeout_every)
    for (std::uint64_t k : dropped_replies(faults.timeout_every, config.seed, 99))
      meter_cfg.faults.replies.emplace_back(k, sim::ReplyFault::NoReply);
  if (faults.corrupt_every) {
    const auto at = dropped_replies(faults.corrupt_every, config.seed, 199);
    for (std::size_t n = 0; n < at.size(); ++n)
      meter_cfg.faults.replies.emplace_back(
          at[n], n % 2 ? sim::ReplyFault::Garbage : sim::ReplyFault::WrongTag);
  }
  if (faults.truncate_every)
    for (std::uint64_t k : dropped_replies(faults.truncate_every, config.seed, 299))
      meter_cfg.faults.replies.emplace_back(k, sim::ReplyFault::Truncated);
  meter_cfg.faults.disconnect_at_transfer = faults.disconnect_after;
  parts->meter = std::make_shared<sim::SimulatedPm100>(meter_cfg, parts->bench, parts->clock);
  parts->bus->add(std::make_shared<ReconnectingMeter>(parts->meter));

  // Open everything the way hardware is opened: by serial, through the protocol stack.
  RigDevices dev;
  dev.clock = parts->clock;
  for (int i = 0; i < kAxisCount; ++i) {
    const AxisConfig& a = rig.axes[static_cast<std::size_t>(i)];
    drivers::AptStageConfig sc;
    sc.serial = a.serial;
    sc.stage_model = a.stage_model;
    sc.counts_per_degree = a.counts_per_degree;
    dev.stages[static_cast<std::size_t>(i)] =
        std::make_unique<drivers::AptStage>(*parts->bus, sc, parts->clock);
  }
  drivers::pm100::Options mo;
  mo.channels = meter_cfg.channels;
  // The session retries (with back-off) and logs every fault itself.
  mo.read_retries = 0;
  dev.meter = drivers::Pm100Radiometer::open(*parts->bus, rig.radiometer.serial, mo, parts->clock);
  dev.fixture = std::make_unique<SimFixture>(parts->bench, config.material, omega_d);
  if (stall_axis >= 0) {
    auto hooks = std::make_shared<SimulatedRigHooks>(parts, stall_axis, faults.stall_from_sample);
    dev.before_reading = [hooks](std::uint64_t s, std::uint64_t r) { hooks->before_reading(s, r); };
  }
  // The simulated detector's data sheet: its shot-noise coefficient.
  dev.shot_noise_w = meter_cfg.shot_noise_w / averaging;
  dev.keep_alive = parts;
  return dev;
}

}  // namespace gonio::acquisition
