// The faults the simulated devices inject, as plans set by configuration so that a failing run
// is reproducible: FaultPlan for an APT controller, Pm100SimFaults for a power meter. Counters
// start at 1 and are deterministic (they count transfers, messages and requests, never time).
// There is no text form here: the one text grammar of faults is the simulated rig's
// (`--device sim:faults=...`, SimFaults in gonio/acquisition/device_uri.hpp), which the rig
// translates into these plans, one per device.
#pragma once

#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

namespace gonio::sim {

// Faults of a simulated APT controller.
struct FaultPlan {
  // The K-th USB transfer unplugs the device (it re-enumerates at once); 0: never.
  std::uint64_t disconnect_at_transfer = 0;
  // The K-th APT message the device sends is lost (a timeout), declares a wrong data length, or
  // is cut short.
  std::vector<std::uint64_t> drop_reply_at, corrupt_reply_at, truncate_reply_at;
  bool mute = false;     // the device sends no APT message (the FTDI chip still answers)
  bool silent = false;   // bulk IN never answers at all (USB-level timeouts)
  bool stalled = false;  // the motor does not move
  std::optional<double> limit_at_deg;  // a hardware limit switch at this stage angle

  bool empty() const;
};

// What goes wrong with one reply transfer of a simulated power meter.
enum class ReplyFault {
  NoReply,           // the meter never answers (the host times out and aborts)
  WrongTag,          // the header carries another bTag
  WrongMsgId,        // the header's MsgID is not DEV_DEP_MSG_IN
  OversizeTransfer,  // TransferSize larger than requested
  Truncated,         // the header announces more data than is sent
  Garbage,           // a well-framed reply whose text is not a number
};

// Faults of a simulated power meter.
struct Pm100SimFaults {
  // The k-th reply (1-based count of REQUEST_DEV_DEP_MSG_IN received) goes wrong this way.
  std::vector<std::pair<std::uint64_t, ReplyFault>> replies;
  // The meter drops off the bus at its k-th transfer (1-based; bulk OUT, bulk IN carrying data
  // and control transfers count) and stays off until reconnect(). 0: never.
  std::uint64_t disconnect_at_transfer = 0;
  // Every reading is over range.
  bool saturate = false;
};

}  // namespace gonio::sim
