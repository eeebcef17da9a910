// FTDI FT232 serial over a UsbTransport: baud divisor, the APT port set-up and the status-byte
// framing of bulk IN transfers.
#include "gonio/drivers/ftdi.hpp"

#include <algorithm>
#include <cmath>

namespace gonio::drivers::ftdi {

BaudSetting baud_setting(int baud) {
  // Divisor in 1/8 steps of the 3 MHz base clock, rounded to nearest; 14 integer bits.
  constexpr long long kBase8 = 3000000LL * 8;
  long long d = baud > 0 ? (kBase8 + baud / 2) / baud : 0;
  if (baud <= 0 || baud > 3000000 || d > 0x1FFFF)
    throw Error("FTDI: baud rate " + std::to_string(baud) + " is out of range (184-3000000)");
  BaudSetting s;
  std::uint32_t encoded;
  if (d < 14) {
    // Below 2 sub-integer divisors the chip has only the special 3 MHz (0) and 2 MHz (1) codes.
    encoded = d <= 10 ? 0 : 1;
    s.actual_baud = encoded == 0 ? 3000000 : 2000000;
  } else {
    static constexpr std::uint32_t kFrac[8] = {0, 3, 2, 4, 1, 5, 6, 7};
    if (d < 16) d = 16;  // divisors between 1 and 2 do not exist
    encoded = static_cast<std::uint32_t>(d >> 3) | (kFrac[d & 7] << 14);
    s.actual_baud = static_cast<int>((kBase8 + d / 2) / d);
  }
  s.value = static_cast<std::uint16_t>(encoded & 0xFFFF);
  s.index = static_cast<std::uint16_t>(encoded >> 16);
  return s;
}

std::size_t strip_status(std::span<const std::uint8_t> transfer, std::size_t max_packet,
                         std::vector<std::uint8_t>& out, std::uint8_t* modem, std::uint8_t* line) {
  if (max_packet < 2) throw Error("FTDI: max packet size " + std::to_string(max_packet));
  std::size_t chunks = 0;
  for (std::size_t at = 0; at < transfer.size(); at += max_packet) {
    const std::size_t n = std::min(max_packet, transfer.size() - at);
    if (n < 2) throw Error("FTDI: a " + std::to_string(n) + "-byte packet has no status bytes");
    if (modem) *modem = transfer[at];
    if (line) *line = transfer[at + 1];
    out.insert(out.end(), transfer.begin() + static_cast<std::ptrdiff_t>(at + 2),
               transfer.begin() + static_cast<std::ptrdiff_t>(at + n));
    ++chunks;
  }
  return chunks;
}

FtdiPort::FtdiPort(std::unique_ptr<UsbTransport> transport, std::shared_ptr<Clock> clock,
                   PortOptions options)
    : transport_(std::move(transport)),
      clock_(clock ? std::move(clock) : system_clock()),
      options_(options),
      endpoints_(transport_->endpoints()),
      name_("FTDI " + transport_->identity().describe()) {
  if (options_.latency.count() < 1 || options_.latency.count() > 255)
    throw Error("FTDI: latency timer must be 1-255 ms");
  if (endpoints_.max_packet < 2) endpoints_.max_packet = 64;
  buffer_.resize(static_cast<std::size_t>(endpoints_.max_packet) *
                 static_cast<std::size_t>(std::max(1, options_.packets_per_read)));
}

void FtdiPort::vendor_out(std::uint8_t request, std::uint16_t value, std::uint16_t index) {
  transport_->control(kRequestOut, request, value, index, {}, options_.control_timeout);
}

void FtdiPort::configure_for_apt() {
  using namespace std::chrono_literals;
  const BaudSetting baud = baud_setting(115200);
  vendor_out(kSetBaudRate, baud.value, baud.index);
  vendor_out(kSetData, kData8N1, kPort);
  clock_->sleep_for(50ms);
  vendor_out(kReset, kPurgeRx, kPort);
  vendor_out(kReset, kPurgeTx, kPort);
  clock_->sleep_for(50ms);
  vendor_out(kReset, kResetSio, kPort);
  vendor_out(kSetFlowCtrl, 0, kFlowRtsCts | kPort);
  vendor_out(kModemCtrl, kRtsHigh, kPort);
  vendor_out(kSetLatencyTimer, static_cast<std::uint16_t>(options_.latency.count()), kPort);
}

void FtdiPort::write(std::span<const std::uint8_t> bytes) {
  transport_->bulk_write(endpoints_.bulk_out, bytes, options_.write_timeout);
}

std::size_t FtdiPort::read_some(std::vector<std::uint8_t>& out, std::chrono::milliseconds timeout) {
  const auto deadline = clock_->now() + timeout;
  const std::size_t before = out.size();
  for (;;) {
    const auto remaining =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - clock_->now());
    std::size_t n = 0;
    try {
      n = transport_->bulk_read(endpoints_.bulk_in, buffer_,
                                std::max(remaining, std::chrono::milliseconds(1)));
    } catch (const DeviceError& e) {
      if (e.kind() != DeviceError::Kind::Timeout || clock_->now() < deadline) {
        if (e.kind() != DeviceError::Kind::Timeout) throw;
        continue;
      }
      throw DeviceError(DeviceError::Kind::Timeout,
                        name_ + ": no data within " + std::to_string(timeout.count()) + " ms");
    }
    try {
      strip_status(std::span<const std::uint8_t>(buffer_.data(), n), endpoints_.max_packet, out,
                   &modem_, &line_);
    } catch (const Error& e) {
      throw DeviceError(DeviceError::Kind::Protocol, name_ + ": " + e.what());
    }
    if (out.size() > before) return out.size() - before;
    const auto now = clock_->now();
    if (now >= deadline)
      throw DeviceError(DeviceError::Kind::Timeout,
                        name_ + ": no data within " + std::to_string(timeout.count()) + " ms");
    // The chip answers a status-only packet every latency period while it has nothing. When the
    // transport knows that nothing can come before some time (a simulated device), the polls
    // before it are skipped: the clock lands on the same poll, at the data or past the deadline.
    Clock::Duration wait = options_.latency;
    if (const auto next = transport_->next_data_time(); next && *next > now + wait) {
      const Clock::Duration until = std::min(*next, deadline) - now;
      const Clock::Duration period = options_.latency;
      wait = ((until + period - Clock::Duration(1)) / period) * period;
    }
    clock_->sleep_for(wait);
  }
}

}  // namespace gonio::drivers::ftdi
