// The device URIs of `gonio acquire --device` and what they may say:
//   sim[:key=value,...]  the simulated rig (simulated_rig.hpp), with the options of kSimUriOptions;
//   usb[:rig=RIG.json]   the real rig through libusb (rig_devices.hpp).
// and the one text grammar of simulated faults (sim:faults=...), whose kinds kSimFaultKinds lists.
// Every value is checked when the URI is parsed, before anything is opened. Errors are
// InvalidOption: field "device" for the URI as a whole (scheme, pairs, keys), and the option as
// the URI names it ("sim:noise", "sim:faults") for a value out of its domain; the detail quotes
// the URI and says what the option accepts.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>

namespace gonio::acquisition {

struct DeviceUri {
  std::string scheme;                         // "sim" or "usb"
  std::map<std::string, std::string> params;  // key=value pairs, in any order
  std::string text;                           // as given
};

// An option of a sim URI: its name, what it accepts and its value when the URI does not give it.
// Numeric options are checked against [min, max] (whole numbers only when `whole`).
struct SimUriOption {
  std::string_view name;
  std::string_view accepts;   // as messages state it, completing "must be ..."
  std::string_view fallback;  // the value when the URI is silent ("" for none)
  bool numeric = false;
  double min = 0, max = 0;
  bool whole = false;
};
// noise: a scale of the detector noise model, up to read noise of 20% of the range (beyond that a
// reading is noise alone). drift: over a long session (10^4 s) at most the largest meter range
// (10 mW). stray: a fraction of the source power.
inline constexpr SimUriOption kSimUriOptions[] = {
    {"material", "a built-in material (plastic, glossy, matte) or a material file", "plastic"},
    {"noise", "a number from 0 to 1000", "1", true, 0.0, 1000.0, false},
    {"seed", "a whole number from 0 to 9e15", "1", true, 0.0, 9.0e15, true},
    {"drift", "a number of W/s from -1e-6 to 1e-6", "0", true, -1e-6, 1e-6, false},
    {"stray", "a fraction from 0 to 1", "0", true, 0.0, 1.0, false},
    {"faults", "a fault list (kinds joined with '+')", "none"},
    {"rig", "a rig file (RIG.json)", ""},
};
// The option a usb URI takes.
inline constexpr std::string_view kUsbUriOptions[] = {"rig"};

// Parses and checks a device URI. Throws InvalidOption (see above).
DeviceUri parse_device_uri(const std::string& text);
// The value of a numeric sim option (noise, seed, drift, stray): the URI's, else the option's
// fallback. Throws InvalidOption as parse_device_uri when it is out of range, Error for a key
// that is no numeric sim option.
double sim_uri_number(const DeviceUri& uri, std::string_view key);
// The value of a sim option as text: the URI's, else the option's fallback.
std::string sim_uri_text(const DeviceUri& uri, std::string_view key);

// Faults the simulation injects, each at a deterministic point (counted in messages, transfers
// or samples, never in time). The rig translates them into one plan per simulated device.
struct SimFaults {
  std::uint64_t timeout_every = 0;     // 0: never
  std::uint64_t corrupt_every = 0;     // 0: never
  std::uint64_t truncate_every = 0;    // 0: never
  std::uint64_t disconnect_after = 0;  // 0: never
  bool saturate = false;
  std::string limit_axis;  // empty: no limit switch
  double limit_deg = 0;
  std::string stall_axis;  // empty: no stall
  std::uint64_t stall_from_sample = 0;
};

// How a fault kind takes its argument.
enum class SimFaultArgument {
  None,        // "saturate"
  Interval,    // "timeout[:N]": one in N, N >= 2
  Point,       // "disconnect[:N]": at the N-th, N >= 1
  AxisAngle,   // "limit:AXIS@DEG"
  AxisSample,  // "stall:AXIS@N"
};

// One kind of fault: its name, how it is written, what it does, and the SimFaults fields it sets.
struct SimFaultKind {
  std::string_view name;
  SimFaultArgument argument;
  std::string_view form;                      // as written, for messages: "timeout[:N]"
  std::string_view effect;                    // what it does
  std::uint64_t default_count = 0;            // Interval / Point written without N
  std::uint64_t SimFaults::*count = nullptr;  // Interval / Point / AxisSample
  bool SimFaults::*flag = nullptr;            // None
  std::string SimFaults::*axis = nullptr;     // AxisAngle / AxisSample
  double SimFaults::*angle = nullptr;         // AxisAngle
};

// The fault kinds of `sim:faults=KIND[+KIND...]` ("none" or nothing: no fault). The parser, its
// messages and docs/sessions.md follow this table.
inline constexpr SimFaultKind kSimFaultKinds[] = {
    {"timeout", SimFaultArgument::Interval, "timeout[:N]",
     "one reply in N (default 50) from every device is lost; the host times out and retries", 50,
     &SimFaults::timeout_every},
    {"corrupt", SimFaultArgument::Interval, "corrupt[:N]",
     "one reply in N (default 50) is corrupted: an APT frame declaring a wrong length, a USBTMC "
     "reply with a wrong bTag or text that is not a number",
     50, &SimFaults::corrupt_every},
    {"truncate", SimFaultArgument::Interval, "truncate[:N]",
     "one reply in N (default 50) is cut short: half an APT frame, a USBTMC header announcing "
     "more data than follows",
     50, &SimFaults::truncate_every},
    {"disconnect", SimFaultArgument::Point, "disconnect[:N]",
     "the meter and the omega stage drop off the bus at their N-th transfer (default 500) and "
     "come back; the session reopens them by serial",
     500, &SimFaults::disconnect_after},
    {"saturate", SimFaultArgument::None, "saturate", "every reading of the meter is over range", 0,
     nullptr, &SimFaults::saturate},
    {"limit", SimFaultArgument::AxisAngle, "limit:AXIS@DEG",
     "a hardware limit switch on the axis at DEG rig degrees", 0, nullptr, nullptr,
     &SimFaults::limit_axis, &SimFaults::limit_deg},
    {"stall", SimFaultArgument::AxisSample, "stall:AXIS@N",
     "the axis's motor stops moving from sample N on", 0, &SimFaults::stall_from_sample, nullptr,
     &SimFaults::stall_axis},
};

// Parses a fault list. Throws InvalidOption (field "sim:faults") naming the bad item and, for an
// unknown kind, the known forms.
SimFaults parse_sim_faults(const std::string& text);

}  // namespace gonio::acquisition
