// `gonio devices` (the supported USB devices libusb finds) and `gonio stage` (drive one APT
// motion stage directly). The logic lives in device_commands.hpp.
#include <iostream>

#include "commands.hpp"
#include "device_commands.hpp"
#include "gonio/core/error.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/drivers/libusb.hpp"

using namespace gonio::drivers;
using namespace gonio::store;

namespace gonio::cli {

void register_device_commands(CLI::App& app) {
  auto* devices = app.add_subcommand("devices", "List the supported USB devices libusb finds");
  devices->callback([] {
    LibusbBus bus;
    list_devices(bus, std::cout, std::cerr);
  });

  auto* stage =
      app.add_subcommand("stage", "Drive one APT motion stage: info|home|move DEG|status");
  auto command = std::make_shared<StageCommand>();
  auto degrees = std::make_shared<std::vector<double>>();
  auto timeout_s = std::make_shared<double>(120);
  stage->add_option("--serial", command->serial, "USB serial number of the controller")->required();
  stage->add_option("--model", command->stage_model, "stage model (K10CR1, PRM1-Z8, NR360)")
      ->capture_default_str();
  stage->add_option("--timeout", *timeout_s, "seconds to wait for a move or homing")
      ->capture_default_str()
      ->check(finite_in(0.001, 86400, "a number of seconds from 0.001 to 86400"));
  stage->add_option("action", command->action, "info, home, move or status")->required();
  stage->add_option("degrees", *degrees, "target angle in degrees (move)");
  stage->callback([command, degrees, timeout_s] {
    if (command->action == "move") {
      if (degrees->size() != 1) throw UsageError("stage move needs exactly one angle in degrees");
      command->degrees = degrees->front();
    } else if (!degrees->empty()) {
      throw UsageError("stage " + command->action + " takes no angle");
    }
    if (!(*timeout_s > 0)) throw UsageError("--timeout must be positive");
    stage_units(command->stage_model);  // unknown model: a clear error before touching USB
    command->timeout = std::chrono::milliseconds(static_cast<long long>(*timeout_s * 1000));
    LibusbBus bus;
    run_stage_command(bus, *command, std::cout);
  });
}

}  // namespace gonio::cli
