// The libusb backend's error mapping (every LIBUSB_ERROR_* code to a DeviceError kind with a
// message naming the device and the action; access denied carries the udev hint) and the udev
// rules shipped in udev/: every supported device has a rule giving the user access.
#include <gtest/gtest.h>
#include <libusb.h>

#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "gonio/drivers/libusb.hpp"
#include "gonio/drivers/usb_catalog.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using Kind = DeviceError::Kind;

TEST(LibusbErrors, EveryCodeMapsToAKind) {
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_NO_DEVICE), Kind::Disconnected);
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_TIMEOUT), Kind::Timeout);
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_BUSY), Kind::Busy);
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_ACCESS), Kind::AccessDenied);
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_NOT_FOUND), Kind::NotFound);
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_PIPE), Kind::Protocol);
  EXPECT_EQ(libusb_error_kind(LIBUSB_ERROR_OVERFLOW), Kind::Protocol);
  for (const int code : {LIBUSB_ERROR_IO, LIBUSB_ERROR_INVALID_PARAM, LIBUSB_ERROR_INTERRUPTED,
                         LIBUSB_ERROR_NO_MEM, LIBUSB_ERROR_NOT_SUPPORTED, LIBUSB_ERROR_OTHER})
    EXPECT_EQ(libusb_error_kind(code), Kind::Other) << code;
}

TEST(LibusbErrors, MessagesNameTheDeviceTheActionAndTheCause) {
  const std::string dev = "0403:faf0 55000001";
  const std::vector<std::pair<int, std::string>> cases = {
      {LIBUSB_ERROR_NO_DEVICE, "disconnected"},
      {LIBUSB_ERROR_TIMEOUT, "timed out"},
      {LIBUSB_ERROR_BUSY, "in use by another program or driver"},
      {LIBUSB_ERROR_PIPE, "stalled"},
      {LIBUSB_ERROR_OVERFLOW, "more data than requested"},
      {LIBUSB_ERROR_IO, "Input/Output"},
  };
  for (const auto& [code, cause] : cases) {
    const DeviceError e = libusb_device_error(code, dev, "bulk read");
    const std::string what = e.what();
    EXPECT_EQ(e.kind(), libusb_error_kind(code));
    EXPECT_EQ(what.rfind("bulk read on USB device " + dev + ": ", 0), 0u) << what;
    EXPECT_NE(what.find(cause), std::string::npos) << what;
  }
}

TEST(LibusbErrors, AccessDeniedTellsHowToInstallTheUdevRules) {
  const DeviceError e = libusb_device_error(LIBUSB_ERROR_ACCESS, "1313:8072 P0000001", "opening");
  const std::string what = e.what();
  EXPECT_EQ(e.kind(), Kind::AccessDenied);
  EXPECT_NE(what.find("1313:8072 P0000001"), std::string::npos) << what;
  EXPECT_NE(what.find("permission denied"), std::string::npos) << what;
  EXPECT_NE(what.find("udev/70-gonio.rules"), std::string::npos) << what;
  EXPECT_NE(what.find("/etc/udev/rules.d/"), std::string::npos) << what;
  EXPECT_NE(what.find("udevadm control --reload"), std::string::npos) << what;
  EXPECT_EQ(what.find(udev_hint()), what.size() - udev_hint().size());
}

// The 4-digit hex value of ATTR{<name>}=="...." in a rule line, or -1.
int hex_attribute(const std::string& line, const std::string& name) {
  const std::string key = "ATTR{" + name + "}==\"";
  const auto at = line.find(key);
  if (at == std::string::npos || at + key.size() + 5 > line.size()) return -1;
  const std::string digits = line.substr(at + key.size(), 4);
  if (line[at + key.size() + 4] != '"' ||
      digits.find_first_not_of("0123456789abcdef") != std::string::npos)
    return -1;
  return std::stoi(digits, nullptr, 16);
}

// The rule lines of the shipped rules file, as (VID, PID) -> the whole line.
std::vector<std::pair<std::pair<int, int>, std::string>> rules() {
  std::ifstream in(std::string(GONIO_SOURCE_DIR) + "/udev/70-gonio.rules");
  EXPECT_TRUE(in.good()) << "udev/70-gonio.rules is missing";
  std::vector<std::pair<std::pair<int, int>, std::string>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const int vid = hex_attribute(line, "idVendor"), pid = hex_attribute(line, "idProduct");
    EXPECT_TRUE(vid >= 0 && pid >= 0) << "not a device rule: " << line;
    if (vid >= 0 && pid >= 0) out.push_back({{vid, pid}, line});
  }
  return out;
}

TEST(UdevRules, CoverEverySupportedDeviceAndGrantAccess) {
  const auto lines = rules();
  std::set<std::pair<int, int>> covered;
  for (const auto& [ids, line] : lines) {
    covered.insert(ids);
    EXPECT_NE(line.find("SUBSYSTEM==\"usb\""), std::string::npos) << line;
    EXPECT_NE(line.find("MODE=\"0660\""), std::string::npos) << line;
    EXPECT_NE(line.find("TAG+=\"uaccess\""), std::string::npos) << line;
    EXPECT_NE(line.find("GROUP=\"plugdev\""), std::string::npos) << line;
    // Only devices gonio drives get a rule.
    EXPECT_NE(find_supported_device(static_cast<std::uint16_t>(ids.first),
                                    static_cast<std::uint16_t>(ids.second)),
              nullptr)
        << line;
  }
  for (const SupportedDevice& d : supported_devices())
    EXPECT_TRUE(covered.count({d.vid, d.pid})) << d.name << " has no udev rule";
  // The protocol document's devices: the APT controllers behind FTDI and four power meters.
  for (const auto& ids : std::vector<std::pair<int, int>>{{0x0403, 0xfaf0},
                                                          {0x1313, 0x8072},
                                                          {0x1313, 0x8078},
                                                          {0x1313, 0x8076},
                                                          {0x1313, 0x807b}})
    EXPECT_TRUE(covered.count(ids)) << std::hex << ids.first << ":" << ids.second;
}

TEST(UsbCatalog, AptProductsFromTheSerialPrefix) {
  EXPECT_EQ(apt_product_from_serial("55000001"), "K10CR1");
  EXPECT_EQ(apt_product_from_serial("27123456"), "KDC101");
  EXPECT_EQ(apt_product_from_serial("83000001"), "TDC001");
  EXPECT_EQ(apt_product_from_serial("99000001"), "");
  EXPECT_EQ(apt_product_from_serial(""), "");
  EXPECT_EQ(find_supported_device(0x0403, 0x6001), nullptr);  // a plain FT232 is not ours
  EXPECT_EQ(to_string(find_supported_device(0x1313, 0x8078)->kind), "radiometer");
}

}  // namespace
}  // namespace gonio
