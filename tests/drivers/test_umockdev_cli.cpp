// The gonio executable itself (`gonio devices`, `gonio stage`, `gonio sensor`) run as a child
// process under umockdev's preload library, so that its real libusb backend finds the simulated
// K10CR1 and PM100 served by this test process: output, exit codes (0 success, 1 device error,
// 2 usage) and the one-line messages naming a missing serial.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gonio/sim/apt_controller.hpp"
#include "test_pm100_rig.hpp"
#include "umockdev_harness.hpp"

#include "../test_files.hpp"

extern char** environ;

#ifdef GONIO_EXE
namespace gonio {
namespace {

using namespace gonio::drivers;
using namespace gonio::sim;

using gonio::test::slurp;

struct Outcome {
  int status = -1;  // exit code, or -1 when the process did not exit normally
  std::string out, err;
};

// Runs gonio with these arguments, its libusb seeing this process's umockdev testbed.
Outcome gonio(const std::vector<std::string>& args) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("gonio-cli-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string out_path = (dir / "out").string(), err_path = (dir / "err").string();
  std::vector<std::string> env_text;
  std::string asan = "ASAN_OPTIONS=verify_asan_link_order=0";
  for (char** e = environ; *e; ++e) {
    const std::string var(*e);
    if (var.rfind("ASAN_OPTIONS=", 0) == 0)
      asan = var + ":verify_asan_link_order=0";
    else if (var.rfind("LD_PRELOAD=", 0) != 0)
      env_text.push_back(var);
  }
  // A sanitizer build of gonio accepts the preload library ahead of its runtime.
  env_text.push_back(asan);
  env_text.emplace_back("LD_PRELOAD=libumockdev-preload.so.0");
  std::vector<char*> env, argv;
  for (auto& s : env_text) env.push_back(s.data());
  env.push_back(nullptr);
  std::string exe = GONIO_EXE;
  std::vector<std::string> arg_text = args;
  argv.push_back(exe.data());
  for (auto& a : arg_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  pid_t pid = 0;
  Outcome r;
  const int rc = posix_spawn(&pid, exe.c_str(), &actions, nullptr, argv.data(), env.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    r.err = std::string("cannot start ") + exe + ": " + std::strerror(rc);
    return r;
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) r.status = WEXITSTATUS(status);
  r.out = slurp(out_path);
  r.err = slurp(err_path);
  std::filesystem::remove_all(dir);
  return r;
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

class UmockdevCli : public test::UmockdevFixture {
 protected:
  void SetUp() override {
    test::UmockdevFixture::SetUp();
    // The child waits in real time: the stage moves on the steady clock, quickly.
    SimAptConfig stage;
    stage.serial = "55000001";
    stage.initial_deg = 0.5;
    stage.max_velocity_deg_s = 50;
    stage.acceleration_deg_s2 = 200;
    stage.home_velocity_deg_s = 50;
    sim_stage = std::make_shared<SimAptController>(stage, system_clock());
    bed().add_device(sim_stage);
    auto meter = test::meter_config("P0000001");
    meter.zero_duration = std::chrono::nanoseconds(0);
    meter_rig = std::make_unique<test::MeterRig>(meter);
    bed().add_device(meter_rig->meter);
  }
  std::shared_ptr<SimAptController> sim_stage;
  std::unique_ptr<test::MeterRig> meter_rig;
};

TEST_F(UmockdevCli, DevicesListsBothKinds) {
  const Outcome r = gonio({"devices"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(
      contains(r.out, "motion\t0403:faf0\t55000001\tThorlabs APT controller (FTDI) K10CR1\n"))
      << r.out;
  EXPECT_TRUE(contains(r.out, "radiometer\t1313:8072\tP0000001\tThorlabs PM100USB\n")) << r.out;
}

TEST_F(UmockdevCli, StageInfoMoveHomeStatus) {
  Outcome r = gonio({"stage", "--serial", "55000001", "info"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "model: K10CR1\n")) << r.out;
  EXPECT_TRUE(contains(r.out, "serial: 55000001\n")) << r.out;
  r = gonio({"stage", "--serial", "55000001", "move", "2.5"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "position: 2.5000 deg\n")) << r.out;
  EXPECT_NEAR(sim_stage->motor_deg(), 2.5, 1e-5);
  r = gonio({"stage", "--serial", "55000001", "home"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "homed\n")) << r.out;
  EXPECT_TRUE(contains(r.out, "homed: yes\n")) << r.out;
  EXPECT_TRUE(sim_stage->homed());
  r = gonio({"stage", "--serial", "55000001", "status"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "position: 0.0000 deg\nencoder: 0.0000 deg\nmoving: no\n")) << r.out;
}

TEST_F(UmockdevCli, StageErrorsAndUsage) {
  Outcome r = gonio({"stage", "--serial", "55999999", "status"});
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_EQ(r.err, "gonio: USB device 0403:faf0 55999999 not found (is it plugged in?)\n");
  r = gonio({"stage", "--serial", "55000001", "move"});
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(contains(r.err, "exactly one angle")) << r.err;
  r = gonio({"stage", "--serial", "55000001", "spin"});
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(contains(r.err, "unknown action 'spin'")) << r.err;
  r = gonio({"stage", "info"});  // --serial is required
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(contains(r.err, "--serial")) << r.err;
  EXPECT_NEAR(sim_stage->motor_deg(), 0.5, 1e-9);  // nothing moved
}

TEST_F(UmockdevCli, SensorInfoReadZero) {
  Outcome r = gonio({"sensor", "--serial", "P0000001", "info"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "serial:       P0000001\n")) << r.out;
  r = gonio({"sensor", "--serial", "P0000001", "read", "--wavelength", "465"});
  ASSERT_EQ(r.status, 0) << r.err;
  char expected[48];
  std::snprintf(expected, sizeof expected, "%.9g W\n",
                1e-3 * 0.2 / kPi * std::cos(deg_to_rad(40)) * 1e-3);
  EXPECT_EQ(r.out, expected);
  r = gonio({"sensor", "--serial", "P0000001", "zero"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "dark zero of channel 1 done")) << r.out;
  EXPECT_GT(meter_rig->meter->zero_offset(0), 0.0);
}

TEST_F(UmockdevCli, SensorErrorsAndUsage) {
  Outcome r = gonio({"sensor", "--serial", "P9999999", "read"});
  EXPECT_EQ(r.status, 1);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_TRUE(
      contains(r.err, "gonio: no PM100-class power meter with serial P9999999 is connected"))
      << r.err;
  EXPECT_TRUE(contains(r.err, "found: P0000001")) << r.err;  // what is there instead
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  r = gonio({"sensor", "--serial", "P0000001", "dance"});
  EXPECT_EQ(r.status, 2);
  r = gonio({"sensor", "read"});
  EXPECT_EQ(r.status, 2);
}

}  // namespace
}  // namespace gonio
#endif  // GONIO_EXE
