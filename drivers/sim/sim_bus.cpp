// The in-process simulated USB bus: transports that call simulated device models directly, with
// unplug / replug and the error behaviour of the libusb backend.
#include "gonio/sim/sim_bus.hpp"

#include <algorithm>
#include <cstring>

namespace gonio::sim {

struct SimulatedBus::Slot {
  std::shared_ptr<drivers::UsbDeviceModel> model;
  drivers::UsbIdentity identity;
  drivers::UsbEndpoints endpoints;
  std::mutex mutex;
  bool plugged = true;
  std::uint64_t generation = 0;  // bumped on every disconnect: older transports are stale
  bool claimed = false;          // a live transport of the current generation exists
};

namespace {

using Slot = SimulatedBus::Slot;

class SimulatedTransport final : public drivers::UsbTransport {
 public:
  SimulatedTransport(std::shared_ptr<Slot> slot, std::shared_ptr<drivers::Clock> clock)
      : slot_(std::move(slot)), clock_(std::move(clock)), generation_(slot_->generation) {}

  ~SimulatedTransport() override {
    std::lock_guard lock(slot_->mutex);
    if (slot_->generation == generation_) slot_->claimed = false;
  }

  const drivers::UsbIdentity& identity() const override { return slot_->identity; }
  drivers::UsbEndpoints endpoints() const override { return slot_->endpoints; }

  std::size_t control(std::uint8_t request_type, std::uint8_t request, std::uint16_t value,
                      std::uint16_t index, std::span<std::uint8_t> data,
                      std::chrono::milliseconds /*timeout*/) override {
    std::lock_guard lock(slot_->mutex);
    check_connected();
    std::optional<std::size_t> n;
    guarded([&] { n = slot_->model->control(request_type, request, value, index, data); });
    if (!n)
      throw drivers::DeviceError(drivers::DeviceError::Kind::Protocol,
                                 "USB device " + slot_->identity.describe() +
                                     " stalled control request " + std::to_string(request));
    return std::min(*n, data.size());
  }

  // As the libusb backend: a transfer the model takes only in part costs the timeout and the rest
  // goes in further transfers while each makes progress.
  void bulk_write(std::uint8_t endpoint, std::span<const std::uint8_t> data,
                  std::chrono::milliseconds timeout) override {
    std::size_t sent = 0;
    do {
      const std::span<const std::uint8_t> rest = data.subspan(sent);
      std::size_t accepted = 0;
      {
        std::lock_guard lock(slot_->mutex);
        check_connected();
        guarded([&] {
          accepted = std::min(slot_->model->bulk_out_accepted(endpoint, rest), rest.size());
          if (accepted > 0 || rest.empty()) slot_->model->bulk_out(endpoint, rest.first(accepted));
        });
      }
      sent += accepted;
      if (sent == data.size()) return;
      clock_->sleep_for(timeout);
      if (accepted == 0) {
        const std::string what = "USB device " + slot_->identity.describe() +
                                 " took no data within " + std::to_string(timeout.count()) + " ms";
        if (sent == 0) throw drivers::DeviceError(drivers::DeviceError::Kind::Timeout, what);
        throw drivers::PartialWriteError(drivers::DeviceError::Kind::Timeout,
                                         what + " after " + std::to_string(sent) + " of " +
                                             std::to_string(data.size()) + " bytes were sent",
                                         sent, data.size());
      }
    } while (true);
  }

  std::size_t bulk_read(std::uint8_t endpoint, std::span<std::uint8_t> buffer,
                        std::chrono::milliseconds timeout) override {
    std::optional<std::vector<std::uint8_t>> reply;
    {
      std::lock_guard lock(slot_->mutex);
      check_connected();
      guarded([&] { reply = slot_->model->bulk_in(endpoint, buffer.size()); });
    }
    if (!reply) {
      clock_->sleep_for(timeout);
      throw drivers::DeviceError(drivers::DeviceError::Kind::Timeout,
                                 "USB device " + slot_->identity.describe() +
                                     " sent nothing within " + std::to_string(timeout.count()) +
                                     " ms");
    }
    // A model may not overrun the host's buffer (libusb reports an overflow then).
    if (reply->size() > buffer.size())
      throw drivers::DeviceError(drivers::DeviceError::Kind::Protocol,
                                 "USB device " + slot_->identity.describe() +
                                     " sent more than the requested " +
                                     std::to_string(buffer.size()) + " bytes");
    if (!reply->empty()) std::memcpy(buffer.data(), reply->data(), reply->size());
    return reply->size();
  }

  void clear_halt(std::uint8_t /*endpoint*/) override {
    std::lock_guard lock(slot_->mutex);
    check_connected();
  }

  std::optional<drivers::Clock::Duration> next_data_time() override {
    std::lock_guard lock(slot_->mutex);
    if (!slot_->plugged || slot_->generation != generation_) return std::nullopt;
    return slot_->model->next_data_time();
  }

 private:
  void check_connected() const {
    if (!slot_->plugged || slot_->generation != generation_)
      throw drivers::DeviceError(drivers::DeviceError::Kind::Disconnected,
                                 "USB device " + slot_->identity.describe() + " was disconnected");
  }

  // Runs one model call; a Disconnected thrown by the model makes every open transport stale
  // (the device re-enumerates) and is reported with the device named.
  template <class F>
  void guarded(F&& f) {
    try {
      f();
    } catch (const drivers::DeviceError& e) {
      if (e.kind() != drivers::DeviceError::Kind::Disconnected) throw;
      ++slot_->generation;
      slot_->claimed = false;
      throw drivers::DeviceError(
          drivers::DeviceError::Kind::Disconnected,
          "USB device " + slot_->identity.describe() + " was disconnected (" + e.what() + ")");
    }
  }

  std::shared_ptr<Slot> slot_;
  std::shared_ptr<drivers::Clock> clock_;
  std::uint64_t generation_;
};

}  // namespace

SimulatedBus::SimulatedBus(std::shared_ptr<drivers::Clock> clock) : clock_(std::move(clock)) {
  if (!clock_) clock_ = drivers::system_clock();
}

SimulatedBus::~SimulatedBus() = default;

void SimulatedBus::add(std::shared_ptr<drivers::UsbDeviceModel> model) {
  auto slot = std::make_shared<Slot>();
  slot->identity = model->identity();
  slot->endpoints = model->endpoints();
  slot->model = std::move(model);
  std::lock_guard lock(mutex_);
  slots_.push_back(std::move(slot));
}

std::shared_ptr<SimulatedBus::Slot> SimulatedBus::find(const std::string& serial) {
  std::lock_guard lock(mutex_);
  for (auto& s : slots_)
    if (s->identity.serial == serial) return s;
  throw drivers::DeviceError(drivers::DeviceError::Kind::NotFound,
                             "no simulated USB device with serial " + serial + " on the bus");
}

void SimulatedBus::unplug(const std::string& serial) {
  auto slot = find(serial);
  std::lock_guard lock(slot->mutex);
  slot->plugged = false;
  slot->claimed = false;
  ++slot->generation;
}

void SimulatedBus::replug(const std::string& serial) {
  auto slot = find(serial);
  std::lock_guard lock(slot->mutex);
  slot->plugged = true;
}

std::vector<drivers::UsbIdentity> SimulatedBus::list() {
  std::lock_guard lock(mutex_);
  std::vector<drivers::UsbIdentity> out;
  for (auto& s : slots_) {
    std::lock_guard slot_lock(s->mutex);
    if (s->plugged) out.push_back(s->identity);
  }
  return out;
}

std::unique_ptr<drivers::UsbTransport> SimulatedBus::open(std::uint16_t vid, std::uint16_t pid,
                                                          const std::string& serial) {
  std::vector<std::shared_ptr<Slot>> slots;
  {
    std::lock_guard lock(mutex_);
    slots = slots_;
  }
  for (auto& s : slots) {
    std::lock_guard lock(s->mutex);
    if (!s->plugged || s->identity.vid != vid || s->identity.pid != pid) continue;
    if (!serial.empty() && s->identity.serial != serial) continue;
    if (s->claimed)
      throw drivers::DeviceError(drivers::DeviceError::Kind::Busy,
                                 "USB device " + s->identity.describe() + " is already open");
    s->claimed = true;
    return std::make_unique<SimulatedTransport>(s, clock_);
  }
  drivers::UsbIdentity wanted;
  wanted.vid = vid;
  wanted.pid = pid;
  wanted.serial = serial;
  throw drivers::DeviceError(drivers::DeviceError::Kind::NotFound,
                             "USB device " + wanted.describe() + " not found on the simulated bus");
}

}  // namespace gonio::sim
