// `gonio sensor --serial S info|read|zero`: drive one PM100-class power meter directly over
// libusb. The work is done by run_sensor_command (sensor_command.hpp), which takes any UsbBus.
#include <iostream>
#include <map>

#include "commands.hpp"
#include "gonio/drivers/libusb.hpp"
#include "sensor_command.hpp"

using namespace gonio::drivers;
using namespace gonio::store;

namespace gonio::cli {

void register_sensor_command(CLI::App& app) {
  auto options = std::make_shared<SensorCommandOptions>();
  auto action = std::make_shared<std::string>();
  auto wavelength = std::make_shared<double>(0);
  auto timeout_ms = std::make_shared<int>(2000);

  CLI::App* cmd = app.add_subcommand("sensor", "Drive one PM100-class power meter (USBTMC/SCPI)");
  cmd->add_option("--serial", options->serial, "USB serial number of the meter")->required();
  cmd->add_option("action", *action, "info | read | zero")
      ->required()
      ->check(CLI::IsMember({"info", "read", "zero"}));
  cmd->add_option("--channel", options->channel, "Meter channel, from 1")->check(CLI::Range(1, 16));
  cmd->add_option("--channels", options->channels,
                  "Channels of the meter (default: enough for --channel)")
      ->check(CLI::Range(1, 16));
  cmd->add_option("--wavelength", *wavelength, "Set the correction wavelength first, nm")
      ->check(finite_in(1, 1e6, "a wavelength in nm, from 1 to 1e6"));
  cmd->add_option("--count", options->count, "Readings to take for `read`")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--timeout-ms", *timeout_ms, "USB transfer timeout")
      ->check(CLI::Range(10, 60000));
  cmd->add_flag("--json", options->json, "Print one JSON document");

  cmd->callback([options, action, wavelength, timeout_ms] {
    static const std::map<std::string, SensorAction> actions = {
        {"info", SensorAction::Info}, {"read", SensorAction::Read}, {"zero", SensorAction::Zero}};
    options->action = actions.at(*action);
    if (*wavelength > 0) options->wavelength_nm = *wavelength;
    options->meter.usbtmc.timeout = std::chrono::milliseconds(*timeout_ms);
    LibusbBus bus;
    run_sensor_command(bus, *options, std::cout);
  });
}

}  // namespace gonio::cli
