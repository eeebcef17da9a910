// The devices a device URI names (device_uri.hpp), opened: the simulated rig (simulated_rig.hpp)
// for sim:, or the real rig's APT stages and power meter by serial through libusb for usb:.
#pragma once

#include "gonio/acquisition/device_uri.hpp"
#include "gonio/acquisition/rig.hpp"
#include "gonio/acquisition/session.hpp"

namespace gonio::acquisition {

// The rig a device URI implies: the file given by rig=..., else the default simulated rig.
// Throws InvalidOption("device") for a usb URI without a rig file.
Rig rig_for_uri(const DeviceUri& uri);
// Opens the devices a URI names (sim: make_simulated_rig from the URI's material, noise, seed,
// drift, stray and faults; usb: the rig's stages and meter by serial through libusb, with the
// operator setting up the calibration on the terminal).
RigDevices open_rig_devices(const DeviceUri& uri, const Rig& rig, bool realtime);

}  // namespace gonio::acquisition
