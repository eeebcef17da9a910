// The simulated gonioreflectometer and the device URIs of `gonio acquire --device`:
//   sim[:key=value,...]  simulated APT controllers (one per axis, serials from the rig) and a
//                        simulated PM100 meter whose optical bench sees the ground-truth material
//                        at the geometry given by the stages' encoder positions, all on an
//                        in-process USB bus sharing a virtual clock, opened through the same
//                        protocol stack as hardware (APT over FTDI, SCPI over USBTMC).
//   usb[:rig=RIG.json]   the real rig through libusb.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "gonio/acquisition/rig.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/core/brdf.hpp"

namespace gonio {

struct DeviceUri {
  std::string scheme;                         // "sim" or "usb"
  std::map<std::string, std::string> params;  // key=value pairs, in any order
  std::string text;                           // as given
};
// Throws UsageError for an unknown scheme, a malformed pair, an unknown key, or a sim option out
// of its range (the message names the option and the range):
//   noise  0 to 1000 (scale of the detector noise; default 1)
//   seed   a whole number from 0 to 9e15 (default 1)
//   drift  -1e-6 to 1e-6 W/s (dark drift; default 0)
//   stray  0 to 1 (fraction of the source power; default 0)
//   faults a fault list (parse_sim_faults)
DeviceUri parse_device_uri(const std::string& text);
// The value of a numeric sim option (noise, seed, drift, stray), or `fallback` when the URI does
// not give it; UsageError as parse_device_uri when it is out of range.
double sim_uri_number(const DeviceUri& uri, const std::string& key, double fallback);

// Faults the simulation injects, each at a deterministic point (counted in messages, transfers
// or samples, never in time).
struct SimFaults {
  // One reply in this many from every device is lost (the host times out and retries); 0: never.
  std::uint64_t timeout_every = 0;
  // One reply in this many from every device is corrupted (an APT frame declaring a wrong
  // length; a USBTMC reply with a wrong bTag or text that is not a number), or cut short (half
  // an APT frame; a USBTMC header announcing more data than follows); 0: never.
  std::uint64_t corrupt_every = 0;
  std::uint64_t truncate_every = 0;
  // The meter and the omega stage drop off the bus at this transfer and come back (the session
  // reopens them by serial); 0: never.
  std::uint64_t disconnect_after = 0;
  // Every reading of the meter is over range.
  bool saturate = false;
  // A hardware limit switch on this axis at this rig angle.
  std::string limit_axis;
  double limit_deg = 0;
  // This axis's motor stops moving from this sample on.
  std::string stall_axis;
  std::uint64_t stall_from_sample = 0;
};
// "timeout", "timeout:50", "corrupt:40", "truncate:40", "disconnect:200", "saturate",
// "limit:tau@30", "stall:omega@12", joined with '+'. Throws UsageError naming the bad item.
SimFaults parse_sim_faults(const std::string& text);

struct SimulationConfig {
  BrdfPtr material;  // ground truth seen by the simulated meter
  std::string material_name = "plastic";
  double noise = 1.0;             // scale of the detector noise model (0: noiseless)
  double dark_drift_w_per_s = 0;  // detector dark drift (breaks bit-identical resumes)
  double stray_fraction = 0;      // source light reaching the detector regardless of sample
  std::uint64_t seed = 1;
  SimFaults faults;
  bool realtime = false;  // pace the virtual clock like hardware
};

// A built-in material by name ("plastic", "glossy", "matte"), a material JSON file, or a measured
// material (MERL .binary or store file, used as a tabulated BRDF).
BrdfPtr load_sim_material(const std::string& name_or_path);
std::vector<std::string> builtin_material_names();

// The simulated rig with its devices opened through the protocol stack.
RigDevices make_simulated_rig(const Rig& rig, const SimulationConfig& config);

// The rig a device URI implies: the file given by rig=..., else the default simulated rig.
Rig rig_for_uri(const DeviceUri& uri);
// Opens the devices a URI names (sim: make_simulated_rig from the URI's material, noise, seed and
// faults; usb: the rig's stages and meter by serial through libusb).
RigDevices open_rig_devices(const DeviceUri& uri, const Rig& rig, bool realtime);

}  // namespace gonio
