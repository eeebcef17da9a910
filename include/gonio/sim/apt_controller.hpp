// A simulated K10CR1-like APT controller behind a simulated FTDI FT232 chip, as a UsbDeviceModel
// (host it on a SimulatedBus or under umockdev). The FTDI side checks and records the vendor
// requests it receives (baud, 8N1, flow control, RTS, latency) and frames every IN packet with
// the 2 status bytes, splitting long replies across 64-byte packets; bytes sent before the port
// is set up as APT requires are lost, as on a real serial line. The APT side answers the
// messages of apt.hpp and moves with a trapezoidal velocity / acceleration profile on the given
// Clock (use a VirtualClock: motion is then deterministic), homes, stops at limit switches, and
// can add backlash between the motor (position counter) and the output (encoder).
//
//   auto clock = std::make_shared<VirtualClock>();
//   auto sim = std::make_shared<SimAptController>(SimAptConfig{.serial = "55000001"}, clock);
//   bus.add(sim);
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "gonio/drivers/apt.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/drivers/usb.hpp"
#include "gonio/sim/faults.hpp"

namespace gonio::sim {

struct SimAptConfig {
  std::string serial = "55000001";
  std::string stage_model = "K10CR1";
  double counts_per_degree = 0;  // 0: from the stage model
  double max_velocity_deg_s = 10, acceleration_deg_s2 = 10;
  double home_velocity_deg_s = 10;
  double initial_deg = 0;  // where the motor starts (not homed)
  double backlash_deg = 0;
  std::optional<double> cw_limit_deg, ccw_limit_deg;  // hardware limit switches; none: rotation
  bool reply_dc_status = false;       // answer MOT_REQ_STATUSUPDATE with 0x0491 (some K-cubes)
  bool ack_with_hw_response = false;  // answer the keep-alive with HW_RESPONSE
  std::chrono::milliseconds update_period{100};
  std::uint16_t max_packet = 64;
  std::uint16_t bcd_device = 0x0600;  // FT232R
  FaultPlan faults;
};

struct FtdiRequestRecord {
  std::uint8_t request_type, request;
  std::uint16_t value, index;
};

class SimAptController final : public drivers::UsbDeviceModel {
 public:
  SimAptController(SimAptConfig config, std::shared_ptr<drivers::Clock> clock);

  drivers::UsbIdentity identity() const override;
  drivers::UsbEndpoints endpoints() const override;
  std::optional<std::size_t> control(std::uint8_t request_type, std::uint8_t request,
                                     std::uint16_t value, std::uint16_t index,
                                     std::span<std::uint8_t> data) override;
  void bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) override;
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t endpoint,
                                                   std::size_t max_length) override;
  // Now when a reply is waiting, else when the move under way completes or the next status
  // update is due; max() when nothing will come; std::nullopt while a limit switch could stop a
  // move earlier than its profile ends.
  std::optional<drivers::Clock::Duration> next_data_time() override;

  // For tests (thread-safe).
  std::vector<FtdiRequestRecord> ftdi_requests() const;
  bool port_ready() const;  // baud, 8N1, RTS/CTS and RTS as APT requires
  std::uint16_t latency_ms() const;
  double motor_deg() const;   // position counter in degrees, now
  double output_deg() const;  // where the output really is (encoder), now
  bool enabled() const;
  bool homed() const;
  std::uint64_t lost_bytes() const;  // bytes received before the port was set up
  std::uint64_t keepalives() const;  // MOT_ACK_DCSTATUSUPDATE received
  std::uint64_t updates_sent() const;
  std::uint64_t messages_sent() const;  // APT messages sent (the count faults refer to)
  std::uint64_t identifies() const;
  std::uint64_t transfers() const;
  double counts_per_degree() const { return counts_per_degree_; }
  void set_faults(const FaultPlan& faults);

 private:
  enum class Motion { Idle, Moving, Homing, Stopping };  // Stopping: a profiled stop

  void advance(drivers::Clock::Duration now);
  void handle(const drivers::apt::Frame& f);
  void send(const drivers::apt::Frame& f);
  drivers::apt::Status current_status() const;
  std::uint32_t status_bits() const;
  void start_move(double target_counts, double velocity, double acceleration, Motion kind);
  double profile_position(double t) const;  // motor counts at t seconds into the move
  double profile_speed(double t) const;     // counts/s at t seconds into the move
  double move_duration() const;
  void finish_motion(std::uint16_t id);
  void count_transfer();

  SimAptConfig config_;
  std::shared_ptr<drivers::Clock> clock_;
  drivers::StageUnits units_;
  double counts_per_degree_;
  mutable std::mutex mutex_;

  // FTDI side.
  std::vector<FtdiRequestRecord> requests_log_;
  std::uint16_t baud_value_ = 0x4138, baud_index_ = 0;  // 9600 baud at power-up
  std::uint16_t data_format_ = 0x0008, flow_ = 0, latency_ = 16;
  bool rts_ = false;
  std::uint64_t lost_bytes_ = 0;
  std::deque<std::uint8_t> tx_;  // bytes waiting for the host
  drivers::apt::FrameSplitter rx_;
  std::uint64_t transfers_ = 0;

  // APT side.
  bool enabled_ = true;
  bool homed_ = false;
  double motor_ = 0;  // counts
  double lag_ = 0;    // motor - output, within +/- backlash / 2
  Motion motion_ = Motion::Idle;
  double move_start_s_ = 0, move_from_ = 0, move_to_ = 0, move_v_ = 0, move_a_ = 0;
  double move_lag0_ = 0;
  bool limit_hit_ = false;
  std::uint32_t limit_bits_ = 0;
  drivers::apt::VelParams vel_;
  drivers::apt::HomeParams home_;
  bool updates_ = false;
  double last_update_s_ = 0, last_ack_s_ = 0;
  std::uint64_t keepalives_ = 0, updates_sent_ = 0, messages_ = 0, identifies_ = 0;
};

}  // namespace gonio::sim
