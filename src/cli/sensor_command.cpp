// What `gonio sensor --serial S info|read|zero` does (sensor_command.hpp): opens the meter by
// serial on the given UsbBus, runs the action and prints its result as text or JSON.
#include "sensor_command.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <ostream>

#include "gonio/core/error.hpp"

using namespace gonio::drivers;

namespace gonio::cli {
namespace {

std::string watts_text(double w) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.9g W", w);
  return buf;
}

}  // namespace

void run_sensor_command(drivers::UsbBus& bus, const SensorCommandOptions& options,
                        std::ostream& out) {
  if (options.channel < 1) throw UsageError("--channel starts at 1");
  if (options.count < 1 || options.count > 100000)
    throw UsageError("--count must be between 1 and 100000");
  pm100::Options meter = options.meter;
  meter.channels = options.channels > 0 ? options.channels : std::max(1, options.channel);
  if (options.channel > meter.channels)
    throw UsageError("--channel " + std::to_string(options.channel) + " but the meter has " +
                     std::to_string(meter.channels) + " channels");
  auto radiometer = Pm100Radiometer::open(bus, options.serial, meter, options.clock);
  const int ch = options.channel - 1;
  if (options.wavelength_nm) radiometer->set_wavelength(ch, *options.wavelength_nm);

  switch (options.action) {
    case SensorAction::Info: {
      const RadiometerInfo info = radiometer->info();
      const double wavelength = radiometer->wavelength(ch);
      const double range = radiometer->range(ch);
      if (options.json) {
        nlohmann::json j = {{"device", radiometer->name()}, {"manufacturer", info.manufacturer},
                            {"model", info.model},          {"serial", info.serial},
                            {"firmware", info.firmware},    {"sensor", info.sensor},
                            {"channels", info.channels},    {"channel", options.channel},
                            {"wavelength_nm", wavelength},  {"range_w", range}};
        out << j.dump(2) << "\n";
      } else {
        out << "device:       " << radiometer->name() << "\n"
            << "manufacturer: " << info.manufacturer << "\n"
            << "model:        " << info.model << "\n"
            << "serial:       " << info.serial << "\n"
            << "firmware:     " << info.firmware << "\n"
            << "sensor:       " << (info.sensor.empty() ? "(not reported)" : info.sensor) << "\n"
            << "channels:     " << info.channels << "\n"
            << "channel " << options.channel << " wavelength: " << wavelength << " nm\n"
            << "channel " << options.channel << " range:      " << watts_text(range) << "\n";
      }
      break;
    }
    case SensorAction::Read: {
      std::vector<double> readings;
      readings.reserve(static_cast<std::size_t>(options.count));
      for (int i = 0; i < options.count; ++i) readings.push_back(radiometer->read_power(ch));
      if (options.json) {
        out << nlohmann::json{{"device", radiometer->name()},
                              {"channel", options.channel},
                              {"unit", "W"},
                              {"readings", readings}}
                   .dump(2)
            << "\n";
      } else {
        for (const double w : readings) out << watts_text(w) << "\n";
      }
      break;
    }
    case SensorAction::Zero: {
      radiometer->zero(ch);
      if (options.json)
        out << nlohmann::json{{"device", radiometer->name()},
                              {"channel", options.channel},
                              {"zeroed", true}}
                   .dump(2)
            << "\n";
      else
        out << "dark zero of channel " << options.channel << " done on " << radiometer->name()
            << "\n";
      break;
    }
  }
}

}  // namespace gonio::cli
