// An in-process USB bus over simulated device models: what `gonio acquire --device sim` and the
// benchmarks use. Protocol code sees an ordinary UsbBus / UsbTransport.
//
//   auto clock = std::make_shared<gonio::sim::VirtualClock>();
//   gonio::sim::SimulatedBus bus(clock);
//   bus.add(model);                                   // any std::shared_ptr<UsbDeviceModel>
//   auto transport = bus.open(0x0403, 0xfaf0, "55000001");
//
// Every transfer calls the model under a per-device lock (models need not be thread-safe).
// A bulk IN the model answers with nothing (std::nullopt) sleeps the clock for the timeout and
// throws DeviceError Timeout, as the libusb backend does after waiting; a stalled control
// request (std::nullopt) throws DeviceError Protocol. A bulk OUT the model takes only in part
// (bulk_out_accepted) sleeps the timeout and the rest goes in further transfers, as the libusb
// backend does; PartialWriteError when a transfer then takes nothing. unplug()/replug() model
// pulling and re-inserting the cable: open transports then throw Disconnected and open() throws
// NotFound until the replug. A model that throws DeviceError(Disconnected) from a transfer
// invalidates the open transports but stays listed (it re-enumerates at once), so reopening by
// serial works.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "gonio/drivers/usb.hpp"

namespace gonio::sim {

class SimulatedBus final : public drivers::UsbBus {
 public:
  explicit SimulatedBus(std::shared_ptr<drivers::Clock> clock);
  ~SimulatedBus() override;

  void add(std::shared_ptr<drivers::UsbDeviceModel> model);
  // Unplug / replug the device with this serial; throws DeviceError NotFound for an unknown one.
  void unplug(const std::string& serial);
  void replug(const std::string& serial);

  std::vector<drivers::UsbIdentity> list() override;
  std::unique_ptr<drivers::UsbTransport> open(std::uint16_t vid, std::uint16_t pid,
                                              const std::string& serial) override;

  const std::shared_ptr<drivers::Clock>& clock() const { return clock_; }

  struct Slot;  // one simulated device on the bus

 private:
  std::shared_ptr<Slot> find(const std::string& serial);

  std::shared_ptr<drivers::Clock> clock_;
  std::mutex mutex_;
  std::vector<std::shared_ptr<Slot>> slots_;
};

}  // namespace gonio::sim
