// The fault plans of the simulated devices (faults.hpp).
#include "gonio/sim/faults.hpp"

namespace gonio::sim {

bool FaultPlan::empty() const {
  return disconnect_at_transfer == 0 && drop_reply_at.empty() && corrupt_reply_at.empty() &&
         truncate_reply_at.empty() && !mute && !silent && !stalled && !limit_at_deg;
}

}  // namespace gonio::sim
