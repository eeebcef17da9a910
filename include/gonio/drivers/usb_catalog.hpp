// The USB devices gonio knows how to drive, by VID:PID, for `gonio devices`, the udev rules and
// the choice of protocol: Thorlabs APT controllers behind an FTDI chip, and USBTMC power meters.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace gonio::drivers {

enum class DeviceKind { AptMotion, UsbtmcRadiometer };

struct SupportedDevice {
  std::uint16_t vid, pid;
  DeviceKind kind;
  const char* name;  // e.g. "Thorlabs APT controller (FTDI)", "Thorlabs PM100USB"
};

std::span<const SupportedDevice> supported_devices();
// nullptr when gonio does not drive this VID:PID.
const SupportedDevice* find_supported_device(std::uint16_t vid, std::uint16_t pid);
// "motion" or "radiometer".
std::string to_string(DeviceKind kind);
// The APT product family from the first two digits of an 8-digit APT serial ("55..." -> K10CR1);
// empty when unknown.
std::string apt_product_from_serial(std::string_view serial);

}  // namespace gonio::drivers
