// The APT stage through the real libusb backend against the simulated K10CR1 under umockdev:
// finding it by serial, the FTDI set-up values on the wire, a GET_INFO reply split across two
// 64-byte packets, moves and homing, read timeouts and their cancellation, a disconnect and
// reconnect, a move frame the controller's bulk OUT endpoint takes only in part, and the
// `gonio stage` / `gonio devices` logic (src/cli/device_commands.cpp, compiled in).
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "device_commands.hpp"
#include "gonio/drivers/apt_stage.hpp"
#include "gonio/drivers/libusb.hpp"
#include "gonio/sim/apt_controller.hpp"
#include "gonio/sim/virtual_clock.hpp"
#include "partial_write_model.hpp"
#include "umockdev_harness.hpp"

using namespace gonio::drivers;

namespace gonio {
namespace {

using namespace gonio::sim;

using namespace std::chrono_literals;

class UmockdevApt : public test::UmockdevFixture {
 protected:
  std::shared_ptr<SimAptController> add(SimAptConfig config = {}) {
    auto sim = std::make_shared<SimAptController>(config, clock);
    bed().add_device(sim);
    return sim;
  }
  std::shared_ptr<VirtualClock> clock = std::make_shared<VirtualClock>();
};

TEST_F(UmockdevApt, FindsTheControllerBySerialAndSetsUpThePort) {
  SimAptConfig other;
  other.serial = "27000002";
  add(other);
  auto sim = add();
  LibusbBus bus;
  AptStage stage(bus, AptStageConfig::for_serial("55000001"), clock);
  EXPECT_EQ(stage.serial(), "55000001");
  EXPECT_TRUE(sim->port_ready());
  const auto reqs = sim->ftdi_requests();
  ASSERT_GE(reqs.size(), 8u);
  EXPECT_EQ(reqs[0].request, 3);  // SET_BAUD_RATE 115200
  EXPECT_EQ(reqs[0].value, 0x001A);
  EXPECT_EQ(reqs[0].index, 0);
  EXPECT_EQ(reqs[1].request, 4);  // SET_DATA 8N1
  EXPECT_EQ(reqs[1].value, 0x0008);
  EXPECT_EQ(reqs[5].request, 2);  // SET_FLOW_CTRL RTS/CTS
  EXPECT_EQ(reqs[5].index & 0xFF00, 0x0100);
  EXPECT_EQ(reqs[6].value, 0x0202);  // RTS high
  EXPECT_EQ(sim->latency_ms(), 2);
}

TEST_F(UmockdevApt, GetInfoSplitAcrossTwo64BytePackets) {
  add();
  LibusbBus bus;
  AptStageConfig config;
  config.serial = "55000001";
  config.port.packets_per_read = 1;  // one 64-byte packet per bulk transfer
  AptStage stage(bus, config, clock);
  // 6 + 84 = 90 bytes: 62 in the first packet, 28 in the second.
  const StageInfo info = stage.info();
  EXPECT_EQ(info.model, "K10CR1");
  EXPECT_EQ(info.firmware, "3.1.4");
  EXPECT_EQ(info.channels, 1);
}

TEST_F(UmockdevApt, MovesAndHomes) {
  SimAptConfig config;
  config.initial_deg = 4;
  auto sim = add(config);
  LibusbBus bus;
  AptStage stage(bus, AptStageConfig::for_serial("55000001"), clock);
  const auto t0 = clock->now();
  stage.home(30s);
  EXPECT_TRUE(stage.status().homed);
  EXPECT_EQ(stage.status().position_deg, 0);
  const auto st = stage.move_absolute(3, 30s);
  EXPECT_NEAR(st.position_deg, 3, 1e-5);
  EXPECT_NEAR(sim->motor_deg(), 3, 1e-5);
  // Homing 4 deg and moving 3 deg at 10 deg/s with 10 deg/s^2 ramps: 2 * sqrt(0.4) + 2 * sqrt(0.3).
  const double expected = 2 * std::sqrt(0.4) + 2 * std::sqrt(0.3);
  EXPECT_NEAR(std::chrono::duration<double>(clock->now() - t0).count(), expected, 0.1);
}

TEST_F(UmockdevApt, ReadTimeoutCancelsTheUrb) {
  SimAptConfig config;
  config.faults.silent = true;  // bulk IN is never answered
  add(config);
  LibusbBus bus;
  AptStageConfig stage_config;
  stage_config.serial = "55000001";
  stage_config.reply_timeout = 40ms;
  auto system = system_clock();
  AptStage stage(bus, stage_config, system);
  const std::size_t before = bed().discarded_urbs();
  EXPECT_THROW(
      {
        try {
          stage.status();
        } catch (const DeviceError& e) {
          EXPECT_EQ(e.kind(), DeviceError::Kind::Timeout);
          throw;
        }
      },
      DeviceError);
  EXPECT_GT(bed().discarded_urbs(), before);
}

TEST_F(UmockdevApt, DisconnectAndReconnect) {
  auto sim = add();
  LibusbBus bus;
  AptStage stage(bus, AptStageConfig::for_serial("55000001"), clock);
  stage.move_absolute(2, 30s);
  FaultPlan plan;
  plan.disconnect_at_transfer = sim->transfers() + 1;
  sim->set_faults(plan);
  try {
    stage.status();
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::Disconnected);
    EXPECT_NE(std::string(e.what()).find("0403:faf0 55000001"), std::string::npos) << e.what();
  }
  bed().replug("55000001");
  stage.reopen();
  EXPECT_NEAR(stage.status().position_deg, 2, 1e-5);
}

// Runs a move as the session's fault policy does: a timeout or a malformed reply is retried.
StageStatus move_with_retries(AptStage& stage, double deg, int* failures) {
  for (int attempt = 0;; ++attempt) {
    try {
      return stage.move_absolute(deg, 30s);
    } catch (const DeviceError& e) {
      const bool retried =
          e.kind() == DeviceError::Kind::Timeout || e.kind() == DeviceError::Kind::Protocol;
      if (!retried || attempt == 3) throw;
      ++*failures;
    }
  }
}

TEST_F(UmockdevApt, AMoveFrameTakenInPartIsFinishedNotResent) {
  // The endpoint takes the first 3 of the 12 bytes of MOT_MOVE_ABSOLUTE, then times out; libusb
  // reports LIBUSB_ERROR_TIMEOUT with 3 bytes transferred.
  auto sim = std::make_shared<SimAptController>(SimAptConfig{}, clock);
  auto model = std::make_shared<test::PartialWriteController>(sim, apt::kMotMoveAbsolute, 3);
  bed().add_device(model);
  LibusbBus bus;
  AptStage stage(bus, AptStageConfig::for_serial("55000001"), clock);
  int failures = 0;
  const StageStatus st = move_with_retries(stage, 12, &failures);
  EXPECT_TRUE(model->cut());
  EXPECT_EQ(failures, 0);
  EXPECT_NEAR(st.position_deg, 12, 1e-5);
  EXPECT_NEAR(sim->motor_deg(), 12, 1e-5);
  const auto frames = model->received_frames();
  EXPECT_EQ(test::count_frames(frames, apt::kMotMoveAbsolute), 1u);
}

TEST_F(UmockdevApt, AWriteCutShortIsCompletedBeforeTheRetry) {
  // As above, and the transfer with the other 9 bytes is refused too: the write fails after 3
  // bytes. The retry must first finish that frame, never send its head again.
  auto sim = std::make_shared<SimAptController>(SimAptConfig{}, clock);
  auto model = std::make_shared<test::PartialWriteController>(sim, apt::kMotMoveAbsolute, 3, 1);
  bed().add_device(model);
  LibusbBus bus;
  AptStage stage(bus, AptStageConfig::for_serial("55000001"), clock);
  int failures = 0;
  const StageStatus st = move_with_retries(stage, 12, &failures);
  EXPECT_EQ(failures, 1);
  EXPECT_NEAR(st.position_deg, 12, 1e-5);
  EXPECT_NEAR(sim->motor_deg(), 12, 1e-5);
  // The interrupted frame (completed) and the retry's, both whole.
  const auto frames = model->received_frames();
  EXPECT_EQ(test::count_frames(frames, apt::kMotMoveAbsolute), 2u);
}

TEST_F(UmockdevApt, StageAndDevicesCommands) {
  add();
  LibusbBus bus;
  std::ostringstream out, err;
  EXPECT_EQ(cli::list_devices(bus, out, err), 1);
  EXPECT_EQ(out.str(), "motion\t0403:faf0\t55000001\tThorlabs APT controller (FTDI) K10CR1\n");
  std::ostringstream info;
  cli::run_stage_command(bus, {.serial = "55000001", .action = "info"}, info, clock);
  EXPECT_NE(info.str().find("model: K10CR1\n"), std::string::npos) << info.str();
  std::ostringstream moved;
  cli::run_stage_command(bus, {.serial = "55000001", .action = "move", .degrees = 1.5}, moved,
                         clock);
  EXPECT_NE(moved.str().find("position: 1.5000 deg\n"), std::string::npos) << moved.str();
  std::ostringstream missing;
  try {
    cli::run_stage_command(bus, {.serial = "55999999", .action = "status"}, missing, clock);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceError::Kind::NotFound);
    EXPECT_NE(std::string(e.what()).find("55999999"), std::string::npos);
  }
}

}  // namespace
}  // namespace gonio
