// Shared set-up of the session tests on the simulated rig: scratch folders, whole-file bytes,
// the simulated devices and session options with a short calibration.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "../test_files.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/acquisition/simulated_rig.hpp"

namespace gonio::test {

// The simulated rig with the built-in plastic, noise seed `seed`, and the faults given.
inline acquisition::RigDevices sim_devices(const acquisition::Rig& rig, std::uint64_t seed,
                                           const acquisition::SimFaults& faults = {},
                                           double noise = 1.0) {
  acquisition::SimulationConfig sim;
  sim.material = acquisition::load_sim_material("plastic");
  sim.seed = seed;
  sim.noise = noise;
  sim.faults = faults;
  return make_simulated_rig(rig, sim);
}

// Options for a session in `dir` on `device_uri`, calibrated with 4 darks and 4 reference
// readings (instead of 64) to keep the tests short.
inline acquisition::SessionOptions short_session_options(const std::filesystem::path& dir,
                                                         const std::string& device_uri) {
  acquisition::SessionOptions o;
  o.dir = dir;
  o.device_uri = device_uri;
  o.calibration.dark_readings = 4;
  o.calibration.reference_readings = 4;
  return o;
}

}  // namespace gonio::test
