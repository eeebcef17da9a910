// The USB layer: a host-side transport interface (what protocol code talks to), a bus that finds
// and opens devices by VID/PID/serial, and the device-side model a simulated device implements.
// The libusb backend (libusb.hpp) and the simulator's in-process bus (gonio/sim/sim_bus.hpp) both
// provide UsbBus; under umockdev the libusb backend talks to the same device models.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gonio/drivers/devices.hpp"

namespace gonio::drivers {

struct UsbIdentity {
  std::uint16_t vid = 0, pid = 0, bcd_device = 0;
  std::string serial, manufacturer, product;
  // The interface protocol code talks to (FTDI: 0xFF/0xFF/0xFF; USBTMC: 0xFE/0x03/0x01).
  std::uint8_t interface_class = 0xFF, interface_subclass = 0xFF, interface_protocol = 0xFF;
  int interface_number = 0;
  // "VID:PID serial" for messages, e.g. "0403:faf0 55000123".
  std::string describe() const;
};

struct UsbEndpoints {
  std::uint8_t bulk_out = 0x02;
  std::uint8_t bulk_in = 0x81;
  std::uint8_t interrupt_in = 0;  // 0 when absent
  std::uint16_t max_packet = 64;
};

// A bulk OUT write that ended after only its first bytes_sent() of bytes_total() bytes went out
// (the device stopped accepting the rest and the host gave up). The device has received a head
// of the message: a protocol must bring its stream back in step before it sends anything else
// (resending the whole message would deliver that head twice). kind() says why it ended.
class PartialWriteError : public DeviceError {
 public:
  PartialWriteError(Kind kind, const std::string& message, std::size_t bytes_sent,
                    std::size_t bytes_total)
      : DeviceError(kind, message), bytes_sent_(bytes_sent), bytes_total_(bytes_total) {}
  std::size_t bytes_sent() const { return bytes_sent_; }
  std::size_t bytes_total() const { return bytes_total_; }

 private:
  std::size_t bytes_sent_, bytes_total_;
};

// Host side of one opened device.
class UsbTransport {
 public:
  virtual ~UsbTransport() = default;
  virtual const UsbIdentity& identity() const = 0;
  virtual UsbEndpoints endpoints() const = 0;
  // Control transfer; bit 7 of request_type gives the direction. Returns the bytes transferred.
  // Throws DeviceError (Timeout, Disconnected, Protocol for a stall, ...).
  virtual std::size_t control(std::uint8_t request_type, std::uint8_t request, std::uint16_t value,
                              std::uint16_t index, std::span<std::uint8_t> data,
                              std::chrono::milliseconds timeout) = 0;
  // Sends all of `data`. When the device accepts only part of a transfer, the rest is sent in
  // further transfers for as long as each one makes progress (each waiting up to `timeout`).
  // Throws DeviceError when nothing went out, PartialWriteError when only a head did.
  virtual void bulk_write(std::uint8_t endpoint, std::span<const std::uint8_t> data,
                          std::chrono::milliseconds timeout) = 0;
  // One bulk IN transfer of at most buffer.size() bytes; returns the bytes received. Throws
  // DeviceError Timeout when nothing arrives in time.
  virtual std::size_t bulk_read(std::uint8_t endpoint, std::span<std::uint8_t> buffer,
                                std::chrono::milliseconds timeout) = 0;
  virtual void clear_halt(std::uint8_t endpoint) = 0;
  // When the device has nothing to send on bulk IN now: the earliest clock time at which it may
  // have data without being sent anything first (Clock::Duration::max(): never). A host that
  // polls can skip the polls before it, which would all come back empty. std::nullopt when
  // unknown (real hardware): poll.
  virtual std::optional<Clock::Duration> next_data_time() { return std::nullopt; }
};

// Finds and opens devices; `reopen by serial after a disconnect` goes through here.
class UsbBus {
 public:
  virtual ~UsbBus() = default;
  virtual std::vector<UsbIdentity> list() = 0;
  // Opens the device with this VID/PID and, when non-empty, serial; throws DeviceError NotFound,
  // Busy or AccessDenied (with the udev hint) otherwise.
  virtual std::unique_ptr<UsbTransport> open(std::uint16_t vid, std::uint16_t pid,
                                             const std::string& serial) = 0;
};

// Device side of a USB device, implemented by the simulators. Called with one transfer at a time
// (callers serialise). A handler may throw DeviceError(Disconnected) to model an unplug.
class UsbDeviceModel {
 public:
  virtual ~UsbDeviceModel() = default;
  virtual UsbIdentity identity() const = 0;
  virtual UsbEndpoints endpoints() const = 0;
  // Vendor or class control transfer. For IN, fill `data` and return the length; for OUT, `data`
  // holds the payload and the return value is its length. std::nullopt stalls the request.
  virtual std::optional<std::size_t> control(std::uint8_t request_type, std::uint8_t request,
                                             std::uint16_t value, std::uint16_t index,
                                             std::span<std::uint8_t> data) = 0;
  virtual void bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) = 0;
  // How many leading bytes of this bulk OUT transfer the device takes (it then NAKs the rest
  // until the host gives up; only those bytes reach bulk_out()). All of them unless a model
  // says otherwise, as a test of partial writes does.
  virtual std::size_t bulk_out_accepted(std::uint8_t /*endpoint*/,
                                        std::span<const std::uint8_t> data) {
    return data.size();
  }
  // Bytes for one IN transfer of at most max_length, or std::nullopt when the device has nothing
  // to send (the host then waits until its timeout).
  virtual std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t endpoint,
                                                           std::size_t max_length) = 0;
  // As UsbTransport::next_data_time(), for the transport of the simulated bus to pass on.
  virtual std::optional<Clock::Duration> next_data_time() { return std::nullopt; }
};

}  // namespace gonio::drivers
