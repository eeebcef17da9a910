// The APT stage: request / reply over the FTDI port, motion waits with timeouts and stall
// detection, status decoding, velocity units and the status-update keep-alive.
#include "gonio/drivers/apt_stage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace gonio::drivers {

namespace {

using namespace std::chrono_literals;

constexpr double kT = 2048.0 / 6e6;  // DC servo controller sampling interval, seconds
// Longest a profiled stop may take to decelerate, beyond the reply timeout.
constexpr std::chrono::milliseconds kProfiledStop{30000};

const std::vector<StageUnits>& units_table() {
  static const std::vector<StageUnits> table = {
      {"K10CR1", 409600.0 / 3.0, 53.68, 53.68 * 204.94e-6, false},
      {"PRM1-Z8", 1919.6418578623391, kT * 65536, kT * kT * 65536, true},
      // NR360 on a stepper controller: the velocity scales of the stepper family (uncertain).
      {"NR360", 75091.0, 53.68, 53.68 * 204.94e-6, false},
  };
  return table;
}

std::string format_deg(double deg) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f deg", deg);
  return buf;
}

}  // namespace

const StageUnits& stage_units(std::string_view model) {
  for (const auto& u : units_table())
    if (u.model == model) return u;
  std::string known;
  for (const auto& u : units_table()) known += (known.empty() ? "" : ", ") + u.model;
  throw Error("unknown stage model '" + std::string(model) + "' (known: " + known + ")");
}

std::vector<std::string> known_stage_models() {
  std::vector<std::string> out;
  for (const auto& u : units_table()) out.push_back(u.model);
  return out;
}

AptStage::AptStage(UsbBus& bus, AptStageConfig config, std::shared_ptr<Clock> clock)
    : bus_(bus),
      config_(std::move(config)),
      clock_(clock ? std::move(clock) : system_clock()),
      units_(stage_units(config_.stage_model)),
      counts_per_degree_(config_.counts_per_degree > 0 ? config_.counts_per_degree
                                                       : units_.counts_per_degree),
      name_("APT controller " + (config_.serial.empty() ? std::string("(any)") : config_.serial)) {
  if (!std::isfinite(counts_per_degree_) || counts_per_degree_ <= 0)
    throw Error(name_ + ": counts per degree must be positive");
  if (config_.log)
    splitter_.set_log([this](const std::string& s) { config_.log(name_ + ": " + s); });
  open();
}

AptStage::~AptStage() {
  if (!port_ || !updates_on_) return;
  try {
    send(apt::header_frame(apt::kHwStopUpdateMsgs, 0, 0, config_.destination));
  } catch (const DeviceError&) {
    // The device may be gone; nothing to tell anyone from a destructor.
  }
}

void AptStage::open() {
  auto transport = bus_.open(ftdi::kVid, ftdi::kAptPid, config_.serial);
  name_ = "APT controller " + transport->identity().describe();
  if (config_.serial.empty()) config_.serial = transport->identity().serial;
  port_ = std::make_unique<ftdi::FtdiPort>(std::move(transport), clock_, config_.port);
  port_->configure_for_apt();
  splitter_.clear();
  pending_done_.reset();
  started_from_.reset();
  const bool want_updates = updates_on_ || config_.status_updates;
  updates_on_ = false;
  if (want_updates) set_status_updates(true);
}

void AptStage::reopen() {
  port_.reset();
  open();
}

std::string AptStage::serial() const {
  return config_.serial;
}

void AptStage::fail(DeviceError::Kind kind, const std::string& what) const {
  throw DeviceError(kind, name_ + ": " + what);
}

void AptStage::send(const apt::Frame& frame) {
  if (!port_) fail(DeviceError::Kind::Disconnected, "not open");
  if (!unsent_.empty()) {
    // Bring the controller's stream back in step: it gets the interrupted frame whole, once.
    const std::vector<std::uint8_t> tail = std::move(unsent_);
    unsent_.clear();
    write_frame_bytes(tail);
    if (config_.log)
      config_.log(name_ + ": sent the last " + std::to_string(tail.size()) +
                  " bytes of a frame cut short earlier");
  }
  out_.clear();
  apt::append_frame(frame, out_);
  write_frame_bytes(out_);
}

void AptStage::write_frame_bytes(std::span<const std::uint8_t> bytes) {
  try {
    port_->write(bytes);
  } catch (const PartialWriteError& e) {
    const std::size_t sent = std::min(e.bytes_sent(), bytes.size());
    unsent_.assign(bytes.begin() + static_cast<std::ptrdiff_t>(sent), bytes.end());
    fail(e.kind(), std::string(e.what()) + "; the other " + std::to_string(unsent_.size()) +
                       " bytes of the frame go out before the next frame");
  }
}

void AptStage::keep_alive() {
  if (!updates_on_) return;
  const auto now = clock_->now();
  if (now - last_ack_ < std::chrono::nanoseconds(500ms)) return;
  last_ack_ = now;
  ++keepalives_sent_;
  send(apt::header_frame(apt::kMotAckDcStatusUpdate, 0, 0, config_.destination));
}

std::optional<apt::Frame> AptStage::receive(Clock::Duration deadline) {
  apt::Frame frame;
  std::string error;
  for (;;) {
    const auto r = splitter_.next(frame, error);
    if (r == apt::FrameSplitter::Result::Frame) return frame;
    if (r == apt::FrameSplitter::Result::Malformed) {
      splitter_.clear();
      fail(DeviceError::Kind::Protocol, "malformed APT frame: " + error);
    }
    const auto now = clock_->now();
    if (now >= deadline) {
      if (const std::size_t n = splitter_.buffered()) {
        splitter_.clear();
        fail(DeviceError::Kind::Protocol,
             "truncated APT frame (" + std::to_string(n) + " bytes, then nothing)");
      }
      return std::nullopt;
    }
    keep_alive();
    // With status updates on, wake at least every 250 ms for the keep-alive; otherwise one read
    // until the deadline (the port polls the same latency ticks either way).
    const auto slice =
        updates_on_ ? std::min<Clock::Duration>(deadline - now, 250ms) : deadline - now;
    bytes_.clear();
    try {
      port_->read_some(bytes_, std::chrono::duration_cast<std::chrono::milliseconds>(slice));
    } catch (const DeviceError& e) {
      if (e.kind() != DeviceError::Kind::Timeout) throw;
      continue;
    }
    splitter_.feed(bytes_);
  }
}

void AptStage::note(const apt::Frame& f) {
  switch (f.id) {
    case apt::kMotGetStatusUpdate:
    case apt::kMotGetDcStatusUpdate:
      try {
        last_update_ = apt::decode_status(f.id, f.payload());
      } catch (const apt::FormatError& e) {
        fail(DeviceError::Kind::Protocol, e.what());
      }
      break;
    case apt::kHwResponse:
      ++responses_seen_;
      if (config_.log) config_.log(name_ + ": HW_RESPONSE (ignored)");
      break;
    case apt::kHwRichResponse:
      if (config_.log) {
        try {
          config_.log(name_ + ": controller says: " + apt::decode_rich_response(f.payload()).notes);
        } catch (const apt::FormatError&) {
        }
      }
      break;
    case apt::kMotMoveCompleted:
    case apt::kMotMoveHomed:
    case apt::kMotMoveStopped:
      pending_done_ = f;
      break;
    default:
      if (config_.log) config_.log(name_ + ": ignored " + apt::message_name(f.id));
  }
}

apt::Frame AptStage::request(const apt::Frame& frame,
                             std::initializer_list<std::uint16_t> reply_ids) {
  send(frame);
  const auto deadline = clock_->now() + config_.reply_timeout;
  for (;;) {
    auto f = receive(deadline);
    if (!f)
      fail(DeviceError::Kind::Timeout, "no reply to " + apt::message_name(frame.id) + " within " +
                                           std::to_string(config_.reply_timeout.count()) + " ms");
    if (std::find(reply_ids.begin(), reply_ids.end(), f->id) != reply_ids.end()) return *f;
    note(*f);
  }
}

apt::HwInfo AptStage::hardware_info() {
  const auto f =
      request(apt::header_frame(apt::kHwReqInfo, 0, 0, config_.destination), {apt::kHwGetInfo});
  try {
    return apt::decode_hw_info(f.payload());
  } catch (const apt::FormatError& e) {
    fail(DeviceError::Kind::Protocol, e.what());
  }
}

StageInfo AptStage::info() {
  const apt::HwInfo hw = hardware_info();
  if (hw.channels < 1 || hw.channels > 16)
    fail(DeviceError::Kind::Protocol,
         "HW_GET_INFO reports " + std::to_string(hw.channels) + " channels");
  StageInfo out;
  out.serial = config_.serial.empty() ? std::to_string(hw.serial) : config_.serial;
  out.model = hw.model;
  out.firmware = hw.firmware();
  out.notes = hw.notes;
  out.channels = hw.channels;
  return out;
}

void AptStage::identify() {
  send(apt::header_frame(apt::kModIdentify, 0, 0, config_.destination));
}

bool AptStage::channel_enabled() {
  const auto f =
      request(apt::header_frame(apt::kModReqChanEnableState,
                                static_cast<std::uint8_t>(config_.channel), 0, config_.destination),
              {apt::kModGetChanEnableState});
  if (f.param2 != 1 && f.param2 != 2)
    fail(DeviceError::Kind::Protocol,
         "MOD_GET_CHANENABLESTATE with state " + std::to_string(f.param2));
  return f.param2 == 1;
}

void AptStage::enable(bool on) {
  send(apt::header_frame(apt::kModSetChanEnableState, static_cast<std::uint8_t>(config_.channel),
                         on ? 1 : 2, config_.destination));
  if (channel_enabled() != on)
    fail(DeviceError::Kind::Other, on ? "channel did not enable" : "channel did not disable");
}

apt::Status AptStage::raw_status() {
  const std::uint16_t id = units_.dc_servo ? apt::kMotReqDcStatusUpdate : apt::kMotReqStatusUpdate;
  const auto f = request(
      apt::header_frame(id, static_cast<std::uint8_t>(config_.channel), 0, config_.destination),
      {apt::kMotGetStatusUpdate, apt::kMotGetDcStatusUpdate});
  try {
    return apt::decode_status(f.id, f.payload());
  } catch (const apt::FormatError& e) {
    fail(DeviceError::Kind::Protocol, e.what());
  }
}

apt::Status AptStage::status_bits() {
  const auto f =
      request(apt::header_frame(apt::kMotReqStatusBits, static_cast<std::uint8_t>(config_.channel),
                                0, config_.destination),
              {apt::kMotGetStatusBits});
  try {
    return apt::decode_status(f.id, f.payload());
  } catch (const apt::FormatError& e) {
    fail(DeviceError::Kind::Protocol, e.what());
  }
}

StageStatus AptStage::to_stage_status(const apt::Status& s) const {
  using namespace apt::bits;
  StageStatus out;
  out.position_deg = s.position / counts_per_degree_;
  out.encoder_deg = s.encoder / counts_per_degree_;
  out.bits = s.bits;
  out.moving =
      (s.bits & (kMovingForward | kMovingReverse | kJoggingForward | kJoggingReverse | kHoming)) !=
      0;
  out.homed = (s.bits & kHomed) != 0;
  out.cw_limit = (s.bits & (kCwHardLimit | kCwSoftLimit)) != 0;
  out.ccw_limit = (s.bits & (kCcwHardLimit | kCcwSoftLimit)) != 0;
  out.error = (s.bits & (kPositionError | kInstrumentError | kError)) != 0;
  return out;
}

StageStatus AptStage::status() {
  return to_stage_status(raw_status());
}

std::int32_t AptStage::to_counts(double deg) const {
  const double counts = std::round(deg * counts_per_degree_);
  if (!std::isfinite(counts) || counts > std::numeric_limits<std::int32_t>::max() ||
      counts < std::numeric_limits<std::int32_t>::min())
    throw Error(name_ + ": " + std::to_string(deg) + " deg is beyond the controller's range");
  return static_cast<std::int32_t>(counts);
}

StageStatus AptStage::wait_for_motion(std::uint16_t done_id, std::chrono::milliseconds timeout,
                                      std::int32_t start_position, const char* what) {
  const auto deadline = clock_->now() + timeout;
  for (;;) {
    std::optional<apt::Frame> f;
    if (pending_done_) {
      f = pending_done_;
      pending_done_.reset();
    } else {
      f = receive(deadline);
    }
    if (!f) break;
    try {
      if (f->id == done_id) {
        if (apt::carries_status(f->id))
          return to_stage_status(apt::decode_status(f->id, f->payload()));
        return status();
      }
      if (f->id == apt::kMotMoveStopped) {
        const auto st = to_stage_status(apt::decode_status(f->id, f->payload()));
        if (st.cw_limit || st.ccw_limit)
          fail(DeviceError::Kind::Limit, std::string(what) + " stopped at the " +
                                             (st.cw_limit ? "CW" : "CCW") + " limit switch at " +
                                             format_deg(st.position_deg));
        fail(DeviceError::Kind::Other,
             std::string(what) + " was stopped at " + format_deg(st.position_deg));
      }
      if (f->id == apt::kHwRichResponse)
        fail(DeviceError::Kind::Other, std::string("controller refused the ") + what + ": " +
                                           apt::decode_rich_response(f->payload()).notes);
    } catch (const apt::FormatError& e) {
      fail(DeviceError::Kind::Protocol, e.what());
    }
    if (f->id == apt::kMotMoveCompleted || f->id == apt::kMotMoveHomed) continue;  // stale
    note(*f);
  }
  const apt::Status st = raw_status();
  const StageStatus now = to_stage_status(st);
  // No progress: still moving without moving, or a homing that never set the homed flag. A stage
  // that homed in place (it was already at home) and whose completion message was lost is not
  // stalled: that is a timeout, which callers may retry.
  if (st.position == start_position &&
      (now.moving || (done_id == apt::kMotMoveHomed && !now.homed)))
    fail(DeviceError::Kind::Stalled,
         std::string(what) + " made no progress in " + std::to_string(timeout.count()) +
             " ms: the motor is stalled at " + format_deg(now.position_deg));
  fail(DeviceError::Kind::Timeout, std::string(what) + " did not complete within " +
                                       std::to_string(timeout.count()) + " ms (now at " +
                                       format_deg(now.position_deg) + ")");
}

void AptStage::home(std::chrono::milliseconds timeout) {
  const auto start = raw_status().position;
  pending_done_.reset();
  send(apt::header_frame(apt::kMotMoveHome, static_cast<std::uint8_t>(config_.channel), 0,
                         config_.destination));
  wait_for_motion(apt::kMotMoveHomed, timeout, start, "homing");
}

StageStatus AptStage::move_absolute(double deg, std::chrono::milliseconds timeout) {
  start_move_absolute(deg);
  return wait_move(timeout);
}

void AptStage::start_move_absolute(double deg) {
  const std::int32_t target = to_counts(deg);
  started_from_.reset();
  const auto start = raw_status().position;
  pending_done_.reset();
  send(apt::data_frame(apt::kMotMoveAbsolute, apt::encode_channel_value({config_.channel, target}),
                       config_.destination));
  // A null move cannot stall: compare against a position it could not have kept.
  started_from_ = target == start ? start + 1 : start;
}

StageStatus AptStage::wait_move(std::chrono::milliseconds timeout) {
  if (!started_from_) fail(DeviceError::Kind::Other, "no move to wait for");
  const std::int32_t from = *started_from_;
  started_from_.reset();
  return wait_for_motion(apt::kMotMoveCompleted, timeout, from, "move");
}

StageStatus AptStage::move_relative(double deg, std::chrono::milliseconds timeout) {
  const std::int32_t distance = to_counts(deg);
  const auto start = raw_status().position;
  pending_done_.reset();
  send(apt::data_frame(apt::kMotMoveRelative,
                       apt::encode_channel_value({config_.channel, distance}),
                       config_.destination));
  return wait_for_motion(apt::kMotMoveCompleted, timeout, distance == 0 ? start + 1 : start,
                         "move");
}

void AptStage::stop(bool immediate) {
  pending_done_.reset();
  started_from_.reset();
  send(apt::header_frame(apt::kMotMoveStop, static_cast<std::uint8_t>(config_.channel),
                         immediate ? 1 : 2, config_.destination));
  // A profiled stop answers once the motor has decelerated to rest: allow for that.
  const auto timeout = immediate ? config_.reply_timeout : config_.reply_timeout + kProfiledStop;
  const auto deadline = clock_->now() + timeout;
  for (;;) {
    auto f = receive(deadline);
    if (!f)
      fail(DeviceError::Kind::Timeout,
           std::string("no MOT_MOVE_STOPPED after ") + (immediate ? "an immediate" : "a profiled") +
               " stop within " + std::to_string(timeout.count()) + " ms");
    if (f->id == apt::kMotMoveStopped) return;
    if (f->id == apt::kMotMoveCompleted || f->id == apt::kMotMoveHomed) continue;  // too late
    note(*f);
  }
}

void AptStage::set_velocity(double max_velocity, double acceleration) {
  if (!(max_velocity > 0) || !(acceleration > 0) || !std::isfinite(max_velocity) ||
      !std::isfinite(acceleration))
    throw Error(name_ + ": velocity and acceleration must be positive");
  const double v = max_velocity * counts_per_degree_ * units_.velocity_scale;
  const double a = acceleration * counts_per_degree_ * units_.acceleration_scale;
  constexpr double kMax = std::numeric_limits<std::int32_t>::max();
  if (v > kMax || a > kMax)
    throw Error(name_ + ": velocity or acceleration beyond the controller's range");
  apt::VelParams p;
  p.channel = config_.channel;
  p.min_velocity = 0;
  p.acceleration = static_cast<std::int32_t>(std::lround(a));
  p.max_velocity = static_cast<std::int32_t>(std::lround(v));
  send(apt::data_frame(apt::kMotSetVelParams, apt::encode_vel_params(p), config_.destination));
}

apt::VelParams AptStage::velocity_params() {
  const auto f =
      request(apt::header_frame(apt::kMotReqVelParams, static_cast<std::uint8_t>(config_.channel),
                                0, config_.destination),
              {apt::kMotGetVelParams});
  try {
    return apt::decode_vel_params(f.payload());
  } catch (const apt::FormatError& e) {
    fail(DeviceError::Kind::Protocol, e.what());
  }
}

void AptStage::set_status_updates(bool on) {
  send(apt::header_frame(on ? apt::kHwStartUpdateMsgs : apt::kHwStopUpdateMsgs, 0, 0,
                         config_.destination));
  updates_on_ = on;
  last_ack_ = clock_->now();
}

}  // namespace gonio::drivers
