// A SCPI client over a message link (USBTMC): commands, queries, the error queue read with
// SYST:ERR?, and strict parsing of the answers instruments send (numbers, *IDN?, error entries).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gonio/drivers/usbtmc_device.hpp"

namespace gonio::drivers::scpi {

// A SCPI decimal number (NR1/NR2/NR3: optional sign, digits, optional fraction, optional
// exponent) with optional surrounding whitespace and a trailing newline. Rejects empty text,
// garbage, NaN / INF spellings, trailing characters and values that overflow a double.
// Throws DeviceError(Protocol) naming `device`.
double parse_number(std::string_view text, std::string_view device);
// The same without throwing.
std::optional<double> try_parse_number(std::string_view text);
// An integer answer (NR1, or a number with no fractional part, e.g. "1" or "+3").
long long parse_integer(std::string_view text, std::string_view device);

struct Identity {
  std::string manufacturer, model, serial, firmware;
};
// *IDN? answer: exactly 4 comma-separated fields, each trimmed.
Identity parse_idn(std::string_view text, std::string_view device);

struct ErrorEntry {
  int code = 0;
  std::string message;  // without the quotes
};
// A SYST:ERR? answer such as `+0,"No error"` or `-113,"Undefined header"`.
ErrorEntry parse_error(std::string_view text, std::string_view device);

// Removes trailing LF / CR LF and surrounding blanks.
std::string_view trim(std::string_view text);

// Formats a number for a command argument, round-trip exact ("%.17g" style, shortest form).
std::string format_number(double value);

}  // namespace gonio::drivers::scpi

namespace gonio::drivers {

class ScpiClient {
 public:
  explicit ScpiClient(MessageLink& link) : link_(&link) {}

  // Sends one command (LF appended when missing).
  void write(std::string_view command);
  // Sends a query and returns the answer without its trailing newline.
  std::string query(std::string_view command);
  double query_number(std::string_view command);
  long long query_integer(std::string_view command);
  // Sends a command, then reads the error queue; throws DeviceError(Protocol) naming the device,
  // the command and the SCPI error text when the instrument reported one.
  void command(std::string_view command);
  // Reads SYST:ERR? until "0, No error" (bounded); throws as above when anything was queued.
  void check_errors(std::string_view after = {});
  // Drains the error queue and returns what it held.
  std::vector<scpi::ErrorEntry> drain_errors();

  MessageLink& link() { return *link_; }
  const std::string& device() const { return link_->name(); }

 private:
  MessageLink* link_;
  std::string buffer_;
};

}  // namespace gonio::drivers
