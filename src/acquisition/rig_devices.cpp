// Opening the devices a device URI names (rig_devices.hpp): the simulated rig, or the real rig's
// APT stages and PM100 meter by serial through libusb, with the operator at the terminal setting
// up the calibration.
#include "gonio/acquisition/rig_devices.hpp"

#include <cstdio>
#include <iostream>
#include <string>

#include "gonio/acquisition/simulated_rig.hpp"
#include "gonio/core/error.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/drivers/libusb.hpp"
#include "gonio/drivers/pm100.hpp"

namespace gonio::acquisition {

Rig rig_for_uri(const DeviceUri& uri) {
  const auto it = uri.params.find("rig");
  if (it != uri.params.end()) return read_rig(it->second);
  if (uri.scheme == "usb")
    throw InvalidOption("device", "'" + uri.text + "' needs the rig file: usb:rig=RIG.json");
  return default_sim_rig();
}

namespace {

// The operator sets up the calibration on real hardware.
class OperatorFixture final : public CalibrationFixture {
 public:
  void set_shutter(bool open) override {
    ask(open ? "Open the source shutter" : "Close the source shutter");
  }
  void set_target(Target t) override {
    if (t == Target::Sample)
      ask(method_ == CalibrationMethod::Absolute ? "Mount the sample and turn the detector back"
                                                 : "Mount the sample in place of the reference");
    else if (method_ == CalibrationMethod::Absolute)
      ask("Remove the sample and turn the detector into the beam");
    else
      ask("Mount the diffuse reference (reflectance " + reflectance_ + ") in place of the sample");
  }
  void select_reference(CalibrationMethod method, double reflectance) override {
    method_ = method;
    char text[32];
    std::snprintf(text, sizeof text, "%g", reflectance);
    reflectance_ = text;
  }

 private:
  CalibrationMethod method_ = CalibrationMethod::Absolute;
  std::string reflectance_;

  static void ask(const std::string& what) {
    std::fprintf(stderr, "calibration: %s, then press Enter\n", what.c_str());
    std::string line;
    if (!std::getline(std::cin, line)) throw Error("calibration: no operator input (stdin closed)");
  }
};

}  // namespace

RigDevices open_rig_devices(const DeviceUri& uri, const Rig& rig, bool realtime) {
  if (uri.scheme == "sim") {
    SimulationConfig cfg;
    cfg.material_name = sim_uri_text(uri, "material");
    try {
      cfg.material = load_sim_material(cfg.material_name);
    } catch (const InvalidOption& e) {
      throw InvalidOption("sim:material", e.detail() + " (device '" + uri.text + "')");
    }
    // Range-checked (InvalidOption naming the option) as parse_device_uri does.
    cfg.noise = sim_uri_number(uri, "noise");
    cfg.seed = static_cast<std::uint64_t>(sim_uri_number(uri, "seed"));
    cfg.faults = parse_sim_faults(sim_uri_text(uri, "faults"));
    cfg.dark_drift_w_per_s = sim_uri_number(uri, "drift");
    cfg.stray_fraction = sim_uri_number(uri, "stray");
    cfg.realtime = realtime;
    return make_simulated_rig(rig, cfg);
  }
  // Real hardware: every axis and the meter by serial through libusb.
  auto bus = std::make_shared<drivers::LibusbBus>();
  RigDevices dev;
  dev.clock = drivers::system_clock();
  for (int i = 0; i < kAxisCount; ++i) {
    const AxisConfig& a = rig.axes[static_cast<std::size_t>(i)];
    drivers::AptStageConfig sc;
    sc.serial = a.serial;
    sc.stage_model = a.stage_model;
    sc.counts_per_degree = a.counts_per_degree;
    dev.stages[static_cast<std::size_t>(i)] =
        std::make_unique<drivers::AptStage>(*bus, sc, dev.clock);
  }
  drivers::pm100::Options mo;
  mo.channels = static_cast<int>(rig.radiometer.channels.size());
  mo.read_retries = 0;
  dev.meter = drivers::Pm100Radiometer::open(*bus, rig.radiometer.serial, mo, dev.clock);
  dev.fixture = std::make_unique<OperatorFixture>();
  dev.keep_alive = bus;
  return dev;
}

}  // namespace gonio::acquisition
