// The simulated APT controller: FTDI request checking and packet framing on the USB side, APT
// message handling and trapezoidal motion on a Clock on the controller side, fault injection.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

#include "gonio/core/motion_profile.hpp"
#include "gonio/drivers/ftdi.hpp"
#include "gonio/sim/apt_controller.hpp"

namespace gonio::sim {

namespace apt = drivers::apt;
namespace ftdi = drivers::ftdi;

namespace {

double seconds(drivers::Clock::Duration d) {
  return std::chrono::duration<double>(d).count();
}

std::int32_t to_i32(double counts) {
  const double r = std::round(counts);
  if (r > std::numeric_limits<std::int32_t>::max()) return std::numeric_limits<std::int32_t>::max();
  if (r < std::numeric_limits<std::int32_t>::min()) return std::numeric_limits<std::int32_t>::min();
  return static_cast<std::int32_t>(r);
}

bool contains(const std::vector<std::uint64_t>& v, std::uint64_t k) {
  return std::find(v.begin(), v.end(), k) != v.end();
}

}  // namespace

SimAptController::SimAptController(SimAptConfig config, std::shared_ptr<drivers::Clock> clock)
    : config_(std::move(config)),
      clock_(clock ? std::move(clock) : drivers::system_clock()),
      units_(drivers::stage_units(config_.stage_model)),
      counts_per_degree_(config_.counts_per_degree > 0 ? config_.counts_per_degree
                                                       : units_.counts_per_degree) {
  motor_ = config_.initial_deg * counts_per_degree_;
  vel_.channel = 1;
  vel_.min_velocity = 0;
  vel_.max_velocity =
      to_i32(config_.max_velocity_deg_s * counts_per_degree_ * units_.velocity_scale);
  vel_.acceleration =
      to_i32(config_.acceleration_deg_s2 * counts_per_degree_ * units_.acceleration_scale);
  home_.channel = 1;
  home_.direction = 2;
  home_.limit_switch = 1;
  home_.velocity = to_i32(config_.home_velocity_deg_s * counts_per_degree_ * units_.velocity_scale);
  home_.offset = 0;
}

drivers::UsbIdentity SimAptController::identity() const {
  drivers::UsbIdentity id;
  id.vid = ftdi::kVid;
  id.pid = ftdi::kAptPid;
  id.bcd_device = config_.bcd_device;
  id.serial = config_.serial;
  id.manufacturer = "Thorlabs";
  id.product = "Kinesis K10CR1 Rotary Stage (simulated)";
  id.interface_class = id.interface_subclass = id.interface_protocol = 0xFF;
  id.interface_number = 0;
  return id;
}

drivers::UsbEndpoints SimAptController::endpoints() const {
  return drivers::UsbEndpoints{0x02, 0x81, 0, config_.max_packet};
}

void SimAptController::count_transfer() {
  ++transfers_;
  if (config_.faults.disconnect_at_transfer != 0 &&
      transfers_ == config_.faults.disconnect_at_transfer) {
    // The chip re-enumerates: serial settings back to power-up, buffers lost.
    baud_value_ = 0x4138;
    baud_index_ = 0;
    flow_ = 0;
    rts_ = false;
    latency_ = 16;
    tx_.clear();
    delayed_.clear();
    rx_.clear();
    throw drivers::DeviceError(drivers::DeviceError::Kind::Disconnected,
                               "simulated APT controller " + config_.serial + " unplugged");
  }
}

std::optional<std::size_t> SimAptController::control(std::uint8_t type, std::uint8_t request,
                                                     std::uint16_t value, std::uint16_t index,
                                                     std::span<std::uint8_t> data) {
  std::lock_guard lock(mutex_);
  count_transfer();
  requests_log_.push_back({type, request, value, index});
  const bool out = type == ftdi::kRequestOut, in = type == ftdi::kRequestIn;
  const std::uint16_t port = index & 0xFF;
  const bool port_ok = port == 0 || port == 1;
  switch (request) {
    case ftdi::kReset:
      if (!out || !port_ok || value > 2) return std::nullopt;
      if (value == ftdi::kResetSio || value == ftdi::kPurgeRx) {
        tx_.clear();
        delayed_.clear();
      }
      if (value == ftdi::kResetSio || value == ftdi::kPurgeTx) rx_.clear();
      return 0;
    case ftdi::kModemCtrl:
      if (!out || !port_ok) return std::nullopt;
      if (value & 0x0200) rts_ = (value & 0x0002) != 0;
      return 0;
    case ftdi::kSetFlowCtrl:
      if (!out || !port_ok) return std::nullopt;
      flow_ = index & 0xFF00;
      return 0;
    case ftdi::kSetBaudRate:
      if (!out) return std::nullopt;
      baud_value_ = value;
      baud_index_ = index;
      return 0;
    case ftdi::kSetData:
      if (!out || !port_ok) return std::nullopt;
      data_format_ = value;
      return 0;
    case ftdi::kPollModemStatus:
      if (!in || data.size() < 2) return std::nullopt;
      data[0] = ftdi::kIdleModemStatus | ftdi::kModemCts;
      data[1] = ftdi::kIdleLineStatus;
      return 2;
    case ftdi::kSetLatencyTimer:
      if (!out || !port_ok || value < 1 || value > 255) return std::nullopt;
      latency_ = value;
      return 0;
    case ftdi::kGetLatencyTimer:
      if (!in || data.empty()) return std::nullopt;
      data[0] = static_cast<std::uint8_t>(latency_);
      return 1;
    default:
      return std::nullopt;
  }
}

void SimAptController::bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) {
  std::lock_guard lock(mutex_);
  count_transfer();
  if (endpoint != 0x02) return;
  advance(clock_->now());
  const bool ready = baud_value_ == 0x001A && baud_index_ == 0 && data_format_ == ftdi::kData8N1 &&
                     flow_ == ftdi::kFlowRtsCts && rts_;
  if (!ready) {  // wrong line settings: the controller sees noise
    lost_bytes_ += data.size();
    return;
  }
  rx_.feed(data);
  apt::Frame f;
  std::string error;
  for (;;) {
    const auto r = rx_.next(f, error);
    if (r == apt::FrameSplitter::Result::NeedMore) break;
    if (r == apt::FrameSplitter::Result::Frame) handle(f);  // malformed input is ignored
  }
}

std::optional<std::vector<std::uint8_t>> SimAptController::bulk_in(std::uint8_t endpoint,
                                                                   std::size_t max_length) {
  std::lock_guard lock(mutex_);
  count_transfer();
  if (config_.faults.silent || endpoint != 0x81) return std::nullopt;
  advance(clock_->now());
  std::vector<std::uint8_t> out;
  const std::size_t packet = config_.max_packet;
  if (max_length < 2) return out;
  out.reserve(std::min(max_length, tx_.size() + 2 * (tx_.size() / (packet - 2) + 1)));
  while (out.size() + 2 <= max_length) {
    out.push_back(ftdi::kIdleModemStatus | ftdi::kModemCts);
    out.push_back(ftdi::kIdleLineStatus);
    const std::size_t room = std::min(packet - 2, max_length - out.size());
    const std::size_t n = std::min(room, tx_.size());
    out.insert(out.end(), tx_.begin(), tx_.begin() + static_cast<std::ptrdiff_t>(n));
    tx_.erase(tx_.begin(), tx_.begin() + static_cast<std::ptrdiff_t>(n));
    if (n < packet - 2 || tx_.empty()) break;  // a short packet ends the transfer
  }
  return out;
}

std::optional<drivers::Clock::Duration> SimAptController::next_data_time() {
  std::lock_guard lock(mutex_);
  const auto now = clock_->now();
  advance(now);
  if (!tx_.empty()) return now;
  if (config_.faults.silent) return std::nullopt;
  drivers::Clock::Duration next = drivers::Clock::Duration::max();
  if (!delayed_.empty()) next = delayed_.front().first;
  // A microsecond early, so that rounding never skips the poll that would see the data.
  auto at = [](double s) {
    return std::chrono::floor<drivers::Clock::Duration>(std::chrono::duration<double>(s)) -
           std::chrono::microseconds(1);
  };
  if (motion_ != Motion::Idle && !config_.faults.stalled) {
    // A limit switch could end a move part-way: the host has to keep polling.
    if (motion_ != Motion::Homing &&
        (config_.cw_limit_deg || config_.ccw_limit_deg || config_.faults.limit_at_deg))
      return std::nullopt;
    next = std::min(next, at(move_start_s_ + move_duration()));
  }
  if (updates_) {
    // The next status update, or the moment the controller gives up on the host's keep-alives.
    next = std::min(next, at(last_update_s_ + seconds(config_.update_period)));
    next = std::min(next, at(last_ack_s_ + 1.0 + seconds(config_.update_period)));
  }
  return std::max(next, now);
}

// ---- APT side -------------------------------------------------------------------------------

void SimAptController::send(const apt::Frame& f) {
  ++messages_;
  const FaultPlan& faults = config_.faults;
  if (faults.mute || contains(faults.drop_reply_at, messages_)) return;
  std::vector<std::uint8_t> bytes = apt::encode_frame(f);
  if (contains(faults.corrupt_reply_at, messages_)) {
    if (f.has_data && f.length >= 4) {
      const auto n = static_cast<std::uint16_t>(f.length - 4);  // a wrong declared length
      bytes[2] = static_cast<std::uint8_t>(n);
      bytes[3] = static_cast<std::uint8_t>(n >> 8);
    } else {
      bytes[4] |= apt::kDataFlag;  // a header-only message that claims data
      bytes[2] = bytes[3] = 0;
    }
  }
  if (contains(faults.truncate_reply_at, messages_)) bytes.resize(bytes.size() / 2);
  if (delayed_.empty() && !delay_next_) {
    tx_.insert(tx_.end(), bytes.begin(), bytes.end());
    return;
  }
  // Behind a delayed message: in order, never before it.
  drivers::Clock::Duration at =
      clock_->now() + (delay_next_ ? drivers::Clock::Duration(config_.status_latency)
                                   : drivers::Clock::Duration::zero());
  if (!delayed_.empty()) at = std::max(at, delayed_.back().first);
  delayed_.emplace_back(at, std::move(bytes));
}

void SimAptController::send_status(const apt::Frame& f) {
  delay_next_ = config_.status_latency.count() > 0 && motion_ != Motion::Idle;
  send(f);
  delay_next_ = false;
}

void SimAptController::release_delayed(drivers::Clock::Duration now) {
  while (!delayed_.empty() && delayed_.front().first <= now) {
    const auto& bytes = delayed_.front().second;
    tx_.insert(tx_.end(), bytes.begin(), bytes.end());
    delayed_.pop_front();
  }
}

double SimAptController::move_duration() const {
  if (motion_ == Motion::Stopping) return move_v_ / move_a_;
  return profile_duration(std::abs(move_to_ - move_from_), move_v_, move_a_);
}

double SimAptController::profile_position(double t) const {
  const double distance = std::abs(move_to_ - move_from_);
  const double sign = move_to_ >= move_from_ ? 1.0 : -1.0;
  double s;
  if (motion_ == Motion::Stopping) {
    // Decelerating from move_v_ to rest: the distance left is v^2 / 2a.
    const double tc = std::clamp(t, 0.0, move_duration());
    s = std::min(distance, move_v_ * tc - 0.5 * move_a_ * tc * tc);
  } else {
    s = profile_distance(distance, move_v_, move_a_, t);
  }
  return move_from_ + sign * s;
}

double SimAptController::profile_speed(double t) const {
  const double total = move_duration();
  if (t <= 0 || t >= total) return motion_ == Motion::Stopping && t <= 0 ? move_v_ : 0;
  if (motion_ == Motion::Stopping) return move_v_ - move_a_ * t;
  const double distance = std::abs(move_to_ - move_from_);
  const double d_acc = move_v_ * move_v_ / (2 * move_a_);
  const double t_acc = 2 * d_acc >= distance ? total / 2 : move_v_ / move_a_;
  if (t < t_acc) return move_a_ * t;
  if (t <= total - t_acc) return move_a_ * t_acc;
  return move_a_ * (total - t);
}

void SimAptController::start_move(double target, double velocity, double acceleration,
                                  Motion kind) {
  move_start_ = clock_->now();
  move_start_s_ = seconds(move_start_);
  move_from_ = motor_;
  move_to_ = target;
  move_v_ = std::max(velocity, 1.0);
  move_a_ = std::max(acceleration, 1.0);
  move_lag0_ = lag_;
  motion_ = kind;
  limit_hit_ = false;
  // A move away from a limit releases its switch.
  if (target > motor_) limit_bits_ &= ~apt::bits::kCcwHardLimit;
  if (target < motor_) limit_bits_ &= ~apt::bits::kCwHardLimit;
  if (kind == Motion::Homing) homed_ = false;
}

void SimAptController::finish_motion(std::uint16_t id) {
  const auto status = current_status();
  send(apt::data_frame(id, apt::encode_status_update(status), apt::kHost, apt::kUsbUnit));
}

void SimAptController::advance(drivers::Clock::Duration now) {
  const double now_s = seconds(now);
  release_delayed(now);
  if (motion_ != Motion::Idle && !config_.faults.stalled) {
    // From the nanoseconds since the start: the same move gives the same positions whenever it
    // starts (a resumed session measures a sweep again, bit for bit).
    const double t = seconds(now - move_start_);
    const double total = move_duration();
    double p = profile_position(std::min(t, total));
    const double half = config_.backlash_deg * counts_per_degree_ / 2;
    bool stopped_at_limit = false;
    if (motion_ != Motion::Homing) {
      std::optional<double> cw, ccw;
      if (config_.cw_limit_deg) cw = *config_.cw_limit_deg * counts_per_degree_;
      if (config_.ccw_limit_deg) ccw = *config_.ccw_limit_deg * counts_per_degree_;
      if (auto l = config_.faults.limit_at_deg) {
        const double c = *l * counts_per_degree_;
        if (*l >= 0)
          cw = cw ? std::min(*cw, c) : c;
        else
          ccw = ccw ? std::max(*ccw, c) : c;
      }
      if (cw && move_to_ > move_from_ && p >= *cw && move_from_ < *cw) {
        p = *cw;
        limit_bits_ |= apt::bits::kCwHardLimit;
        stopped_at_limit = true;
      } else if (ccw && move_to_ < move_from_ && p <= *ccw && move_from_ > *ccw) {
        p = *ccw;
        limit_bits_ |= apt::bits::kCcwHardLimit;
        stopped_at_limit = true;
      }
    }
    motor_ = p;
    lag_ = std::clamp(move_lag0_ + (p - move_from_), -half, half);
    if (stopped_at_limit) {
      motion_ = Motion::Idle;
      limit_hit_ = true;
      finish_motion(apt::kMotMoveStopped);
    } else if (t >= total) {
      if (motion_ == Motion::Homing) {
        motion_ = Motion::Idle;
        motor_ = home_.offset;
        lag_ = 0;
        homed_ = true;
        send(apt::header_frame(apt::kMotMoveHomed, 1, 0, apt::kHost, apt::kUsbUnit));
      } else {
        const bool stopping = motion_ == Motion::Stopping;
        motion_ = Motion::Idle;
        motor_ = move_to_;
        finish_motion(stopping ? apt::kMotMoveStopped : apt::kMotMoveCompleted);
      }
    }
  }
  if (updates_) {
    if (now_s - last_ack_s_ > 1.0 + seconds(config_.update_period)) {
      updates_ = false;  // the host stopped acknowledging: the controller goes quiet
    } else if (now_s - last_update_s_ >= seconds(config_.update_period)) {
      last_update_s_ = now_s;
      ++updates_sent_;
      const auto s = current_status();
      if (config_.reply_dc_status || units_.dc_servo)
        send_status(apt::data_frame(apt::kMotGetDcStatusUpdate, apt::encode_dc_status_update(s),
                                    apt::kHost, apt::kUsbUnit));
      else
        send_status(apt::data_frame(apt::kMotGetStatusUpdate, apt::encode_status_update(s),
                                    apt::kHost, apt::kUsbUnit));
    }
  }
}

std::uint32_t SimAptController::status_bits() const {
  using namespace apt::bits;
  std::uint32_t b = kConnected | kPowerOk | limit_bits_;
  if (enabled_) b |= kEnabled;
  if (homed_) b |= kHomed;
  if (motion_ == Motion::Idle) {
    b |= kSettled;
  } else {
    b |= kActive | (move_to_ >= move_from_ ? kMovingForward : kMovingReverse);
    if (motion_ == Motion::Homing) b |= kHoming;
  }
  return b;
}

apt::Status SimAptController::current_status() const {
  apt::Status s;
  s.channel = 1;
  s.position = to_i32(motor_);
  s.encoder = to_i32(motor_ - lag_);
  s.bits = status_bits();
  s.has_position = true;
  return s;
}

void SimAptController::handle(const apt::Frame& f) {
  using namespace drivers::apt;
  const auto now_s = seconds(clock_->now());
  auto header_reply = [&](std::uint16_t id, std::uint8_t p1, std::uint8_t p2) {
    send(header_frame(id, p1, p2, kHost, kUsbUnit));
  };
  auto data_reply = [&](std::uint16_t id, const std::vector<std::uint8_t>& d) {
    send(data_frame(id, d, kHost, kUsbUnit));
  };
  const double velocity = vel_.max_velocity / units_.velocity_scale;   // counts/s
  const double accel = vel_.acceleration / units_.acceleration_scale;  // counts/s^2
  switch (f.id) {
    case kHwReqInfo: {
      HwInfo info;
      std::int32_t serial = 0;
      std::from_chars(config_.serial.data(), config_.serial.data() + config_.serial.size(), serial);
      info.serial = serial;
      info.model = config_.stage_model.substr(0, 8);
      info.type = 16;
      info.firmware_major = 3;
      info.firmware_interim = 1;
      info.firmware_minor = 4;
      info.notes = "simulated " + config_.stage_model + " APT controller";
      info.hw_version = 1;
      info.mod_state = 0;
      info.channels = 1;
      data_reply(kHwGetInfo, encode_hw_info(info));
      break;
    }
    case kHwStartUpdateMsgs:
      updates_ = true;
      last_ack_s_ = now_s;
      last_update_s_ = now_s - seconds(config_.update_period);
      break;
    case kHwStopUpdateMsgs:
      updates_ = false;
      break;
    case kModIdentify:
      ++identifies_;
      break;
    case kModSetChanEnableState:
      if (f.param2 == 1 || f.param2 == 2) enabled_ = f.param2 == 1;
      break;
    case kModReqChanEnableState:
      header_reply(kModGetChanEnableState, f.param1, enabled_ ? 1 : 2);
      break;
    case kMotSetPosCounter:
      if (motion_ == Motion::Idle) motor_ = decode_channel_value(f.payload()).value;
      break;
    case kMotReqPosCounter:
      data_reply(kMotGetPosCounter, encode_channel_value({1, to_i32(motor_)}));
      break;
    case kMotSetVelParams: {
      const auto v = decode_vel_params(f.payload());
      if (v.max_velocity > 0 && v.acceleration > 0) vel_ = v;
      break;
    }
    case kMotReqVelParams:
      data_reply(kMotGetVelParams, encode_vel_params(vel_));
      break;
    case kMotSetHomeParams: {
      const auto h = decode_home_params(f.payload());
      if (h.velocity > 0) home_ = h;
      break;
    }
    case kMotReqHomeParams:
      data_reply(kMotGetHomeParams, encode_home_params(home_));
      break;
    case kMotMoveHome:
      if (!enabled_) {
        data_reply(kHwRichResponse, encode_rich_response({kMotMoveHome, 1, "channel disabled"}));
        break;
      }
      start_move(0, home_.velocity / units_.velocity_scale, accel, Motion::Homing);
      break;
    case kMotMoveRelative:
    case kMotMoveAbsolute: {
      if (!enabled_) {
        data_reply(kHwRichResponse, encode_rich_response({f.id, 1, "channel disabled"}));
        break;
      }
      const auto cv = decode_channel_value(f.payload());
      const double target = f.id == kMotMoveAbsolute ? cv.value : motor_ + cv.value;
      start_move(target, velocity, accel, Motion::Moving);
      break;
    }
    case kMotMoveStop: {
      // param2 1: stop at once; 2: a profiled stop, decelerating at the set acceleration (the
      // MOVE_STOPPED reply comes once the motor is at rest). A homing always stops at once.
      const double t = seconds(clock_->now() - move_start_);
      const double v = motion_ == Motion::Idle ? 0 : profile_speed(t);
      if (f.param2 == 2 && motion_ != Motion::Homing && motion_ != Motion::Idle && v > 0 &&
          !config_.faults.stalled) {
        const double sign = move_to_ >= move_from_ ? 1.0 : -1.0;
        const double a = move_a_;
        move_start_ = clock_->now();
        move_start_s_ = seconds(move_start_);
        move_from_ = motor_;
        move_to_ = motor_ + sign * v * v / (2 * a);
        move_v_ = v;
        move_lag0_ = lag_;
        motion_ = Motion::Stopping;
        break;
      }
      motion_ = Motion::Idle;
      finish_motion(kMotMoveStopped);
      break;
    }
    case kMotReqStatusUpdate:
      if (config_.reply_dc_status)
        send_status(data_frame(kMotGetDcStatusUpdate, encode_dc_status_update(current_status()),
                               kHost, kUsbUnit));
      else
        send_status(data_frame(kMotGetStatusUpdate, encode_status_update(current_status()), kHost,
                               kUsbUnit));
      break;
    case kMotReqDcStatusUpdate:
      send_status(data_frame(kMotGetDcStatusUpdate, encode_dc_status_update(current_status()),
                             kHost, kUsbUnit));
      break;
    case kMotReqStatusBits:
      data_reply(kMotGetStatusBits, encode_status_bits(current_status()));
      break;
    case kMotAckDcStatusUpdate:
      ++keepalives_;
      last_ack_s_ = now_s;
      if (config_.ack_with_hw_response) header_reply(kHwResponse, 0, 0);
      break;
    default:
      break;  // messages a controller does not act on
  }
}

// ---- test accessors -------------------------------------------------------------------------

std::vector<FtdiRequestRecord> SimAptController::ftdi_requests() const {
  std::lock_guard lock(mutex_);
  return requests_log_;
}
bool SimAptController::port_ready() const {
  std::lock_guard lock(mutex_);
  return baud_value_ == 0x001A && baud_index_ == 0 && data_format_ == ftdi::kData8N1 &&
         flow_ == ftdi::kFlowRtsCts && rts_;
}
std::uint16_t SimAptController::latency_ms() const {
  std::lock_guard lock(mutex_);
  return latency_;
}
double SimAptController::motor_deg() const {
  std::lock_guard lock(mutex_);
  const_cast<SimAptController*>(this)->advance(clock_->now());
  return motor_ / counts_per_degree_;
}
bool SimAptController::moving() const {
  std::lock_guard lock(mutex_);
  const_cast<SimAptController*>(this)->advance(clock_->now());
  return motion_ != Motion::Idle && !config_.faults.stalled;
}
double SimAptController::output_deg() const {
  std::lock_guard lock(mutex_);
  const_cast<SimAptController*>(this)->advance(clock_->now());
  return (motor_ - lag_) / counts_per_degree_;
}
bool SimAptController::enabled() const {
  std::lock_guard lock(mutex_);
  return enabled_;
}
bool SimAptController::homed() const {
  std::lock_guard lock(mutex_);
  return homed_;
}
std::uint64_t SimAptController::lost_bytes() const {
  std::lock_guard lock(mutex_);
  return lost_bytes_;
}
std::uint64_t SimAptController::keepalives() const {
  std::lock_guard lock(mutex_);
  return keepalives_;
}
std::uint64_t SimAptController::updates_sent() const {
  std::lock_guard lock(mutex_);
  return updates_sent_;
}
std::uint64_t SimAptController::messages_sent() const {
  std::lock_guard lock(mutex_);
  return messages_;
}
std::uint64_t SimAptController::identifies() const {
  std::lock_guard lock(mutex_);
  return identifies_;
}
std::uint64_t SimAptController::transfers() const {
  std::lock_guard lock(mutex_);
  return transfers_;
}
void SimAptController::set_faults(const FaultPlan& faults) {
  std::lock_guard lock(mutex_);
  config_.faults = faults;
}

}  // namespace gonio::sim
