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
inline RigDevices sim_devices(const Rig& rig, std::uint64_t seed, const SimFaults& faults = {},
                              double noise = 1.0) {
  SimulationConfig sim;
  sim.material = load_sim_material("plastic");
  sim.seed = seed;
  sim.noise = noise;
  sim.faults = faults;
  return make_simulated_rig(rig, sim);
}

// Options for a session in `dir` on `device_uri`, calibrated with 4 darks and 4 reference
// readings (instead of 64) to keep the tests short.
inline SessionOptions short_session_options(const std::filesystem::path& dir,
                                            const std::string& device_uri) {
  SessionOptions o;
  o.dir = dir;
  o.device_uri = device_uri;
  o.calibration.dark_readings = 4;
  o.calibration.reference_readings = 4;
  return o;
}

}  // namespace gonio::test
