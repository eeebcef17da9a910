// FTDI FT232 USB-serial over raw libusb (or any UsbTransport): the vendor control requests, the
// baud divisor, the documented APT port set-up, and the bulk IN framing (every max-packet-size
// chunk starts with 2 modem / line status bytes that are not data).
//
//   FtdiPort port(bus.open(0x0403, 0xfaf0, serial), clock);
//   port.configure_for_apt();            // 115200 8N1, purge, reset, RTS/CTS, RTS, latency
//   port.write(bytes);
//   std::vector<std::uint8_t> in;
//   port.read_some(in, 100ms);           // appends payload bytes (status bytes stripped)
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "gonio/drivers/usb.hpp"

namespace gonio::drivers::ftdi {

inline constexpr std::uint16_t kVid = 0x0403;
inline constexpr std::uint16_t kAptPid = 0xfaf0;

inline constexpr std::uint8_t kRequestOut = 0x40;  // vendor, device, host to device
inline constexpr std::uint8_t kRequestIn = 0xC0;   // vendor, device, device to host

enum Request : std::uint8_t {
  kReset = 0,
  kModemCtrl = 1,
  kSetFlowCtrl = 2,
  kSetBaudRate = 3,
  kSetData = 4,
  kPollModemStatus = 5,
  kSetLatencyTimer = 9,
  kGetLatencyTimer = 10,
};

inline constexpr std::uint16_t kResetSio = 0, kPurgeRx = 1, kPurgeTx = 2;
inline constexpr std::uint16_t kDtrHigh = 0x0101, kDtrLow = 0x0100;
inline constexpr std::uint16_t kRtsHigh = 0x0202, kRtsLow = 0x0200;
inline constexpr std::uint16_t kFlowNone = 0x0000, kFlowRtsCts = 0x0100, kFlowDtrDsr = 0x0200,
                               kFlowXonXoff = 0x0400;
inline constexpr std::uint16_t kData8N1 = 0x0008;  // 8 bits, no parity (0 << 8), 1 stop (0 << 11)
// wIndex of the requests that carry the port (libftdi sends 1; single-port chips take 0 or 1).
inline constexpr std::uint16_t kPort = 1;

// Modem status (first status byte) and line status (second) bits.
inline constexpr std::uint8_t kModemCts = 0x10, kModemDsr = 0x20, kModemRi = 0x40, kModemDcd = 0x80;
inline constexpr std::uint8_t kLineThre = 0x20, kLineTemt = 0x40;
// What an idle FT232 typically sends: no data, transmitter empty.
inline constexpr std::uint8_t kIdleModemStatus = 0x01, kIdleLineStatus = 0x60;

struct BaudSetting {
  std::uint16_t value = 0;  // wValue: divisor & 0xFFFF
  std::uint16_t index = 0;  // wIndex: divisor >> 16 (single-port chips)
  int actual_baud = 0;      // the rate the chip really runs at
};

// The SET_BAUD_RATE arguments for BM / R-type chips (3 MHz base clock, 1/8 fractional steps).
// Throws gonio::Error for a rate out of range (< 184 or > 3 000 000 baud).
BaudSetting baud_setting(int baud);

// Removes the 2 status bytes at the start of every max_packet-sized chunk of one bulk IN transfer
// and appends the data bytes to `out`. Returns the number of chunks; `modem` / `line` get the
// status of the last chunk. A chunk shorter than 2 bytes is malformed: throws gonio::Error.
std::size_t strip_status(std::span<const std::uint8_t> transfer, std::size_t max_packet,
                         std::vector<std::uint8_t>& out, std::uint8_t* modem = nullptr,
                         std::uint8_t* line = nullptr);

struct PortOptions {
  std::chrono::milliseconds latency{2};  // latency timer, 1-255 ms
  int packets_per_read = 4;              // bulk IN transfer size in max-size packets
  std::chrono::milliseconds control_timeout{500};
  std::chrono::milliseconds write_timeout{500};
};

class FtdiPort {
 public:
  FtdiPort(std::unique_ptr<UsbTransport> transport, std::shared_ptr<Clock> clock,
           PortOptions options = {});

  // The documented APT set-up: 115200 baud, 8N1, wait 50 ms, purge RX and TX, wait 50 ms,
  // reset, RTS/CTS flow control, RTS high, then the latency timer. Waits go through the Clock.
  void configure_for_apt();

  void write(std::span<const std::uint8_t> bytes);
  // Appends at least one data byte to `out`, or throws DeviceError Timeout when none arrives
  // within `timeout`. Status-only packets (the chip's idle answer) are waited out by sleeping
  // one latency period on the Clock.
  std::size_t read_some(std::vector<std::uint8_t>& out, std::chrono::milliseconds timeout);

  UsbTransport& transport() { return *transport_; }
  const std::string& name() const { return name_; }
  std::uint8_t modem_status() const { return modem_; }
  std::uint8_t line_status() const { return line_; }

 private:
  void vendor_out(std::uint8_t request, std::uint16_t value, std::uint16_t index);

  std::unique_ptr<UsbTransport> transport_;
  std::shared_ptr<Clock> clock_;
  PortOptions options_;
  UsbEndpoints endpoints_;
  std::string name_;
  std::vector<std::uint8_t> buffer_;
  std::uint8_t modem_ = 0, line_ = 0;
};

}  // namespace gonio::drivers::ftdi
