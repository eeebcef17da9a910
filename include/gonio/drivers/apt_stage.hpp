// A Thorlabs APT motion controller (one axis behind an FTDI chip) as a gonio::MotionStage:
// info, identify, enable, homing, absolute / relative moves in degrees with a wait for
// MOVE_COMPLETED / MOVE_HOMED, status, stop, velocity parameters and the status-update
// keep-alive. Works over any UsbBus: the libusb backend, the in-process simulation, or libusb
// under umockdev.
//
//   AptStage stage(bus, {.serial = "55000001", .stage_model = "K10CR1"}, clock);
//   stage.home(30s);
//   auto st = stage.move_absolute(45.0, 30s);
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "gonio/drivers/apt.hpp"
#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/ftdi.hpp"
#include "gonio/drivers/usb.hpp"

namespace gonio::drivers {

// Unit conversions of a stage model: APT velocity = deg/s * counts_per_degree * velocity_scale,
// APT acceleration = deg/s^2 * counts_per_degree * acceleration_scale.
struct StageUnits {
  std::string model;
  double counts_per_degree = 0;
  double velocity_scale = 0;
  double acceleration_scale = 0;
  bool dc_servo = false;  // DC servo controllers answer MOT_REQ_DCSTATUSUPDATE
};
// K10CR1, PRM1-Z8 (on a DC servo controller), NR360. Throws gonio::Error for another model.
const StageUnits& stage_units(std::string_view model);
std::vector<std::string> known_stage_models();

struct AptStageConfig {
  std::string serial;  // USB serial; empty: the only APT controller present
  std::string stage_model = "K10CR1";
  double counts_per_degree = 0;  // 0: from the stage model (the rig file may override)
  std::uint8_t destination = apt::kUsbUnit;
  std::uint16_t channel = 1;
  std::chrono::milliseconds reply_timeout{1000};
  bool status_updates = false;  // HW_START_UPDATEMSGS after opening, with the keep-alive
  ftdi::PortOptions port;
  std::function<void(const std::string&)> log;  // diagnostics (skipped messages, HW_RESPONSE)

  // The defaults above for the controller with this USB serial.
  static AptStageConfig for_serial(std::string usb_serial) {
    AptStageConfig config;
    config.serial = std::move(usb_serial);
    return config;
  }
};

class AptStage final : public MotionStage {
 public:
  // Opens and configures the controller; throws DeviceError.
  AptStage(UsbBus& bus, AptStageConfig config, std::shared_ptr<Clock> clock = nullptr);
  ~AptStage() override;

  StageInfo info() override;
  void identify() override;
  void enable(bool on) override;
  void home(std::chrono::milliseconds timeout) override;
  StageStatus move_absolute(double deg, std::chrono::milliseconds timeout) override;
  void start_move_absolute(double deg) override;
  StageStatus wait_move(std::chrono::milliseconds timeout) override;
  StageStatus move_relative(double deg, std::chrono::milliseconds timeout) override;
  StageStatus status() override;
  void stop(bool immediate) override;
  void set_velocity(double max_velocity, double acceleration) override;
  double counts_per_degree() const override { return counts_per_degree_; }
  void reopen() override;
  std::string serial() const override;

  // Beyond MotionStage.
  apt::HwInfo hardware_info();
  apt::VelParams velocity_params();  // in APT units
  apt::Status raw_status();          // in counts
  apt::Status status_bits();         // MOT_REQ_STATUSBITS
  bool channel_enabled();
  void set_status_updates(bool on);
  std::uint64_t keepalives_sent() const { return keepalives_sent_; }
  std::uint64_t responses_seen() const { return responses_seen_; }  // HW_RESPONSE count
  // The latest status that arrived unsolicited (status updates), if any.
  std::optional<apt::Status> last_update() const { return last_update_; }
  const std::string& name() const { return name_; }

 private:
  void open();
  // Sends one frame whole, after the rest of any frame an earlier write cut short.
  void send(const apt::Frame& frame);
  // Writes bytes of one frame; when only a head of them goes out (PartialWriteError), keeps the
  // rest in unsent_ and throws DeviceError of the write's kind.
  void write_frame_bytes(std::span<const std::uint8_t> bytes);
  // The next frame within the deadline, or nullopt; throws DeviceError Protocol for a malformed
  // or truncated frame.
  std::optional<apt::Frame> receive(Clock::Duration deadline);
  // Sends a request and waits for one of the reply IDs; other frames go to `note`.
  apt::Frame request(const apt::Frame& frame, std::initializer_list<std::uint16_t> reply_ids);
  void note(const apt::Frame& frame);
  void keep_alive();
  StageStatus to_stage_status(const apt::Status& s) const;
  StageStatus wait_for_motion(std::uint16_t done_id, std::chrono::milliseconds timeout,
                              std::int32_t start_position, const char* what);
  std::int32_t to_counts(double deg) const;
  [[noreturn]] void fail(DeviceError::Kind kind, const std::string& what) const;

  UsbBus& bus_;
  AptStageConfig config_;
  std::shared_ptr<Clock> clock_;
  StageUnits units_;
  double counts_per_degree_ = 0;
  std::string name_;
  std::unique_ptr<ftdi::FtdiPort> port_;
  apt::FrameSplitter splitter_;
  std::vector<std::uint8_t> bytes_;
  std::vector<std::uint8_t> out_;
  // The tail of a frame whose head reached the controller when its write was cut short. The
  // controller's parser waits for exactly these bytes, so they go out before any other frame
  // (resending the whole frame would put its head in the stream twice). Kept across reopen():
  // the controller keeps its state when the USB side is reopened.
  std::vector<std::uint8_t> unsent_;
  bool updates_on_ = false;
  Clock::Duration last_ack_{};
  std::uint64_t keepalives_sent_ = 0, responses_seen_ = 0;
  std::optional<apt::Status> last_update_;
  std::optional<apt::Frame> pending_done_;  // a MOVE_COMPLETED / HOMED / STOPPED seen early
  // The position a started move left from (for the stall check of wait_move), if one was started.
  std::optional<std::int32_t> started_from_;
};

}  // namespace gonio::drivers
