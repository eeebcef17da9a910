// Fault injection for the simulated devices, set by configuration so that a failing run is
// reproducible. Counters start at 1 and are deterministic (they count transfers and requests,
// never time).
//
// Text form (for `--device sim:faults=...`), comma- or '+'-separated:
//   disconnect@K   the K-th USB transfer unplugs the device (it re-enumerates at once)
//   drop@K         the K-th message the device sends is lost (a timeout)
//   corrupt@K      the K-th message declares a wrong data length
//   truncate@K     the K-th message is cut short
//   mute           the device sends no message (the USB chip still answers)
//   silent         bulk IN never answers at all (USB-level timeouts)
//   stall          the motor does not move
//   limit@DEG      a hardware limit switch at DEG degrees of stage travel
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace gonio {

struct FaultPlan {
  std::uint64_t disconnect_at_transfer = 0;  // 0: never
  std::vector<std::uint64_t> drop_reply_at, corrupt_reply_at, truncate_reply_at;
  bool mute = false;
  bool silent = false;
  bool stalled = false;
  std::optional<double> limit_at_deg;

  bool empty() const;
  // Throws gonio::Error naming the bad item.
  static FaultPlan parse(std::string_view text);
  std::string to_string() const;
};

}  // namespace gonio
