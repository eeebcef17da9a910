// The APT stage against the simulated K10CR1 over the in-process bus (full stack: stage, APT
// framing, FTDI packets, simulated bus, simulated controller), on a virtual clock: motion
// timing from the trapezoidal profile, homing, backlash, limits, stalls, timeouts, malformed
// replies, disconnects, the keep-alive and controller quirks.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gonio/drivers/apt_stage.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"
#include "partial_write_model.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

constexpr double kCpd = 409600.0 / 3.0;

struct SimRig {
  explicit SimRig(SimAptConfig config = {}, AptStageConfig stage_config = {})
      : clock(std::make_shared<VirtualClock>()), bus(clock) {
    sim = std::make_shared<SimAptController>(config, clock);
    bus.add(sim);
    if (stage_config.serial.empty()) stage_config.serial = config.serial;
    stage = std::make_unique<AptStage>(bus, stage_config, clock);
  }
  double elapsed_s(Clock::Duration since) const {
    return std::chrono::duration<double>(clock->now() - since).count();
  }
  std::shared_ptr<VirtualClock> clock;
  SimulatedBus bus;
  std::shared_ptr<SimAptController> sim;
  std::unique_ptr<AptStage> stage;
};

DeviceError::Kind error_kind(const std::function<void()>& f, std::string* message = nullptr) {
  try {
    f();
  } catch (const DeviceError& e) {
    if (message) *message = e.what();
    return e.kind();
  }
  ADD_FAILURE() << "expected a DeviceError";
  return DeviceError::Kind::Other;
}

TEST(StageUnits, KnownModels) {
  EXPECT_DOUBLE_EQ(stage_units("K10CR1").counts_per_degree, 136533.33333333334);
  EXPECT_DOUBLE_EQ(stage_units("PRM1-Z8").counts_per_degree, 1919.6418578623391);
  EXPECT_NEAR(stage_units("PRM1-Z8").velocity_scale, 2048.0 / 6e6 * 65536, 1e-12);
  EXPECT_DOUBLE_EQ(stage_units("NR360").counts_per_degree, 75091);
  EXPECT_THROW(stage_units("XYZ"), Error);
}

TEST(AptStage, InfoAndIdentify) {
  SimRig rig;
  EXPECT_TRUE(rig.sim->port_ready());
  const StageInfo info = rig.stage->info();
  EXPECT_EQ(info.serial, "55000001");
  EXPECT_EQ(info.model, "K10CR1");
  EXPECT_EQ(info.firmware, "3.1.4");
  EXPECT_EQ(info.channels, 1);
  rig.stage->identify();
  rig.stage->status();  // the identify needs no reply; a later request still works
  EXPECT_EQ(rig.sim->identifies(), 1u);
  EXPECT_DOUBLE_EQ(rig.stage->counts_per_degree(), kCpd);
}

TEST(AptStage, MoveFollowsTheTrapezoidalProfile) {
  SimRig rig;  // 10 deg/s, 10 deg/s^2
  const auto t0 = rig.clock->now();
  const StageStatus st = rig.stage->move_absolute(45, 30s);
  // 1 s up to speed (5 deg), 3.5 s cruising (35 deg), 1 s down (5 deg): 5.5 s.
  EXPECT_NEAR(rig.elapsed_s(t0), 5.5, 0.05);
  EXPECT_NEAR(st.position_deg, 45, 1 / kCpd);
  EXPECT_FALSE(st.moving);
  EXPECT_EQ(rig.stage->raw_status().position, 6144000);  // 45 * 409600 / 3
  // A short move never reaches full speed: 2 * sqrt(2 deg / 10 deg/s^2) = 0.894 s.
  const auto t1 = rig.clock->now();
  const StageStatus back = rig.stage->move_relative(-2, 30s);
  EXPECT_NEAR(rig.elapsed_s(t1), 2 * std::sqrt(0.2), 0.05);
  EXPECT_NEAR(back.position_deg, 43, 1 / kCpd);
  EXPECT_NEAR(rig.sim->motor_deg(), 43, 1 / kCpd);
}

TEST(AptStage, VelocityParametersInAptUnits) {
  SimRig rig;
  rig.stage->set_velocity(20, 40);
  const auto v = rig.stage->velocity_params();
  // 20 deg/s * 136533.33 counts/deg * 53.68; 40 deg/s^2 * 136533.33 * 53.68 * 204.94e-6.
  EXPECT_EQ(v.max_velocity, 146582187);
  EXPECT_EQ(v.acceleration, 60081);
  EXPECT_EQ(v.min_velocity, 0);
  const auto t0 = rig.clock->now();
  rig.stage->move_absolute(90, 30s);
  // 0.5 s to 20 deg/s (5 deg), 4 s for 80 deg, 0.5 s to stop: 5 s.
  EXPECT_NEAR(rig.elapsed_s(t0), 5.0, 0.05);
  EXPECT_THROW(rig.stage->set_velocity(-1, 10), Error);
}

TEST(AptStage, ImmediateStopHaltsAMove) {
  SimRig rig;  // 10 deg/s, 10 deg/s^2
  // The 90-degree move needs 10 s; after 2 s it is at about 15 deg and still going.
  EXPECT_EQ(error_kind([&] { rig.stage->move_absolute(90, 2s); }), DeviceError::Kind::Timeout);
  EXPECT_TRUE(rig.stage->status().moving);
  rig.stage->stop(true);
  const double at = rig.stage->status().position_deg;
  EXPECT_NEAR(at, 15, 0.5);
  EXPECT_FALSE(rig.stage->status().moving);
  rig.clock->advance(20s);  // nothing moves on afterwards
  const StageStatus later = rig.stage->status();
  EXPECT_FALSE(later.moving);
  EXPECT_DOUBLE_EQ(later.position_deg, at);
  EXPECT_NEAR(rig.sim->motor_deg(), at, 1 / kCpd);
  // The stage still moves normally after a stop.
  EXPECT_NEAR(rig.stage->move_absolute(20, 30s).position_deg, 20, 1 / kCpd);
}

TEST(AptStage, ProfiledStopDeceleratesToRest) {
  SimRig rig;
  EXPECT_EQ(error_kind([&] { rig.stage->move_absolute(90, 2s); }), DeviceError::Kind::Timeout);
  const double before = rig.stage->status().position_deg;
  const auto t0 = rig.clock->now();
  rig.stage->stop(false);
  // From 10 deg/s at 10 deg/s^2: 1 s and v^2 / 2a = 5 deg more before MOVE_STOPPED.
  EXPECT_NEAR(rig.elapsed_s(t0), 1.0, 0.05);
  const StageStatus st = rig.stage->status();
  EXPECT_FALSE(st.moving);
  EXPECT_NEAR(st.position_deg - before, 5, 0.1);
  // A stop while idle answers at once and changes nothing.
  rig.stage->stop(false);
  EXPECT_DOUBLE_EQ(rig.stage->status().position_deg, st.position_deg);
}

TEST(AptStage, HomesToZero) {
  SimAptConfig config;
  config.initial_deg = 20;
  SimRig rig(config);
  EXPECT_FALSE(rig.stage->status().homed);
  EXPECT_NEAR(rig.stage->status().position_deg, 20, 1e-5);
  const auto t0 = rig.clock->now();
  rig.stage->home(60s);
  EXPECT_NEAR(rig.elapsed_s(t0), 3.0, 0.05);  // 20 deg at 10 deg/s with 1 s ramps
  const auto st = rig.stage->status();
  EXPECT_TRUE(st.homed);
  EXPECT_EQ(st.position_deg, 0);
  EXPECT_TRUE(rig.sim->homed());
}

TEST(AptStage, BacklashShowsInTheEncoder) {
  SimAptConfig config;
  config.backlash_deg = 0.5;
  SimRig rig(config);
  auto st = rig.stage->move_absolute(10, 30s);
  EXPECT_NEAR(st.position_deg, 10, 1e-5);
  EXPECT_NEAR(st.encoder_deg, 9.75, 1e-5);  // the output trails by half the backlash
  st = rig.stage->move_absolute(5, 30s);
  EXPECT_NEAR(st.position_deg, 5, 1e-5);
  EXPECT_NEAR(st.encoder_deg, 5.25, 1e-5);
  EXPECT_NEAR(rig.sim->output_deg(), 5.25, 1e-5);
}

TEST(AptStage, LimitSwitchStopsTheMove) {
  SimAptConfig config;
  config.faults.limit_at_deg = 30;
  SimRig rig(config);
  std::string msg;
  EXPECT_EQ(error_kind([&] { rig.stage->move_absolute(50, 30s); }, &msg), DeviceError::Kind::Limit);
  EXPECT_NE(msg.find("CW limit"), std::string::npos) << msg;
  EXPECT_NE(msg.find("0403:faf0 55000001"), std::string::npos) << msg;
  const auto st = rig.stage->status();
  EXPECT_TRUE(st.cw_limit);
  EXPECT_NEAR(st.position_deg, 30, 1e-5);
  // Moving away releases the switch.
  const auto away = rig.stage->move_absolute(10, 30s);
  EXPECT_FALSE(away.cw_limit);
}

TEST(AptStage, StalledMotorIsReportedAsStalled) {
  SimAptConfig config;
  config.faults.stalled = true;
  SimRig rig(config);
  std::string msg;
  const auto t0 = rig.clock->now();
  EXPECT_EQ(error_kind([&] { rig.stage->move_absolute(10, 2s); }, &msg),
            DeviceError::Kind::Stalled);
  EXPECT_NEAR(rig.elapsed_s(t0), 2.0, 0.3);
  EXPECT_NE(msg.find("stalled"), std::string::npos) << msg;
}

TEST(AptStage, LostCompletionIsATimeout) {
  SimAptConfig config;
  config.faults.drop_reply_at = {2};  // #1 the status before the move, #2 MOVE_COMPLETED
  SimRig rig(config);
  EXPECT_EQ(error_kind([&] { rig.stage->move_absolute(5, 3s); }), DeviceError::Kind::Timeout);
  EXPECT_NEAR(rig.stage->status().position_deg, 5, 1e-5);  // the move did happen
}

TEST(AptStage, SilentControllerTimesOutNamingTheDevice) {
  SimAptConfig config;
  config.faults.mute = true;
  SimRig rig(config);
  std::string msg;
  EXPECT_EQ(error_kind([&] { rig.stage->info(); }, &msg), DeviceError::Kind::Timeout);
  EXPECT_NE(msg.find("0403:faf0 55000001"), std::string::npos) << msg;
  EXPECT_NE(msg.find("HW_REQ_INFO"), std::string::npos) << msg;
}

TEST(AptStage, CorruptAndTruncatedRepliesAreProtocolErrors) {
  SimAptConfig config;
  config.faults.corrupt_reply_at = {1};
  config.faults.truncate_reply_at = {2};
  SimRig rig(config);
  std::string msg;
  EXPECT_EQ(error_kind([&] { rig.stage->status(); }, &msg), DeviceError::Kind::Protocol);
  EXPECT_NE(msg.find("malformed"), std::string::npos) << msg;
  EXPECT_EQ(error_kind([&] { rig.stage->status(); }, &msg), DeviceError::Kind::Protocol);
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  EXPECT_NO_THROW(rig.stage->status());  // the stream recovers
}

TEST(AptStage, DisconnectThenReopenBySerial) {
  SimRig rig;
  rig.stage->move_absolute(3, 30s);
  FaultPlan plan;
  plan.disconnect_at_transfer = rig.sim->transfers() + 1;
  rig.sim->set_faults(plan);
  EXPECT_EQ(error_kind([&] { rig.stage->status(); }), DeviceError::Kind::Disconnected);
  EXPECT_FALSE(rig.sim->port_ready());  // the chip lost its settings
  rig.stage->reopen();
  EXPECT_TRUE(rig.sim->port_ready());
  EXPECT_NEAR(rig.stage->status().position_deg, 3, 1e-5);  // the controller kept its position

  rig.bus.unplug("55000001");
  EXPECT_EQ(error_kind([&] { rig.stage->status(); }), DeviceError::Kind::Disconnected);
  EXPECT_EQ(error_kind([&] { rig.stage->reopen(); }), DeviceError::Kind::NotFound);
  rig.bus.replug("55000001");
  rig.stage->reopen();
  EXPECT_NO_THROW(rig.stage->status());
}

TEST(AptStage, KeepAliveWhileStatusUpdatesAreOn) {
  SimAptConfig config;
  AptStageConfig stage_config;
  stage_config.status_updates = true;
  SimRig rig(config, stage_config);
  rig.stage->move_absolute(90, 30s);  // 10 s of virtual time
  EXPECT_GE(rig.stage->keepalives_sent(), 10u);
  EXPECT_EQ(rig.sim->keepalives(), rig.stage->keepalives_sent());
  // Updates kept coming for the whole move (they stop without the keep-alive).
  EXPECT_GE(rig.sim->updates_sent(), 90u);
  ASSERT_TRUE(rig.stage->last_update().has_value());
}

TEST(AptStage, UpdatesStopWithoutKeepAlive) {
  SimAptConfig config;
  AptStageConfig stage_config;
  stage_config.status_updates = true;
  SimRig rig(config, stage_config);
  rig.clock->advance(5s);  // nobody talks to the controller
  rig.stage->status();
  const auto sent = rig.sim->updates_sent();
  EXPECT_LE(sent, 2u);
}

TEST(AptStage, ToleratesDcStatusAndHwResponse) {
  SimAptConfig config;
  config.reply_dc_status = true;
  config.ack_with_hw_response = true;
  AptStageConfig stage_config;
  stage_config.status_updates = true;
  SimRig rig(config, stage_config);
  const auto st = rig.stage->move_absolute(12, 30s);
  EXPECT_NEAR(st.position_deg, 12, 1e-5);
  EXPECT_NEAR(rig.stage->status().position_deg, 12, 1e-5);
  EXPECT_GT(rig.stage->responses_seen(), 0u);
}

TEST(AptStage, DisabledChannelRefusesToMove) {
  SimRig rig;
  rig.stage->enable(false);
  EXPECT_FALSE(rig.sim->enabled());
  EXPECT_FALSE(rig.stage->channel_enabled());
  std::string msg;
  EXPECT_EQ(error_kind([&] { rig.stage->move_absolute(5, 5s); }, &msg), DeviceError::Kind::Other);
  EXPECT_NE(msg.find("channel disabled"), std::string::npos) << msg;
  rig.stage->enable(true);
  EXPECT_NEAR(rig.stage->move_absolute(5, 30s).position_deg, 5, 1e-5);
  rig.stage->stop(true);
  EXPECT_EQ(rig.stage->status_bits().bits & apt::bits::kEnabled, apt::bits::kEnabled);
}

TEST(AptStage, BytesBeforeThePortSetUpAreLost) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  auto sim = std::make_shared<SimAptController>(SimAptConfig{}, clock);
  bus.add(sim);
  auto t = bus.open(0x0403, 0xfaf0, "55000001");
  const auto req = apt::encode_frame(apt::header_frame(apt::kHwReqInfo, 0, 0));
  t->bulk_write(0x02, req, 100ms);
  EXPECT_EQ(sim->lost_bytes(), req.size());
  std::vector<std::uint8_t> buf(64);
  EXPECT_EQ(t->bulk_read(0x81, buf, 100ms), 2u);  // status bytes only: no reply
}

// Wraps the simulated controller and slips messages gonio does not know into the byte stream,
// each in a transfer of its own, ahead of the controller's next reply.
class UnknownMessages final : public UsbDeviceModel {
 public:
  explicit UnknownMessages(std::shared_ptr<SimAptController> inner) : inner_(std::move(inner)) {}
  UsbIdentity identity() const override { return inner_->identity(); }
  UsbEndpoints endpoints() const override { return inner_->endpoints(); }
  std::optional<std::size_t> control(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                                     std::uint16_t index, std::span<std::uint8_t> data) override {
    return inner_->control(type, request, value, index, data);
  }
  void bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) override {
    inner_->bulk_out(endpoint, data);
  }
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t endpoint,
                                                   std::size_t max_length) override {
    if (pending_.empty()) return inner_->bulk_in(endpoint, max_length);
    std::vector<std::uint8_t> packet{ftdi::kIdleModemStatus, ftdi::kIdleLineStatus};
    packet.insert(packet.end(), pending_.front().begin(), pending_.front().end());
    pending_.erase(pending_.begin());
    return packet;
  }
  void inject(std::vector<std::uint8_t> bytes) { pending_.push_back(std::move(bytes)); }

 private:
  std::shared_ptr<SimAptController> inner_;
  std::vector<std::vector<std::uint8_t>> pending_;
};

TEST(AptStage, UnknownMessagesAreSkippedAndLogged) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  auto sim = std::make_shared<SimAptController>(SimAptConfig{}, clock);
  auto model = std::make_shared<UnknownMessages>(sim);
  bus.add(model);
  std::vector<std::string> log;
  AptStageConfig config = AptStageConfig::for_serial("55000001");
  config.log = [&](const std::string& line) { log.push_back(line); };
  AptStage stage(bus, config, clock);
  model->inject(apt::encode_frame(apt::header_frame(0x0777, 1, 2, apt::kHost, apt::kUsbUnit)));
  const std::vector<std::uint8_t> data(20, 0xEE);
  model->inject(apt::encode_frame(apt::data_frame(0x0778, data, apt::kHost, apt::kUsbUnit)));
  EXPECT_NEAR(stage.move_absolute(4, 30s).position_deg, 4, 1 / kCpd);
  ASSERT_GE(log.size(), 2u);
  EXPECT_NE(log[0].find("skipped unknown APT message 0x0777"), std::string::npos) << log[0];
  EXPECT_NE(log[0].find("0403:faf0 55000001"), std::string::npos) << log[0];
  EXPECT_NE(log[1].find("0x0778 (20 data bytes)"), std::string::npos) << log[1];
  EXPECT_NEAR(stage.status().position_deg, 4, 1 / kCpd);
}

TEST(FaultPlan, EmptyOnlyWithoutFaults) {
  EXPECT_TRUE(FaultPlan{}.empty());
  FaultPlan p;
  p.drop_reply_at = {3};
  EXPECT_FALSE(p.empty());
  FaultPlan limit;
  limit.limit_at_deg = 45.5;
  EXPECT_FALSE(limit.empty());
  FaultPlan stalled;
  stalled.stalled = true;
  EXPECT_FALSE(stalled.empty());
}

// The in-process bus takes part of a write as libusb does: the rest of the frame follows, or the
// stage finishes the frame before it sends the next one.
TEST(AptStage, AMoveFrameTakenInPartArrivesWholeAndOnce) {
  for (const int refusals : {0, 1}) {
    SCOPED_TRACE(refusals);
    auto clock = std::make_shared<VirtualClock>();
    SimulatedBus bus(clock);
    auto sim = std::make_shared<SimAptController>(SimAptConfig{}, clock);
    auto model =
        std::make_shared<test::PartialWriteController>(sim, apt::kMotMoveAbsolute, 5, refusals);
    bus.add(model);
    AptStage stage(bus, AptStageConfig::for_serial("55000001"), clock);
    if (refusals > 0) {
      std::string message;
      EXPECT_EQ(error_kind([&] { stage.move_absolute(7, 30s); }, &message),
                DeviceError::Kind::Timeout);
      EXPECT_NE(message.find("after 5 of 12 bytes were sent"), std::string::npos) << message;
    }
    EXPECT_NEAR(stage.move_absolute(7, 30s).position_deg, 7, 1 / kCpd);
    EXPECT_TRUE(model->cut());
    EXPECT_NEAR(sim->motor_deg(), 7, 1 / kCpd);
    EXPECT_EQ(test::count_frames(model->received_frames(), apt::kMotMoveAbsolute),
              static_cast<std::size_t>(1 + refusals));
  }
}

}  // namespace
}  // namespace gonio
