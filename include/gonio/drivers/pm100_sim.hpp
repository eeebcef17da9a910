// A simulated PM100-class power meter: the device side of USBTMC (bulk headers validated, replies
// framed and split across transfers, class requests including GET_CAPABILITIES, abort and clear)
// and the SCPI command set of the real meters with an error queue, for 1 or 3 channels. Readings
// come from a virtual optical bench plus the detector's dark offset and drift, shot and read
// noise and range-dependent saturation. Noise is a pure function of (seed, geometry, channel,
// index of the reading in the current run at that geometry; a run restarts when the geometry
// changes), never of how channels or readings interleave, or of timing. Faults are injected by
// configuration. Thread-safe: under umockdev the handlers run on another thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gonio/drivers/devices.hpp"
#include "gonio/drivers/optical_bench.hpp"
#include "gonio/drivers/usb.hpp"
#include "gonio/drivers/usbtmc.hpp"

namespace gonio {

// What goes wrong with one reply transfer.
enum class ReplyFault {
  NoReply,           // the meter never answers (the host times out and aborts)
  WrongTag,          // the header carries another bTag
  WrongMsgId,        // the header's MsgID is not DEV_DEP_MSG_IN
  OversizeTransfer,  // TransferSize larger than requested
  Truncated,         // the header announces more data than is sent
  Garbage,           // a well-framed reply whose text is not a number
};

struct Pm100SimFaults {
  // The k-th reply (1-based count of REQUEST_DEV_DEP_MSG_IN received) goes wrong this way.
  std::vector<std::pair<std::uint64_t, ReplyFault>> replies;
  // The meter drops off the bus at its k-th transfer (1-based; bulk OUT, bulk IN carrying data
  // and control transfers count) and stays off until reconnect(). 0: never.
  std::uint64_t disconnect_at_transfer = 0;
  // Every reading is over range.
  bool saturate = false;
};

struct Pm100SimConfig {
  UsbIdentity identity = default_identity();
  UsbEndpoints endpoints{0x02, 0x81, 0x83, 64};
  std::string firmware = "1.7.0";
  std::string sensor_idn = "S120C,00000001,01-Jan-2026,1,18,289";
  int channels = 1;  // 1 or 3 (any 1..8 works)
  // At most this many data bytes per reply transfer, besides the host's TransferSize (0: no
  // limit of its own); long answers then take several transfers.
  std::size_t max_reply_data = 0;
  // Power ranges in watts, ascending; auto range picks the smallest holding the signal.
  std::vector<double> ranges_w = {1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1};
  // A reading above range * this factor is over range (reported as 9.9E37).
  double over_range_factor = 1.1;
  double wavelength_nm = 635;  // initial wavelength of every channel
  double min_wavelength_nm = 400, max_wavelength_nm = 1100;
  // Clock time one averaged sample takes; a reading takes averaging * this.
  std::chrono::nanoseconds sample_time{0};
  std::chrono::nanoseconds zero_duration{std::chrono::milliseconds(50)};
  // What SENS:CORR:COLL:ZERO:STAT? reads when no zero adjustment runs (the other value while it
  // runs); real firmware differs on this.
  int zero_idle_value = 0;
  // Detector: dark offset and its linear drift with clock time, shot noise (variance
  // shot_noise_w * P) and read noise (sigma read_noise_rel * range), both divided by sqrt of the
  // averaging count.
  double dark_offset_w = 0;
  double dark_drift_w_per_s = 0;
  double shot_noise_w = 0;
  double read_noise_rel = 0;
  double responsivity_a_per_w = 0.5;  // for MEAS:CURR?
  std::uint64_t seed = 1;
  std::size_t error_queue_size = 10;
  std::size_t max_input = 64 * 1024;  // bytes of one command message
  Pm100SimFaults faults;

  static UsbIdentity default_identity();
};

struct Pm100SimStats {
  std::uint64_t transfers = 0;
  std::uint64_t requests_in = 0;  // REQUEST_DEV_DEP_MSG_IN received
  std::uint64_t messages = 0;     // complete command messages executed
  std::uint64_t aborts_in = 0, aborts_out = 0, clears = 0, capabilities = 0;
  std::uint64_t malformed = 0;  // bulk OUT transfers rejected
};

class SimulatedPm100 final : public UsbDeviceModel {
 public:
  SimulatedPm100(Pm100SimConfig config, std::shared_ptr<OpticalBench> bench,
                 std::shared_ptr<Clock> clock);

  UsbIdentity identity() const override;
  UsbEndpoints endpoints() const override;
  std::optional<std::size_t> control(std::uint8_t request_type, std::uint8_t request,
                                     std::uint16_t value, std::uint16_t index,
                                     std::span<std::uint8_t> data) override;
  void bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data) override;
  std::optional<std::vector<std::uint8_t>> bulk_in(std::uint8_t endpoint,
                                                   std::size_t max_length) override;

  // Plugs the meter back in after a disconnect (it powers up fresh: settings reset).
  void reconnect();
  bool disconnected() const;
  void set_faults(Pm100SimFaults faults);
  Pm100SimStats stats() const;

  // The settings as the meter holds them (0-based channel).
  double wavelength(int channel) const;
  int averaging(int channel) const;
  bool auto_range(int channel) const;
  double range(int channel) const;
  double zero_offset(int channel) const;

  // The reading the meter would give now without noise (for tests), in watts.
  double expected_reading(int channel) const;

  OpticalBench& bench() { return *bench_; }

 private:
  struct ChannelState {
    double wavelength_nm = 635;
    int averaging = 1;
    bool auto_range = true;
    std::size_t range_index = 0;
    double zero_offset_w = 0;
    std::chrono::nanoseconds zeroing_until{0};
    std::uint64_t last_key = 0;
    std::uint64_t repeat = 0;
    bool has_key = false;
    std::optional<double> fetched;
  };
  struct PendingRequest {
    std::uint8_t tag = 0;
    std::uint32_t max_size = 0;
    std::optional<ReplyFault> fault;
  };

  void count_transfer();
  void reset_state();
  void execute_message(std::string_view message);
  void execute(std::string_view command);
  void push_error(int code, std::string_view text);
  void answer(std::string text);
  void answer_number(double value);
  double measure(std::size_t channel);
  double true_detector_power(const ChannelState& ch, std::size_t channel) const;
  std::size_t auto_range_index(double watts) const;
  double current_range(const ChannelState& ch, double watts) const;
  std::optional<std::size_t> range_index_for(double watts) const;
  double seconds_now() const;

  Pm100SimConfig config_;
  std::shared_ptr<OpticalBench> bench_;
  std::shared_ptr<Clock> clock_;
  std::string name_;
  mutable std::mutex mutex_;

  std::vector<ChannelState> channels_;
  std::vector<std::pair<int, std::string>> errors_;
  std::string input_;
  bool input_overflow_ = false;
  std::string output_;
  std::optional<PendingRequest> pending_;
  std::vector<std::uint8_t> in_transfer_;
  std::size_t in_offset_ = 0;
  std::uint8_t last_out_tag_ = 0;
  std::uint8_t last_in_tag_ = 0;
  bool disconnected_ = false;
  Pm100SimStats stats_;
};

}  // namespace gonio
