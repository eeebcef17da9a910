// The libusb-1.0 backend of UsbBus / UsbTransport: the path to real hardware, and under umockdev
// the path the tests drive against simulated devices.
//
//   gonio::LibusbBus bus;                                  // one libusb context
//   auto t = bus.open(0x0403, 0xfaf0, "55000001");         // detaches ftdi_sio, claims iface
//   t->bulk_write(t->endpoints().bulk_out, bytes, 100ms);
//
// open() picks the interface protocol code talks to (USBTMC class 0xFE/0x03 if present, else the
// first vendor-specific one, else interface 0), reads its endpoints from the descriptors, turns
// on libusb_set_auto_detach_kernel_driver and claims it. libusb failures become DeviceError with
// the device named: Disconnected, Timeout, Busy, AccessDenied (with the udev hint), NotFound,
// Protocol (stall / overflow), Other.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

#include "gonio/drivers/usb.hpp"

struct libusb_context;

namespace gonio::drivers {

class LibusbBus final : public UsbBus {
 public:
  LibusbBus();
  ~LibusbBus() override;
  LibusbBus(const LibusbBus&) = delete;
  LibusbBus& operator=(const LibusbBus&) = delete;

  // Every device libusb sees; strings (serial, product, manufacturer) are read only for the
  // devices of usb_catalog.hpp (left empty when the device cannot be opened).
  std::vector<UsbIdentity> list() override;
  std::unique_ptr<UsbTransport> open(std::uint16_t vid, std::uint16_t pid,
                                     const std::string& serial) override;

 private:
  struct Strings {
    std::string serial, manufacturer, product;
  };
  // Strings already read, by (bus, address): a device is not opened again just to learn its
  // serial (a new address after a replug means a fresh read).
  std::optional<Strings> cached(int bus, int address);
  void remember(int bus, int address, const UsbIdentity& id);

  std::shared_ptr<libusb_context> context_;
  std::mutex cache_mutex_;
  std::map<std::pair<int, int>, Strings> strings_;
};

// The DeviceError kind for a libusb error code (LIBUSB_ERROR_*).
DeviceError::Kind libusb_error_kind(int libusb_error);
// A DeviceError for a failed libusb call: "<action> on USB device <device>: <reason>".
DeviceError libusb_device_error(int libusb_error, const std::string& device,
                                const std::string& action);
// What to do when access is denied.
std::string udev_hint();

}  // namespace gonio::drivers
