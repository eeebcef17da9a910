// The session's fault policy on a fake clock with scripted throwing devices: timeouts and
// malformed replies retried after back-offs that double (checked against hand-computed waits),
// the retry budget, a disconnect reopening the device (settings put back) and retrying, a reopen
// that keeps failing, limits, stalls and other kinds ending the session, over-range readings
// handed back untouched; and every DeviceError kind has a name of its own.
#include <gtest/gtest.h>

#include <chrono>
#include <deque>
#include <filesystem>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../test_files.hpp"
#include "fault_policy.hpp"
#include "gonio/drivers/devices.hpp"

using namespace gonio::drivers;
using namespace gonio::acquisition;

namespace gonio {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Kind = DeviceError::Kind;

// Time passes only in sleep_for, which records each wait.
class FakeClock final : public Clock {
 public:
  Duration now() const override { return now_; }
  void sleep_for(Duration d) override {
    sleeps.push_back(std::chrono::duration_cast<std::chrono::milliseconds>(d));
    now_ += d;
  }
  std::vector<std::chrono::milliseconds> sleeps;

 private:
  Duration now_{0};
};

// A meter whose readings throw the scripted kinds in turn, then read 1 W; its reopens throw the
// scripted kinds in turn, then succeed.
class ThrowingMeter final : public Radiometer {
 public:
  std::deque<Kind> reading_faults, reopen_faults;
  int readings = 0, reopens = 0;

  RadiometerInfo info() override { return {}; }
  int channel_count() const override { return 1; }
  void set_wavelength(int, double) override {}
  void set_averaging(int, int) override {}
  void set_range(int, double) override {}
  void set_auto_range(int, bool) override {}
  double range(int) override { return 1e-6; }
  void zero(int) override {}
  double read_power(int) override {
    ++readings;
    throw_next(reading_faults, "reading");
    return 1.0;
  }
  void reopen() override {
    ++reopens;
    throw_next(reopen_faults, "reopen");
  }
  std::string serial() const override { return "P0000042"; }

 private:
  static void throw_next(std::deque<Kind>& faults, const std::string& what) {
    if (faults.empty()) return;
    const Kind k = faults.front();
    faults.pop_front();
    throw DeviceError(k, "meter P0000042: scripted " + std::string(kind_name(k)) + " on " + what);
  }
};

class FaultPolicyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::scratch_dir("faultpolicy",
                             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    opts_.max_retries = 3;
    opts_.first_backoff = 20ms;
    opts_.max_reopens = 4;
    log_ = std::make_unique<acquisition::EventLog>(dir_ / "events.jsonl", clock_, 0);
    policy_ = std::make_unique<acquisition::FaultPolicy>(opts_, clock_, *log_, counters_);
    policy_->sample = 7;
  }
  void TearDown() override {
    log_.reset();
    fs::remove_all(dir_);
  }
  // The event log's lines so far.
  std::vector<std::string> events() {
    std::vector<std::string> lines;
    std::istringstream in(test::slurp(dir_ / "events.jsonl"));
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    return lines;
  }
  // One reading of `meter` through the policy, as the session's guarded meter makes it.
  double read(ThrowingMeter& meter) {
    acquisition::GuardedMeter guarded(meter, *policy_, "radiometer P0000042");
    guarded.after_reopen = [this](Radiometer&) { ++settings_restored_; };
    return guarded.read_power(0);
  }

  fs::path dir_;
  SessionOptions opts_;
  FakeClock clock_;
  FaultCounters counters_;
  std::unique_ptr<acquisition::EventLog> log_;
  std::unique_ptr<acquisition::FaultPolicy> policy_;
  int settings_restored_ = 0;
};

TEST_F(FaultPolicyTest, TimeoutsAreRetriedAfterDoublingBackOffs) {
  ThrowingMeter meter;
  meter.reading_faults = {Kind::Timeout, Kind::Timeout, Kind::Protocol};
  EXPECT_EQ(read(meter), 1.0);
  EXPECT_EQ(meter.readings, 4);
  // 20 ms, then 40 ms, then 80 ms: first_backoff * 2^(retry - 1).
  EXPECT_EQ(clock_.sleeps, (std::vector<std::chrono::milliseconds>{20ms, 40ms, 80ms}));
  EXPECT_EQ(clock_.now(), std::chrono::nanoseconds(140ms));
  EXPECT_EQ(counters_.faults, 3u);
  EXPECT_EQ(counters_.retries, 3u);
  EXPECT_EQ(counters_.reopens, 0u);
  const auto lines = events();
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NE(lines[0].find("; retry 1 after 20 ms"), std::string::npos) << lines[0];
  EXPECT_NE(lines[1].find("; retry 2 after 40 ms"), std::string::npos) << lines[1];
  EXPECT_NE(lines[2].find("; retry 3 after 80 ms"), std::string::npos) << lines[2];
  EXPECT_NE(lines[2].find("\"kind\":\"protocol\""), std::string::npos) << lines[2];
  EXPECT_NE(lines[0].find("\"sample\":7"), std::string::npos) << lines[0];
  EXPECT_NE(lines[0].find("\"operation\":\"reading\""), std::string::npos) << lines[0];
}

TEST_F(FaultPolicyTest, EachOperationHasItsOwnRetryBudget) {
  ThrowingMeter meter;
  meter.reading_faults = {Kind::Timeout, Kind::Timeout, Kind::Timeout};
  EXPECT_EQ(read(meter), 1.0);
  meter.reading_faults = {Kind::Timeout, Kind::Timeout, Kind::Timeout};
  EXPECT_EQ(read(meter), 1.0);
  EXPECT_EQ(clock_.sleeps,
            (std::vector<std::chrono::milliseconds>{20ms, 40ms, 80ms, 20ms, 40ms, 80ms}));
}

TEST_F(FaultPolicyTest, GivesUpAfterTheRetryBudget) {
  ThrowingMeter meter;
  meter.reading_faults = {Kind::Timeout, Kind::Timeout, Kind::Timeout, Kind::Timeout};
  try {
    read(meter);
    FAIL() << "no stop";
  } catch (const SessionStop& stop) {
    EXPECT_EQ(stop.message,
              "radiometer P0000042: reading timed out 4 times in a row (meter P0000042: scripted "
              "timeout on reading)");
  }
  EXPECT_EQ(meter.readings, 4);
  EXPECT_EQ(clock_.sleeps, (std::vector<std::chrono::milliseconds>{20ms, 40ms, 80ms}));
  EXPECT_EQ(counters_.faults, 4u);
  EXPECT_EQ(counters_.retries, 3u);
  EXPECT_EQ(events().size(), 4u);
}

TEST_F(FaultPolicyTest, NoRetriesMeansTheFirstMalformedReplyStops) {
  opts_.max_retries = 0;
  ThrowingMeter meter;
  meter.reading_faults = {Kind::Protocol};
  try {
    read(meter);
    FAIL() << "no stop";
  } catch (const SessionStop& stop) {
    EXPECT_NE(stop.message.find("reading got a malformed reply 1 times in a row"),
              std::string::npos)
        << stop.message;
  }
  EXPECT_TRUE(clock_.sleeps.empty());
}

TEST_F(FaultPolicyTest, ADisconnectReopensTheDeviceAndRetries) {
  ThrowingMeter meter;
  meter.reading_faults = {Kind::Disconnected};
  meter.reopen_faults = {Kind::NotFound, Kind::NotFound};  // two failed attempts, then it is back
  EXPECT_EQ(read(meter), 1.0);
  EXPECT_EQ(meter.readings, 2);
  EXPECT_EQ(meter.reopens, 3);
  EXPECT_EQ(settings_restored_, 1);  // only after the reopen that worked
  // A wait before each attempt: 20, 40, 80 ms.
  EXPECT_EQ(clock_.sleeps, (std::vector<std::chrono::milliseconds>{20ms, 40ms, 80ms}));
  EXPECT_EQ(counters_.reopens, 1u);
  EXPECT_EQ(counters_.faults, 3u);  // the disconnect and the two failed reopens
  EXPECT_EQ(counters_.retries, 0u);
  const auto lines = events();
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_NE(lines[0].find("; reopening by serial"), std::string::npos) << lines[0];
  EXPECT_NE(lines[1].find("reopen failed: "), std::string::npos) << lines[1];
  EXPECT_NE(lines[1].find("\"kind\":\"not found\""), std::string::npos) << lines[1];
  EXPECT_NE(lines[3].find("radiometer P0000042 reopened after 3 attempt(s)"), std::string::npos)
      << lines[3];
}

TEST_F(FaultPolicyTest, AReopenThatKeepsFailingStopsAfterMaxReopens) {
  ThrowingMeter meter;
  meter.reading_faults = {Kind::Disconnected};
  meter.reopen_faults = {Kind::NotFound, Kind::NotFound, Kind::NotFound, Kind::NotFound,
                         Kind::NotFound};
  try {
    read(meter);
    FAIL() << "no stop";
  } catch (const SessionStop& stop) {
    EXPECT_EQ(stop.message,
              "radiometer P0000042: could not be reopened after a disconnect (meter P0000042: "
              "scripted not found on reopen)");
  }
  EXPECT_EQ(meter.reopens, 4);
  EXPECT_EQ(settings_restored_, 0);
  EXPECT_EQ(clock_.sleeps, (std::vector<std::chrono::milliseconds>{20ms, 40ms, 80ms, 160ms}));
}

// The stage operations the session runs go through run() directly, with a reopen of their own.
TEST_F(FaultPolicyTest, LimitsStallsAndOtherKindsEndTheSessionAtOnce) {
  struct Case {
    Kind kind;
    std::string message;
  };
  const std::vector<Case> cases = {
      {Kind::Limit,
       "axis tau (stage 55000002): limit switch hit during move to 30 deg (stage: "
       "scripted)"},
      {Kind::Stalled, "axis tau (stage 55000002): stalled during move to 30 deg (stage: scripted)"},
      {Kind::Busy, "axis tau (stage 55000002): move to 30 deg failed (stage: scripted)"},
      {Kind::AccessDenied, "axis tau (stage 55000002): move to 30 deg failed (stage: scripted)"},
      {Kind::Other, "axis tau (stage 55000002): move to 30 deg failed (stage: scripted)"},
  };
  for (const Case& c : cases) {
    int attempts = 0, reopens = 0, described = 0;
    try {
      policy_->run(
          "axis tau (stage 55000002)",
          [&] {
            ++described;
            return std::string("move to 30 deg");
          },
          [&] {
            ++attempts;
            throw DeviceError(c.kind, "stage: scripted");
          },
          [&] { ++reopens; });
      FAIL() << kind_name(c.kind);
    } catch (const SessionStop& stop) {
      EXPECT_EQ(stop.message, c.message);
    }
    EXPECT_EQ(attempts, 1) << kind_name(c.kind);
    EXPECT_EQ(reopens, 0) << kind_name(c.kind);
    EXPECT_EQ(described, 1) << kind_name(c.kind);
  }
  EXPECT_TRUE(clock_.sleeps.empty());
  EXPECT_EQ(counters_.faults, cases.size());
}

TEST_F(FaultPolicyTest, AnOverRangeReadingGoesBackToTheCaller) {
  ThrowingMeter meter;
  meter.reading_faults = {Kind::OverRange};
  try {
    read(meter);
    FAIL() << "swallowed";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), Kind::OverRange);
  }
  EXPECT_EQ(meter.readings, 1);
  EXPECT_EQ(counters_.faults, 0u);  // the measurement loop counts its range changes
  EXPECT_TRUE(events().empty());
}

TEST_F(FaultPolicyTest, TheCommonPathFormatsNothing) {
  int described = 0;
  const int v = policy_->run(
      "axis omega (stage 55000001)",
      [&] {
        ++described;
        return std::string("status");
      },
      [] { return 5; }, [] {});
  EXPECT_EQ(v, 5);
  EXPECT_EQ(described, 0);
}

TEST(DeviceErrorKind, EveryKindHasADistinctName) {
  const std::vector<Kind> kinds = {
      Kind::Timeout,  Kind::Disconnected, Kind::Busy,    Kind::AccessDenied, Kind::NotFound,
      Kind::Protocol, Kind::Limit,        Kind::Stalled, Kind::OverRange,    Kind::Other};
  // Other is the last enumerator: the list above holds every kind.
  ASSERT_EQ(static_cast<std::size_t>(Kind::Other) + 1, kinds.size());
  std::set<std::string> names;
  for (Kind k : kinds) {
    const std::string name = kind_name(k);
    EXPECT_FALSE(name.empty());
    names.insert(name);
  }
  EXPECT_EQ(names.size(), kinds.size());
  EXPECT_STREQ(kind_name(Kind::OverRange), "saturation");
  EXPECT_STREQ(kind_name(Kind::Disconnected), "disconnect");
}

}  // namespace
}  // namespace gonio
