// What `gonio devices` and `gonio stage` do (device_commands.hpp): listing the supported USB
// devices a bus sees and driving one APT stage directly.
#include "device_commands.hpp"

#include <cstdio>

#include "gonio/drivers/apt_stage.hpp"
#include "gonio/drivers/libusb.hpp"
#include "gonio/drivers/usb_catalog.hpp"

using namespace gonio::drivers;

namespace gonio::cli {

namespace {

std::string deg(double d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f deg", d);
  return buf;
}

void print_status(const StageStatus& st, std::ostream& out) {
  char bits[16];
  std::snprintf(bits, sizeof bits, "0x%08x", st.bits);
  std::string limits;
  if (st.cw_limit) limits += "CW ";
  if (st.ccw_limit) limits += "CCW ";
  if (limits.empty()) limits = "none ";
  limits.pop_back();
  out << "position: " << deg(st.position_deg) << "\n"
      << "encoder: " << deg(st.encoder_deg) << "\n"
      << "moving: " << (st.moving ? "yes" : "no") << "\n"
      << "homed: " << (st.homed ? "yes" : "no") << "\n"
      << "limits: " << limits << "\n"
      << "error: " << (st.error ? "yes" : "no") << "\n"
      << "status bits: " << bits << "\n";
}

}  // namespace

int list_devices(UsbBus& bus, std::ostream& out, std::ostream& err) {
  int count = 0;
  bool unreadable = false;
  for (const UsbIdentity& id : bus.list()) {
    const SupportedDevice* dev = find_supported_device(id.vid, id.pid);
    if (!dev) continue;
    char ids[16];
    std::snprintf(ids, sizeof ids, "%04x:%04x", id.vid, id.pid);
    std::string name = dev->name;
    if (dev->kind == DeviceKind::AptMotion) {
      const std::string product = apt_product_from_serial(id.serial);
      if (!product.empty()) name += " " + product;
    }
    if (id.serial.empty()) unreadable = true;
    out << to_string(dev->kind) << "\t" << ids << "\t" << (id.serial.empty() ? "?" : id.serial)
        << "\t" << name << "\n";
    ++count;
  }
  if (count == 0) err << "gonio: no supported USB devices found\n";
  if (unreadable) err << "gonio: some serial numbers could not be read: " << udev_hint() << "\n";
  return count;
}

void run_stage_command(UsbBus& bus, const StageCommand& command, std::ostream& out,
                       std::shared_ptr<Clock> clock) {
  const std::string& a = command.action;
  if (a != "info" && a != "home" && a != "move" && a != "status")
    throw UsageError("stage: unknown action '" + a + "' (info, home, move DEG, status)");
  AptStageConfig config;
  config.serial = command.serial;
  config.stage_model = command.stage_model;
  AptStage stage(bus, config, std::move(clock));
  if (a == "info") {
    const StageInfo info = stage.info();
    out << "serial: " << info.serial << "\n"
        << "model: " << info.model << "\n"
        << "firmware: " << info.firmware << "\n"
        << "notes: " << info.notes << "\n"
        << "channels: " << info.channels << "\n"
        << "counts per degree: " << stage.counts_per_degree() << "\n";
  } else if (a == "home") {
    stage.home(command.timeout);
    out << "homed\n";
    print_status(stage.status(), out);
  } else if (a == "move") {
    print_status(stage.move_absolute(command.degrees, command.timeout), out);
  } else {
    print_status(stage.status(), out);
  }
}

}  // namespace gonio::cli
