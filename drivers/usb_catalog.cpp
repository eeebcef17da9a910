// The table of supported USB devices and the APT serial-number prefixes.
#include "gonio/drivers/usb_catalog.hpp"

#include <array>
#include <cctype>

namespace gonio::drivers {

namespace {

constexpr std::array<SupportedDevice, 5> kDevices{{
    {0x0403, 0xfaf0, DeviceKind::AptMotion, "Thorlabs APT controller (FTDI)"},
    {0x1313, 0x8072, DeviceKind::UsbtmcRadiometer, "Thorlabs PM100USB"},
    {0x1313, 0x8078, DeviceKind::UsbtmcRadiometer, "Thorlabs PM100D"},
    {0x1313, 0x8076, DeviceKind::UsbtmcRadiometer, "Thorlabs PM101U"},
    {0x1313, 0x807b, DeviceKind::UsbtmcRadiometer, "Thorlabs PM16-120"},
}};

struct SerialPrefix {
  const char* prefix;
  const char* product;
};

constexpr std::array<SerialPrefix, 7> kAptPrefixes{{
    {"83", "TDC001"},
    {"80", "TST001"},
    {"40", "BSC101"},
    {"70", "BSC103"},
    {"26", "KST101"},
    {"27", "KDC101"},
    {"55", "K10CR1"},
}};

}  // namespace

std::span<const SupportedDevice> supported_devices() {
  return kDevices;
}

const SupportedDevice* find_supported_device(std::uint16_t vid, std::uint16_t pid) {
  for (const auto& d : kDevices)
    if (d.vid == vid && d.pid == pid) return &d;
  return nullptr;
}

std::string to_string(DeviceKind kind) {
  return kind == DeviceKind::AptMotion ? "motion" : "radiometer";
}

std::string apt_product_from_serial(std::string_view serial) {
  if (serial.size() != 8) return {};
  for (char c : serial)
    if (!std::isdigit(static_cast<unsigned char>(c))) return {};
  for (const auto& p : kAptPrefixes)
    if (serial.substr(0, 2) == p.prefix) return p.product;
  return {};
}

}  // namespace gonio::drivers
