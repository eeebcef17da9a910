// A minimal USB device model for transport tests: bulk OUT bytes come back on bulk IN (in
// chunks of at most the requested length), vendor request 0x42 IN returns its wValue and wIndex,
// vendor request 0x43 OUT stores its payload, anything else stalls. disconnect_at makes the k-th
// transfer throw DeviceError(Disconnected).
#pragma once

#include <algorithm>
#include <deque>

#include "gonio/drivers/usb.hpp"

namespace gonio::test {

class LoopbackModel : public drivers::UsbDeviceModel {
 public:
  explicit LoopbackModel(std::string serial, std::uint16_t max_packet = 64) {
    identity_.vid = 0x1209;
    identity_.pid = 0x0001;
    identity_.bcd_device = 0x0100;
    identity_.serial = std::move(serial);
    identity_.manufacturer = "gonio";
    identity_.product = "loopback";
    endpoints_.max_packet = max_packet;
  }
  drivers::UsbIdentity identity() const override { return identity_; }
  drivers::UsbEndpoints endpoints() const override { return endpoints_; }

  std::optional<std::size_t> control(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                                     std::uint16_t index, std::span<std::uint8_t> data) override {
    count();
    if (type == 0xC0 && request == 0x42 && data.size() >= 4) {
      data[0] = static_cast<std::uint8_t>(value & 0xFF);
      data[1] = static_cast<std::uint8_t>(value >> 8);
      data[2] = static_cast<std::uint8_t>(index & 0xFF);
      data[3] = static_cast<std::uint8_t>(index >> 8);
      return 4;
    }
    if (type == 0x40 && request == 0x43) {
      stored.assign(data.begin(), data.end());
      return data.size();
    }
    return std::nullopt;
  }
  void bulk_out(std::uint8_t /*endpoint*/, std::span<const std::uint8_t> data) override {
    count();
    queue_.insert(queue_.end(), data.begin(), data.end());
  }
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t /*endpoint*/,
                                                   std::size_t max_length) override {
    count();
    if (queue_.empty()) return std::nullopt;
    const std::size_t n = std::min(max_length, queue_.size());
    std::vector<std::uint8_t> out(queue_.begin(), queue_.begin() + static_cast<long>(n));
    queue_.erase(queue_.begin(), queue_.begin() + static_cast<long>(n));
    return out;
  }

  std::vector<std::uint8_t> stored;
  std::size_t disconnect_at = 0;  // 0: never
  std::size_t transfers = 0;

 private:
  void count() {
    ++transfers;
    if (disconnect_at != 0 && transfers == disconnect_at)
      throw drivers::DeviceError(drivers::DeviceError::Kind::Disconnected, "simulated unplug");
  }
  drivers::UsbIdentity identity_;
  drivers::UsbEndpoints endpoints_;
  std::deque<std::uint8_t> queue_;
};

}  // namespace gonio::test
