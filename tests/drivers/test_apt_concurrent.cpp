// Moves on the simulated K10CR1 through the full stack on a virtual clock: several stages moving
// at once (start, then wait), and the port skipping the polls a simulated controller says would
// come back empty, which must land on exactly the clock tick and state that polling every latency
// period reaches.
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "gonio/drivers/apt_stage.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/sim_bus.hpp"
#include "gonio/sim/virtual_clock.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

// A transport that forwards everything but the simulated device's next_data_time(), as real
// hardware behaves: the port then polls every latency period.
class PollingTransport final : public UsbTransport {
 public:
  explicit PollingTransport(std::unique_ptr<UsbTransport> inner) : inner_(std::move(inner)) {}
  const UsbIdentity& identity() const override { return inner_->identity(); }
  UsbEndpoints endpoints() const override { return inner_->endpoints(); }
  std::size_t control(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                      std::uint16_t index, std::span<std::uint8_t> data,
                      std::chrono::milliseconds timeout) override {
    return inner_->control(type, request, value, index, data, timeout);
  }
  void bulk_write(std::uint8_t ep, std::span<const std::uint8_t> data,
                  std::chrono::milliseconds timeout) override {
    inner_->bulk_write(ep, data, timeout);
  }
  std::size_t bulk_read(std::uint8_t ep, std::span<std::uint8_t> buffer,
                        std::chrono::milliseconds timeout) override {
    return inner_->bulk_read(ep, buffer, timeout);
  }
  void clear_halt(std::uint8_t ep) override { inner_->clear_halt(ep); }

 private:
  std::unique_ptr<UsbTransport> inner_;
};

class PollingBus final : public UsbBus {
 public:
  explicit PollingBus(SimulatedBus& inner) : inner_(inner) {}
  std::vector<UsbIdentity> list() override { return inner_.list(); }
  std::unique_ptr<UsbTransport> open(std::uint16_t vid, std::uint16_t pid,
                                     const std::string& serial) override {
    return std::make_unique<PollingTransport>(inner_.open(vid, pid, serial));
  }

 private:
  SimulatedBus& inner_;
};

struct Rig {
  Rig(bool polling, SimAptConfig config, AptStageConfig stage_config)
      : clock(std::make_shared<VirtualClock>()), bus(clock), polling_bus(bus) {
    sim = std::make_shared<SimAptController>(config, clock);
    bus.add(sim);
    stage_config.serial = config.serial;
    stage = std::make_unique<AptStage>(
        polling ? static_cast<UsbBus&>(polling_bus) : static_cast<UsbBus&>(bus), stage_config,
        clock);
  }
  std::shared_ptr<VirtualClock> clock;
  SimulatedBus bus;
  PollingBus polling_bus;
  std::shared_ptr<SimAptController> sim;
  std::unique_ptr<AptStage> stage;
};

// The same script on a rig that polls every tick and on one that skips: identical clock times
// and positions after every step, and far fewer transfers when skipping.
void expect_same_as_polling(const SimAptConfig& config, const AptStageConfig& stage_config,
                            std::uint64_t min_saving) {
  Rig polled(true, config, stage_config), skipped(false, config, stage_config);
  std::vector<std::function<StageStatus(AptStage&)>> script = {
      [](AptStage& s) { return s.move_absolute(45, 30s); },
      [](AptStage& s) { return s.move_absolute(-30.3, 30s); },
      [](AptStage& s) { return s.move_absolute(-30.3, 30s); },  // a null move
      [](AptStage& s) { return s.move_relative(0.001, 30s); },
      [](AptStage& s) {
        s.home(60s);
        return s.status();
      },
      [](AptStage& s) {
        s.start_move_absolute(12.5);
        return s.wait_move(30s);
      },
  };
  for (std::size_t k = 0; k < script.size(); ++k) {
    const StageStatus a = script[k](*polled.stage);
    const StageStatus b = script[k](*skipped.stage);
    EXPECT_EQ(polled.clock->now().count(), skipped.clock->now().count()) << "step " << k;
    EXPECT_EQ(a.encoder_deg, b.encoder_deg) << "step " << k;
    EXPECT_EQ(a.position_deg, b.position_deg) << "step " << k;
    EXPECT_EQ(a.bits, b.bits) << "step " << k;
  }
  EXPECT_EQ(polled.sim->messages_sent(), skipped.sim->messages_sent());
  EXPECT_EQ(polled.sim->updates_sent(), skipped.sim->updates_sent());
  EXPECT_EQ(polled.stage->keepalives_sent(), skipped.stage->keepalives_sent());
  EXPECT_GT(polled.sim->transfers(), min_saving * skipped.sim->transfers())
      << polled.sim->transfers() << " transfers polling, " << skipped.sim->transfers()
      << " skipping";
}

TEST(AptPolling, SkippedPollsLandOnTheSameTickAsPolling) {
  expect_same_as_polling({}, {}, 20);
}

TEST(AptPolling, SkippedPollsKeepStatusUpdatesAndKeepAlivesAsPolling) {
  AptStageConfig stage_config;
  stage_config.status_updates = true;  // an update every 100 ms, a keep-alive every 500 ms
  expect_same_as_polling({}, stage_config, 2);
}

TEST(AptPolling, ALimitSwitchIsSeenWhenPollingEveryTick) {
  SimAptConfig config;
  config.cw_limit_deg = 20;
  Rig polled(true, config, {}), skipped(false, config, {});
  for (Rig* r : {&polled, &skipped}) {
    try {
      r->stage->move_absolute(45, 30s);
      ADD_FAILURE() << "the move ran through the limit switch";
    } catch (const DeviceError& e) {
      EXPECT_EQ(e.kind(), DeviceError::Kind::Limit) << e.what();
    }
  }
  EXPECT_EQ(polled.clock->now().count(), skipped.clock->now().count());
}

TEST(AptPolling, ALostCompletionStillTimesOutAtTheDeadline) {
  SimAptConfig config;
  config.faults.drop_reply_at = {2};  // #1 the status before the move, #2 MOVE_COMPLETED
  Rig polled(true, config, {}), skipped(false, config, {});
  for (Rig* r : {&polled, &skipped}) {
    try {
      r->stage->move_absolute(5, 3s);
      ADD_FAILURE() << "expected a timeout";
    } catch (const DeviceError& e) {
      EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout) << e.what();
    }
  }
  EXPECT_EQ(polled.clock->now().count(), skipped.clock->now().count());
  EXPECT_GE(skipped.clock->now(), Clock::Duration(3s));
}

TEST(AptConcurrentMoves, StagesStartedTogetherTakeTheLongestMove) {
  auto clock = std::make_shared<VirtualClock>();
  SimulatedBus bus(clock);
  std::vector<std::unique_ptr<AptStage>> stages;
  for (const char* serial : {"55000001", "55000002", "55000003"}) {
    SimAptConfig c;
    c.serial = serial;
    bus.add(std::make_shared<SimAptController>(c, clock));
  }
  for (const char* serial : {"55000001", "55000002", "55000003"})
    stages.push_back(std::make_unique<AptStage>(bus, AptStageConfig::for_serial(serial), clock));
  // 10 deg/s, 10 deg/s^2: 45 deg in 5.5 s, 20 deg in 3 s, 5 deg in 2 sqrt(0.5) s.
  const double targets[] = {20, 45, -5};
  const auto t0 = clock->now();
  for (std::size_t k = 0; k < stages.size(); ++k) stages[k]->start_move_absolute(targets[k]);
  for (std::size_t k = 0; k < stages.size(); ++k) {
    const StageStatus s = stages[k]->wait_move(30s);
    EXPECT_NEAR(s.encoder_deg, targets[k], 1e-5);
    EXPECT_FALSE(s.moving);
  }
  const double elapsed = std::chrono::duration<double>(clock->now() - t0).count();
  EXPECT_NEAR(elapsed, 5.5, 0.01);  // not 5.5 + 3 + 1.4
  // One wait per start.
  try {
    stages[0]->wait_move(1s);
    ADD_FAILURE() << "a second wait found a move to wait for";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Other);
    EXPECT_NE(std::string(e.what()).find("55000001"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gonio
