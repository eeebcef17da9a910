// The simulated gonioreflectometer: simulated APT controllers (one per axis, serials from the
// rig) and a simulated PM100 meter whose optical bench sees the ground-truth material at the
// geometry given by the stages' encoder positions, all on an in-process USB bus sharing a virtual
// clock, opened through the same protocol stack as hardware (APT over FTDI, SCPI over USBTMC);
// and the built-in ground-truth materials.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "gonio/acquisition/device_uri.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/core/brdf.hpp"

namespace gonio::acquisition {

struct SimulationConfig {
  BrdfPtr material;  // ground truth seen by the simulated meter
  std::string material_name = "plastic";
  double noise = 1.0;             // scale of the detector noise model (0: noiseless)
  double dark_drift_w_per_s = 0;  // detector dark drift (breaks bit-identical resumes)
  double stray_fraction = 0;      // source light reaching the detector regardless of sample
  std::uint64_t seed = 1;
  SimFaults faults;
  bool realtime = false;  // pace the virtual clock like hardware

  // Throws Error for a missing material, InvalidOption("noise") for a noise scale that is not a
  // finite number >= 0.
  void validate() const;
};

// A built-in material by name ("plastic", "glossy", "matte"), a material JSON file, or a measured
// material (MERL .binary or store file, used as a tabulated BRDF). Throws Error naming it when it
// is neither.
BrdfPtr load_sim_material(const std::string& name_or_path);
std::vector<std::string> builtin_material_names();

// The simulated rig with its devices opened through the protocol stack (config.validate() first).
RigDevices make_simulated_rig(const Rig& rig, const SimulationConfig& config);

}  // namespace gonio::acquisition
